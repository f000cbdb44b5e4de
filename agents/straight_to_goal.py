"""An example user agent: drive straight at the goal, seeing nothing (a floor for what perception adds).

User agents live here, outside the installed library. Run this one with `--set trial.agent=straight_to_goal`
from the repository root, or from anywhere with `--set trial.agent=path/to/agents/straight_to_goal.py`; an
installed package registers its agents as `simnav.agents` entry points instead (simnav.agents.loading).
"""

from __future__ import annotations

import math

from simnav.agents.base import AgentStep
from simnav.config import SimnavConfig
from simnav.types import ComputeRecord, Odometry, Pose2D, StereoFrame, Twist


class StraightToGoalAgent:
    """Turn towards the goal and drive at it, within the default planner's speed limits (simnav.agents.base.Agent)."""

    name = "straight_to_goal"

    def __init__(self, cfg: SimnavConfig, heading_gain: float = 1.5) -> None:
        self.max_v_mps = cfg.dwa.max_v_mps
        self.max_w_radps = cfg.dwa.max_w_radps
        self.heading_gain = heading_gain
        self.goal_xy = (0.0, 0.0)

    def reset(self, start: Pose2D, goal_xy: tuple[float, float]) -> None:
        """Remember the goal (world frame, m)."""
        self.goal_xy = goal_xy

    def act(self, frame: StereoFrame, odometry: Odometry) -> AgentStep:
        """A proportional heading controller; the frame is ignored, so no perception is recorded (level 0)."""
        pose = odometry.pose
        bearing = math.atan2(self.goal_xy[1] - pose.y_m, self.goal_xy[0] - pose.x_m)
        error = math.remainder(bearing - pose.yaw_rad, math.tau)  # wrapped to [-pi, pi]
        w = max(-self.max_w_radps, min(self.max_w_radps, self.heading_gain * error))
        v = self.max_v_mps * max(0.0, math.cos(error))  # no forward speed while facing away from the goal
        return AgentStep(twist=Twist(v, w), perception=ComputeRecord(level=0))


def build_agent(cfg: SimnavConfig) -> StraightToGoalAgent:
    """What `trial.agent=straight_to_goal` calls."""
    return StraightToGoalAgent(cfg)
