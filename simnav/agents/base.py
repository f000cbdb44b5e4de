"""The agent interface the trial loop and the gymnasium environment drive.

An agent turns what the robot has (a stereo frame, odometry, the goal) into a velocity command each control tick.
How `trial.agent` finds one is in simnav.agents.loading.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

from simnav.types import ComputeRecord, Odometry, Pose2D, StereoFrame, Twist
from simnav.voxels import OccupancyPyramid


@dataclass
class AgentStep:
    """An agent's answer for one control tick and what it cost.

    Attributes:
        twist: the velocity command (robot frame).
        perception: the perception backend's compute record (level, MACs, stage ms, active voxels).
        mapping_ms: wall time of the costmap update (ms).
        planner_ms: wall time of global + local planning (ms).
        recovery: whether a recovery behaviour produced the command.
        info: free-form diagnostics.
        occupancy: the camera-frame occupancy perceived this tick (None when the tick was not perceived or the
            agent keeps none); `trial.score_perception` scores it against the truth.
        mapped_voxels: obstacle voxels integrated into the costmaps this tick.
        trajectories: local-planner rollouts scored this tick.
        replans: global-planner searches run this tick.

    The perception record's work and the last three counts are what the `device` latency model charges
    (simnav.trials.device); an agent that leaves them at 0 is charged only the profile's fixed costs.
    """

    twist: Twist
    perception: ComputeRecord
    mapping_ms: float = 0.0
    planner_ms: float = 0.0
    recovery: bool = False
    info: dict[str, Any] = field(default_factory=dict)
    occupancy: OccupancyPyramid | None = None
    mapped_voxels: int = 0
    trajectories: int = 0
    replans: int = 0


class Agent(Protocol):
    """A navigation agent: perception + early exit + mapping + planning."""

    name: str

    def reset(self, start: Pose2D, goal_xy: tuple[float, float]) -> None:
        """Prepare for a new trial from `start` to `goal_xy` (world frame)."""
        ...

    def act(self, frame: StereoFrame, odometry: Odometry) -> AgentStep:
        """The command for this tick, from the latest frame and odometry."""
        ...

    # Optional: `costmap_image() -> (H, W, 3) uint8` is drawn into trial videos when an agent has it.

