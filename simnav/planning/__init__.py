"""Planning: a global grid planner and the DWA local planner over costmaps (numpy only)."""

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

__all__ = [
    "DwaPlanner",
    "DwaResult",
    "GlobalPlanner",
    "PlanResult",
    "astar",
    "densify",
    "dynamic_window",
    "local_path",
    "rollout",
    "rollout_horizons",
    "rollout_steps",
    "sample_velocities",
]
