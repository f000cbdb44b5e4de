"""Planning: a global grid planner and the DWA local planner (with its recovery) over costmaps (numpy only)."""

from simnav.planning.dwa import (
    DwaPlanner,
    DwaResult,
    densify,
    dynamic_window,
    local_path,
    rollout,
    rollout_horizons,
    rollout_steps,
    sample_velocities,
)
from simnav.planning.global_planner import GlobalPlanner, PlanResult, astar
from simnav.planning.motion import DriveLimits
from simnav.planning.recovery import Recovery

__all__ = [
    "DriveLimits",
    "DwaPlanner",
    "DwaResult",
    "GlobalPlanner",
    "PlanResult",
    "Recovery",
    "astar",
    "densify",
    "dynamic_window",
    "local_path",
    "rollout",
    "rollout_horizons",
    "rollout_steps",
    "sample_velocities",
]
