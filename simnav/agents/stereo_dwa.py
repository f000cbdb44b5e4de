"""The default agent: stereo perception with early exit -> costmaps -> A* global path -> DWA local planner.

This is the move_base-style stack of the BARN baseline with the LiDAR replaced by a stereo camera and a
perception backend (StereoVoxelNet, SGBM or the ground-truth oracle).
"""

from __future__ import annotations

import math
import time

import cv2
import numpy as np

from simnav.agents.base import AgentStep
from simnav.config import SimnavConfig
from simnav.mapping.costmap import Costmap
from simnav.mapping.inflation import COST_INSCRIBED, COST_LETHAL, COST_UNKNOWN
from simnav.mapping.observation import Observation
from simnav.perception.base import Perceiver
from simnav.perception.early_exit import make_policy
from simnav.perception.factory import make_perceiver
from simnav.planning.dwa import DwaPlanner
from simnav.planning.global_planner import GlobalPlanner
from simnav.planning.safety import max_perception_age_s
from simnav.types import ComputeRecord, Odometry, Pose2D, StereoFrame


class StereoDwaAgent:
    """Perception + early exit + local/global costmaps + A* + DWA, all from one config."""

    name = "stereo_dwa"

    def __init__(self, cfg: SimnavConfig, perceiver: Perceiver | None = None) -> None:
        self.cfg = cfg
        self.perceiver = perceiver if perceiver is not None else make_perceiver(cfg)
        self.policy = make_policy(cfg.early_exit)
        self.global_planner = GlobalPlanner(cfg.global_planner)
        self.dwa = DwaPlanner(cfg.dwa, cfg.robot, max_perception_age_s(cfg))  # brakes to a stop on stale perception
        self.dt_s = 1.0 / cfg.trial.control_rate_hz
        self.level = self.policy.reset()
        self.local_map: Costmap | None = None
        self.global_map: Costmap | None = None
        self.goal = np.zeros(2)
        self.path: np.ndarray | None = None
        self.perceived_at_s: float | None = None  # sim time of the newest perceived frame

    def reset(self, start: Pose2D, goal_xy: tuple[float, float]) -> None:
        """Empty maps around the start, no path, the policy's first level."""
        self.goal = np.asarray(goal_xy, dtype=float)
        self.local_map = Costmap.local(self.cfg.costmap, (start.x_m, start.y_m))
        self.global_map = Costmap.covering(self.cfg.costmap, np.array([[start.x_m, start.y_m], self.goal]))
        self.global_planner.reset()
        self.dwa.reset()
        self.level = self.policy.reset()
        self.path = None
        self.perceived_at_s = None

    def act(self, frame: StereoFrame, odometry: Odometry) -> AgentStep:
        """Perceive, map, plan; choose the next tick's octree level."""
        if self.local_map is None or self.global_map is None:
            raise RuntimeError("call reset(start, goal) before act()")
        pose = odometry.pose
        robot_xy = np.array([pose.x_m, pose.y_m])
        mapping_ms = 0.0
        mapped_voxels = 0
        pyramid = None
        if self.level == 0:  # the early-exit policy skips this perception tick: plan on the current map
            record = ComputeRecord(level=0)
            self.level = self.policy.next_level(None, 0, odometry.twist.v_mps, pose)
            self.local_map.recenter(robot_xy)
        else:
            pyramid, record = self.perceiver.infer(frame, self.level)
            self.perceived_at_s = odometry.time_s
            self.level = self.policy.next_level(pyramid, record.level, odometry.twist.v_mps, pose)
            t0 = time.perf_counter()
            observation = Observation.from_occupancy(pyramid, frame.world_T_cam, frame.camera, self.cfg.costmap)
            self.local_map.integrate(observation, robot_xy)
            self.global_map.integrate(observation)
            mapped_voxels = len(observation.obstacles_world)
            mapping_ms = (time.perf_counter() - t0) * 1e3

        t1 = time.perf_counter()
        plan = self.global_planner.update(robot_xy, self.goal, self.global_map, odometry.time_s,
                                          check_costmaps=(self.local_map,))
        self.path = plan.path
        age_s = odometry.time_s - self.perceived_at_s if self.perceived_at_s is not None else math.inf
        local = self.dwa.plan(pose, odometry.twist, plan.path, self.goal, self.local_map, self.dt_s, age_s)
        planner_ms = (time.perf_counter() - t1) * 1e3
        return AgentStep(twist=local.cmd, perception=record, mapping_ms=mapping_ms, planner_ms=planner_ms,
                         recovery=bool(local.recovery),
                         info={"replanned": plan.reason, "admissible": local.n_admissible,
                               "recovery": local.recovery, "has_path": plan.path is not None},
                         occupancy=pyramid, mapped_voxels=mapped_voxels, trajectories=local.n_samples,
                         replans=int(plan.replanned))

    def costmap_image(self, size_px: int = 256) -> np.ndarray:
        """The local costmap as (size_px, size_px, 3) RGB, world +y up.

        Free is light, inflated cost darker, lethal black, unknown grey-blue, the global path blue.
        """
        if self.local_map is None:
            return np.zeros((size_px, size_px, 3), dtype=np.uint8)
        cost = self.local_map.cost  # indexed [ix, iy]
        image = np.empty(cost.shape + (3,), dtype=np.uint8)
        shade = (235 - (cost.astype(np.float32) / 252 * 150)).clip(60, 235).astype(np.uint8)
        image[...] = shade[..., None]
        image[cost == COST_INSCRIBED] = (120, 60, 60)
        image[cost == COST_LETHAL] = (0, 0, 0)
        image[cost == COST_UNKNOWN] = (150, 160, 180)
        if self.path is not None and len(self.path) > 1:
            cells = self.local_map.world_to_cell(self.path)
            cells = cells[self.local_map.in_bounds(cells)]
            image[cells[:, 0], cells[:, 1]] = (30, 90, 230)
        image = np.ascontiguousarray(np.transpose(image, (1, 0, 2))[::-1])
        return cv2.resize(image, (size_px, size_px), interpolation=cv2.INTER_NEAREST)


def build_agent(cfg: SimnavConfig) -> StereoDwaAgent:
    """Entry point used by `trial.agent: stereo_dwa`."""
    return StereoDwaAgent(cfg)
