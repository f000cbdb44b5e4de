"""Cost values and inflation, following ROS costmap_2d's conventions.

A cell's cost is a uint8: 0 free, 1..252 inflated (the robot centre here puts its footprint near an obstacle),
253 inscribed (the centre here certainly puts the footprint on an obstacle), 254 lethal (an obstacle), 255 unknown.
Inflated cost decays exponentially with the distance d beyond the inscribed radius r_i:
`252 * exp(-decay_per_m * (d - r_i))` out to the inflation radius, as costmap_2d's InflationLayer does.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

COST_FREE = 0
COST_INSCRIBED = 253
COST_LETHAL = 254
COST_UNKNOWN = 255
MAX_INFLATED_COST = 252


def distance_to_obstacles(lethal: np.ndarray, resolution_m: float) -> np.ndarray:
    """Euclidean distance from every cell centre to the nearest lethal cell centre.

    Args:
        lethal: (nx, ny) bool obstacle mask.
        resolution_m: cell edge (m).

    Returns:
        (nx, ny) float32 distances (m); 0 on obstacles, +inf everywhere when there is no obstacle.
    """
    if not lethal.any():
        return np.full(lethal.shape, np.inf, dtype=np.float32)
    return ndimage.distance_transform_edt(~lethal, sampling=resolution_m).astype(np.float32)


def inflate(distance_m: np.ndarray, inscribed_radius_m: float, inflation_radius_m: float,
            decay_per_m: float) -> np.ndarray:
    """Cost of every cell from its distance to the nearest obstacle.

    Args:
        distance_m: (nx, ny) distance to the nearest lethal cell (m), as from `distance_to_obstacles`.
        inscribed_radius_m: radius of the largest circle inside the footprint (m).
        inflation_radius_m: cost falls to 0 beyond this distance (m).
        decay_per_m: exponential decay rate of the inflated cost (1/m; costmap_2d's cost_scaling_factor).

    Returns:
        (nx, ny) uint8 costs (unknown is not set here).
    """
    d = distance_m
    decay = MAX_INFLATED_COST * np.exp(-decay_per_m * np.maximum(d - inscribed_radius_m, 0.0))
    cost = np.where(d <= inflation_radius_m, decay, 0.0).astype(np.uint8)
    cost[d <= inscribed_radius_m] = COST_INSCRIBED
    cost[d == 0] = COST_LETHAL
    return cost
