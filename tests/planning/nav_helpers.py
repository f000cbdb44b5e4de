"""A kinematic unicycle closed loop for the planner tests (numpy only, no simulator)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simnav.config import CostmapConfig, DwaConfig, RobotConfig
from simnav.mapping import Costmap
from simnav.planning import DwaPlanner, DwaResult
from simnav.types import Pose2D, Twist


def step_unicycle(pose: Pose2D, twist: Twist, cmd: Twist, dt_s: float, acc: float, alpha: float,
                  substeps: int = 10) -> tuple[Pose2D, Twist]:
    """Integrate the commanded twist for one control period, slewing the velocity at the acceleration limits."""
    x, y, yaw = pose.x_m, pose.y_m, pose.yaw_rad
    v, w = twist.v_mps, twist.w_radps
    h = dt_s / substeps
    for _ in range(substeps):
        v += float(np.clip(cmd.v_mps - v, -acc * h, acc * h))
        w += float(np.clip(cmd.w_radps - w, -alpha * h, alpha * h))
        yaw += w * h
        x += v * math.cos(yaw) * h
        y += v * math.sin(yaw) * h
    return Pose2D(x, y, yaw), Twist(v, w)


@dataclass
class Run:
    poses: list[Pose2D]
    results: list[DwaResult]
    reached: bool


def drive(costmap: Costmap, start: Pose2D, goal: tuple[float, float], cfg: DwaConfig | None = None,
          path: np.ndarray | None = None, dt_s: float = 0.1, max_time_s: float = 30.0,
          robot: RobotConfig | None = None) -> Run:
    """Run DWA in closed loop on a static costmap until the goal is reached or time runs out."""
    cfg = cfg or DwaConfig()
    robot = robot or RobotConfig()
    planner = DwaPlanner(cfg, robot)
    pose, twist = start, Twist()
    poses, results = [pose], []
    for _ in range(int(round(max_time_s / dt_s))):
        costmap.recenter((pose.x_m, pose.y_m))
        res = planner.plan(pose, twist, path, goal, costmap, dt_s)
        results.append(res)
        if res.goal_reached and abs(twist.v_mps) < 1e-6:
            return Run(poses, results, True)
        pose, twist = step_unicycle(pose, twist, res.cmd, dt_s, robot.max_acc_mps2, robot.max_alpha_radps2)
        poses.append(pose)
    return Run(poses, results, any(r.goal_reached for r in results))


def local_costmap(centre: tuple[float, float] = (0.0, 0.0), cfg: CostmapConfig | None = None) -> Costmap:
    return Costmap.local(cfg or CostmapConfig(), centre)
