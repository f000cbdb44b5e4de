"""Mapping: camera-frame occupancy from any perception backend -> 2D costmaps in the odometry frame (numpy only)."""

from simnav.mapping.costmap import (
    STATE_FREE,
    STATE_OCCUPIED,
    STATE_UNKNOWN,
    Costmap,
    CostmapUpdate,
)
from simnav.mapping.footprint import Footprint
from simnav.mapping.inflation import (
    COST_FREE,
    COST_INSCRIBED,
    COST_LETHAL,
    COST_UNKNOWN,
    MAX_INFLATED_COST,
    distance_to_obstacles,
    inflate,
)
from simnav.mapping.observation import Observation

__all__ = [
    "COST_FREE",
    "COST_INSCRIBED",
    "COST_LETHAL",
    "COST_UNKNOWN",
    "MAX_INFLATED_COST",
    "STATE_FREE",
    "STATE_OCCUPIED",
    "STATE_UNKNOWN",
    "Costmap",
    "CostmapUpdate",
    "Footprint",
    "Observation",
    "distance_to_obstacles",
    "inflate",
]
