"""The closed loop shared by trials and the gymnasium environment: observe, apply a command, step physics.

Timing model. Control ticks fall on multiples of the control period. At a tick the robot renders a frame and
an agent computes a command; the command takes effect after the latency model's delay (by default the
measured wall time of perception + planning), and until then the previous command stays on. An agent that
is still busy when the next tick comes skips that tick (the frame is dropped), as a real compute-bound robot
does. Physics runs at an integer multiple of the control rate.

Endings, checked every physics step: `goal` (within the success radius), `collision` (with
`trial.end_on_collision`), `stuck` (no `trial.stuck_progress_m` of progress towards the goal for
`trial.stuck_time_s`; by default progress is measured along the shortest feasible path on the true map,
`trial.stuck_progress`, so a detour round a wall to a door counts), `timeout`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from simnav.agents.base import Agent, AgentStep
from simnav.body import JACKAL
from simnav.config import SimnavConfig
from simnav.mapping.footprint import Footprint
from simnav.sim.scene import Scene
from simnav.trials.latency import CommandSchedule, LatencyModel
from simnav.trials.metrics import TrialSummary, polyline_length
from simnav.trials.perception_score import score_perception
from simnav.trials.records import StepRecord, StepWriter
from simnav.trials.shortest_path import Extent, GoalDistanceField, goal_distance_field, ground_truth_grid
from simnav.trials.video import TrialVideo
from simnav.types import CollisionEvent, Odometry, Pose2D, StereoFrame


def transform_xy(points_robot: np.ndarray, pose: Pose2D) -> np.ndarray:
    """Robot-frame planar points (N, 2) -> world frame."""
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    rotation = np.array([[c, -s], [s, c]])
    return points_robot @ rotation.T + np.array([pose.x_m, pose.y_m])


def safety_outline() -> np.ndarray:
    """(P, 2) points on the robot's true outline (robot frame, m), at most 5 cm apart: the safety metric's body.

    Clearance is measured from the bumpers and fenders themselves (`simnav.body.JACKAL`), never from a planner's
    padded footprint, so tuning the planner cannot move what counts as safe.
    """
    footprint = Footprint.rectangle(JACKAL.length_m, JACKAL.width_m)
    return footprint.points[:footprint.n_outline]


class TrialLoop:
    """One running trial: its clock, command schedule, outcome rules and per-tick records.

    Drive it with `observe()` then `apply(...)` once per control tick (`run_agent` does both for an agent).
    `writer` and `video` are optional: the gymnasium environment keeps records in memory only.
    """

    def __init__(self, scene: Scene, cfg: SimnavConfig, writer: StepWriter | None = None,
                 video: TrialVideo | None = None,
                 ground_truth: tuple[np.ndarray, Extent] | None = None) -> None:
        self.scene, self.cfg, self.writer, self.video = scene, cfg, writer, video
        spec = scene.world.spec
        self.goal = np.asarray(spec.goal_xy, dtype=float)
        self.tolerance = cfg.trial.goal_tolerance_m or spec.goal_tolerance_m
        self.timeout = cfg.trial.timeout_s or spec.timeout_s
        self.dt = 1.0 / cfg.physics.rate_hz
        self.steps_per_tick = cfg.trial.physics_steps_per_tick(cfg.physics.rate_hz)
        self.outline = safety_outline()
        self.schedule = CommandSchedule()
        self.latency = LatencyModel(cfg)
        self.records: list[StepRecord] = []
        self.events: list[CollisionEvent] = []
        self.events_since_tick: list[CollisionEvent] = []
        self.step = 0
        self.tick = 0
        self.time_in_contact = 0.0
        self.physics_s_since_tick = 0.0
        self.path_length = 0.0
        self.start = scene.robot.odometry(0.0).pose
        self.last_xy = (self.start.x_m, self.start.y_m)
        self.motion_start: float | None = None
        self.goal_time: float | None = None
        self.best_goal_distance = math.inf
        self.last_progress_time = 0.0
        self.progress_field = self._progress_field(ground_truth)

    def _progress_field(self, ground_truth: tuple[np.ndarray, Extent] | None) -> GoalDistanceField | None:
        """The geodesic field the stuck rule measures progress on (`trial.stuck_progress`), or None: Euclidean.

        `ground_truth`: the world's obstacle grid and extent where the caller has rasterised it already.
        Euclidean also where no feasible path joins start and goal (the field would be infinite everywhere).
        """
        if self.cfg.trial.stuck_progress != "geodesic":
            return None
        spec = self.scene.world.spec
        obstacles, extent = ground_truth or ground_truth_grid(self.scene.world.distance_xy, spec.bounds_xy)
        return goal_distance_field(obstacles, extent, spec.goal_xy, self.tolerance, self.start)

    @property
    def now(self) -> float:
        """Simulated time (s)."""
        return self.step * self.dt

    def observe(self) -> tuple[StereoFrame, Odometry, float]:
        """Render the current tick's frame; returns it, the odometry and the render wall time (ms)."""
        scene, now = self.scene, self.now
        scene.time_s = now
        odometry = scene.robot.odometry(now)
        t0 = time.perf_counter()
        frame = scene.render()
        return frame, odometry, (time.perf_counter() - t0) * 1e3

    def apply(self, frame: StereoFrame, odometry: Odometry, result: AgentStep, compute_s: float, render_ms: float,
              costmap_image: Callable[[], np.ndarray] | None = None) -> str | None:
        """Schedule the tick's command after its latency, log the tick, and run physics to the next tick.

        Args:
            frame: the frame this tick observed.
            odometry: the odometry this tick observed.
            result: the agent's command and compute record.
            compute_s: wall time the agent took (s), fed to the latency model.
            render_ms: wall time of the render (ms), for the log.
            costmap_image: draws the agent's map for the video, if one is being written.

        Returns:
            The outcome if the trial ended before the next tick, else None.
        """
        scene, now = self.scene, self.now
        delay = self.latency.delay_s(compute_s, result)
        self.schedule.submit(now + delay, result.twist)
        # The agent is busy until its command is out; ticks that fall inside are skipped.
        busy_steps = math.ceil((delay - 1e-9) / self.dt) if delay > 0 else 0
        ticks_ahead = max(1, math.ceil(busy_steps / self.steps_per_tick))
        next_tick_step = self.step + ticks_ahead * self.steps_per_tick
        pose = odometry.pose
        clearance = float(scene.world.distance_xy(transform_xy(self.outline, pose)).min())
        score = None
        if self.cfg.trial.score_perception and result.occupancy is not None and result.perception.level > 0:
            score = score_perception(result.occupancy, result.perception.level, frame, self.cfg.costmap,
                                     self.cfg.trial)
        record = StepRecord(
            tick=self.tick, time_s=now, x_m=pose.x_m, y_m=pose.y_m, yaw_rad=pose.yaw_rad,
            cmd_v_mps=result.twist.v_mps, cmd_w_radps=result.twist.w_radps,
            meas_v_mps=odometry.twist.v_mps, meas_w_radps=odometry.twist.w_radps,
            collisions=len(self.events_since_tick),
            contact_bodies=";".join(sorted({scene.world.body_names.get(b, str(b))
                                            for b in scene.collisions.contact_bodies})),
            in_contact=scene.collisions.in_contact, clearance_m=clearance,
            goal_distance_m=float(np.linalg.norm(self.goal - [pose.x_m, pose.y_m])),
            level=result.perception.level, perception_ms=result.perception.total_ms,
            macs=int(result.perception.macs),
            active_voxels=";".join(str(v) for v in result.perception.active_voxels),
            mapping_ms=result.mapping_ms, planner_ms=result.planner_ms, render_ms=render_ms,
            physics_ms=self.physics_s_since_tick * 1e3, latency_s=delay, recovery=result.recovery,
            perception_iou=score.iou if score else math.nan, near_recall=score.near_recall if score else math.nan)
        self.physics_s_since_tick = 0.0
        self.records.append(record)
        if self.writer is not None:
            self.writer.write(record)
        self.events_since_tick = []
        if self.video is not None:
            self.video.add(frame.left_rgb, costmap_image() if costmap_image is not None else None, pose)
        self.tick += 1
        while self.step < next_tick_step:
            outcome = self.physics_step()
            if outcome is not None:
                return outcome
        return None

    def physics_step(self) -> str | None:
        """Advance physics by one step; return an outcome when the trial ends here."""
        scene = self.scene
        t0 = time.perf_counter()
        scene.robot.set_command(self.schedule.advance(self.now))
        scene.step()
        self.physics_s_since_tick += time.perf_counter() - t0
        self.step += 1
        now = self.now
        new_events = scene.collisions.update(now)
        self.events.extend(new_events)
        self.events_since_tick.extend(new_events)
        if scene.collisions.in_contact:
            self.time_in_contact += self.dt
        # Progress is measured at the base's centre of mass (about 1 cm from the robot frame origin), as it always was.
        # Scalar maths: this runs 24 times a tick, where numpy's per-call overhead on 2-vectors added up to ms.
        x, y = scene.robot.centre_of_mass_xy()
        self.path_length += math.hypot(x - self.last_xy[0], y - self.last_xy[1])
        self.last_xy = (x, y)
        if self.motion_start is None and \
                math.hypot(x - self.start.x_m, y - self.start.y_m) >= self.cfg.trial.motion_start_m:
            self.motion_start = now
        gx, gy = self.goal
        goal_distance = math.hypot(gx - x, gy - y)
        if goal_distance <= self.tolerance:
            self.goal_time = now
            return "goal"
        if new_events and self.cfg.trial.end_on_collision:
            return "collision"
        progress_distance = goal_distance if self.progress_field is None else self.progress_field.at(x, y)
        if progress_distance < self.best_goal_distance - self.cfg.trial.stuck_progress_m:
            self.best_goal_distance = progress_distance
            self.last_progress_time = now
        if now - self.last_progress_time >= self.cfg.trial.stuck_time_s:
            return "stuck"
        if now >= self.timeout:
            return "timeout"
        return None

    def run_agent(self, agent: Agent, progress: Callable[[float], None] | None = None) -> str:
        """Let `agent` drive until an outcome; `progress` is called with the simulated time after each tick."""
        costmap_image = getattr(agent, "costmap_image", None)
        while True:
            frame, odometry, render_ms = self.observe()
            t0 = time.perf_counter()
            result = agent.act(frame, odometry)
            compute_s = time.perf_counter() - t0
            outcome = self.apply(frame, odometry, result, compute_s, render_ms,
                                 costmap_image if callable(costmap_image) else None)
            if progress is not None:
                progress(self.now)
            if outcome is not None:
                return outcome

    def summary(self, outcome: str, message: str, wall_time_s: float, shortest_path_m: float | None) -> TrialSummary:
        """What the metrics need beyond the step rows."""
        spec = self.scene.world.spec
        reference = polyline_length(np.asarray(spec.reference_path_xy)) if spec.reference_path_xy else None
        return TrialSummary(outcome=outcome, message=message, sim_time_s=self.now, wall_time_s=wall_time_s,
                            motion_start_s=self.motion_start, goal_time_s=self.goal_time,
                            time_in_contact_s=self.time_in_contact, collision_events=tuple(self.events),
                            shortest_path_m=shortest_path_m, reference_path_m=reference,
                            path_length_m=self.path_length)
