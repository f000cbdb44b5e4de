"""Shortest feasible path length on the ground-truth map: the l of SPL."""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from simnav.body import JACKAL
from simnav.types import Pose2D

# Half the robot's width (m): a path whose cells keep this far from obstacles is one the robot fits along.
ROBOT_HALF_WIDTH_M = JACKAL.width_m / 2


def _grid_graph(free: np.ndarray, resolution_m: float) -> coo_matrix:
    """8-connected graph over free cells of a (rows, cols) grid, edge weights in metres."""
    rows, cols = free.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    src, dst, weight = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        a = free[r0:r1, c0:c1] & free[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
        src.append(index[r0:r1, c0:c1][a])
        dst.append(index[r0 + dr:r1 + dr, c0 + dc:c1 + dc][a])
        weight.append(np.full(int(a.sum()), math.hypot(dr, dc) * resolution_m))
    s, d, w = np.concatenate(src), np.concatenate(dst), np.concatenate(weight)
    return coo_matrix((np.concatenate([w, w]), (np.concatenate([s, d]), np.concatenate([d, s]))),
                      shape=(rows * cols, rows * cols))


def shortest_path_length(obstacles: np.ndarray, extent: tuple[float, float, float, float], start: Pose2D,
                         goal_xy: tuple[float, float], goal_tolerance_m: float,
                         clearance_m: float = ROBOT_HALF_WIDTH_M) -> float | None:
    """Geodesic distance (m) from the start to the goal region through space the robot fits in.

    The obstacle grid is inflated by `clearance_m` (the robot's half width); if that leaves no way, the
    robot cannot succeed without touching anything and the point-robot distance is returned instead. The goal
    region is the disc of the success tolerance, as success is judged.

    Args:
        obstacles: (rows = y, cols = x) bool grid of obstacle footprints.
        extent: (xmin, xmax, ymin, ymax) of the grid's outer edges (m).
        start: start pose (world).
        goal_xy: goal position (world).
        goal_tolerance_m: success radius (m).
        clearance_m: inflation radius (m).

    Returns:
        The length in metres, or None when no path exists even for a point robot.
    """
    rows, cols = obstacles.shape
    resolution = (extent[1] - extent[0]) / cols
    xs = extent[0] + (np.arange(cols) + 0.5) * resolution
    ys = extent[2] + (np.arange(rows) + 0.5) * resolution
    gx, gy = np.meshgrid(xs, ys)
    in_goal = np.hypot(gx - goal_xy[0], gy - goal_xy[1]) <= goal_tolerance_m
    start_cell = (int(np.clip((start.y_m - extent[2]) / resolution, 0, rows - 1)),
                  int(np.clip((start.x_m - extent[0]) / resolution, 0, cols - 1)))
    distance_to_obstacle = ndimage.distance_transform_edt(~obstacles) * resolution
    for margin in (clearance_m, 0.0):
        free = distance_to_obstacle > margin
        free[start_cell] = True
        if not (free & in_goal).any():
            continue
        graph = _grid_graph(free, resolution).tocsr()
        dist = dijkstra(graph, indices=start_cell[0] * cols + start_cell[1])
        best = dist.reshape(rows, cols)[in_goal & free].min()
        if np.isfinite(best):
            return float(best)
    return None
