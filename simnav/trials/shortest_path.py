"""Geodesic distances on the ground-truth map: the shortest feasible path of SPL and the stuck rule's progress.

Both come from one field: the length of the shortest path from every cell of the true obstacle grid to the goal
region, through space the robot fits in (8-connected cells, Dijkstra from every goal cell at once).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from simnav.body import JACKAL
from simnav.types import Pose2D

#: (xmin, xmax, ymin, ymax) of a grid's outer edges (m).
Extent = tuple[float, float, float, float]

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


def ground_truth_grid(distance_xy: Callable[[np.ndarray], np.ndarray], bounds_xy: tuple[float, float, float, float],
                      resolution_m: float = 0.05) -> tuple[np.ndarray, Extent]:
    """Rasterise obstacle footprints: (rows = y, cols = x) bool grid and its extent (xmin, xmax, ymin, ymax)."""
    xmin, ymin, xmax, ymax = bounds_xy
    xs = np.arange(xmin, xmax + resolution_m, resolution_m)
    ys = np.arange(ymin, ymax + resolution_m, resolution_m)
    gx, gy = np.meshgrid(xs, ys)
    occupied = distance_xy(np.stack([gx.ravel(), gy.ravel()], axis=1)).reshape(gy.shape) <= 0.0
    half = resolution_m / 2
    return occupied, (xs[0] - half, xs[-1] + half, ys[0] - half, ys[-1] + half)


@dataclass(frozen=True)
class GoalDistanceField:
    """Geodesic distance (m) to the goal region from every cell of a ground-truth grid.

    Attributes:
        distance_m: (rows = y, cols = x) float64; inf where no feasible path reaches the goal. A cell the robot
            does not fit in (nearer an obstacle than the field's clearance) holds the distance of the nearest
            cell it fits in plus the straight line to it, so a robot brushing a wall still has a finite distance.
        extent: (xmin, xmax, ymin, ymax) of the grid's outer edges (m, world frame).
        clearance_m: the inflation the paths kept from obstacles (the robot's half width, or 0 where the robot
            fits nowhere between start and goal).
    """

    distance_m: np.ndarray
    extent: Extent
    clearance_m: float

    def at(self, x_m: float, y_m: float) -> float:
        """Geodesic distance (m) from world point (x, y) to the goal region."""
        return float(self.distance_m[grid_cell(self.distance_m.shape, self.extent, x_m, y_m)])


def grid_cell(shape: tuple[int, int], extent: Extent, x_m: float, y_m: float) -> tuple[int, int]:
    """(row, col) of the cell holding world point (x, y), clipped to the grid.

    `shape` is a (rows = y, cols = x) grid's, `extent` its outer edges (xmin, xmax, ymin, ymax; m).
    """
    rows, cols = shape
    res = (extent[1] - extent[0]) / cols
    return (min(max(int((y_m - extent[2]) / res), 0), rows - 1),
            min(max(int((x_m - extent[0]) / res), 0), cols - 1))


def goal_distance_field(obstacles: np.ndarray, extent: Extent, goal_xy: tuple[float, float],
                        goal_tolerance_m: float, start: Pose2D | None = None,
                        clearance_m: float = ROBOT_HALF_WIDTH_M) -> GoalDistanceField | None:
    """The geodesic distance to the goal region from every cell, through space the robot fits in.

    The obstacle grid is inflated by `clearance_m` (the robot's half width); if that leaves the goal region (or,
    given `start`, the start) cut off, the point-robot field (no inflation) is used instead: the robot cannot
    succeed without touching anything, and its distance is still measured. The goal region is the disc of the
    success tolerance, as success is judged; the start cell counts as free, as the robot stands there.

    Args:
        obstacles: (rows = y, cols = x) bool grid of obstacle footprints (`ground_truth_grid`).
        extent: (xmin, xmax, ymin, ymax) of the grid's outer edges (m).
        goal_xy: goal position (world, m).
        goal_tolerance_m: success radius (m).
        start: start pose (world); None: no start to connect.
        clearance_m: inflation radius (m).

    Returns:
        The field, or None when no path exists even for a point robot (from the start, if given).
    """
    rows, cols = obstacles.shape
    resolution = (extent[1] - extent[0]) / cols
    xs = extent[0] + (np.arange(cols) + 0.5) * resolution
    ys = extent[2] + (np.arange(rows) + 0.5) * resolution
    gx, gy = np.meshgrid(xs, ys)
    in_goal = np.hypot(gx - goal_xy[0], gy - goal_xy[1]) <= goal_tolerance_m
    distance_to_obstacle = ndimage.distance_transform_edt(~obstacles) * resolution
    start_cell = grid_cell((rows, cols), extent, start.x_m, start.y_m) if start is not None else None
    for margin in (clearance_m, 0.0):
        free = distance_to_obstacle > margin
        if start_cell is not None:
            free[start_cell] = True
        goal_cells = np.flatnonzero(in_goal & free)
        if not goal_cells.size:
            continue
        dist = dijkstra(_grid_graph(free, resolution).tocsr(), indices=goal_cells, min_only=True).reshape(rows, cols)
        if start_cell is not None and not np.isfinite(dist[start_cell]):
            continue
        # Cells the robot does not fit in: the nearest free cell's distance plus the straight line to it.
        gap_px, (near_r, near_c) = ndimage.distance_transform_edt(~free, return_indices=True)
        return GoalDistanceField(np.where(free, dist, dist[near_r, near_c] + gap_px * resolution), extent, margin)
    return None


def shortest_path_length(obstacles: np.ndarray, extent: Extent, start: Pose2D, goal_xy: tuple[float, float],
                         goal_tolerance_m: float, clearance_m: float = ROBOT_HALF_WIDTH_M) -> float | None:
    """Geodesic distance (m) from the start to the goal region through space the robot fits in.

    The obstacle grid is inflated by `clearance_m` (the robot's half width); if that leaves no way, the
    robot cannot succeed without touching anything and the point-robot distance is returned instead
    (`goal_distance_field`).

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
    field = goal_distance_field(obstacles, extent, goal_xy, goal_tolerance_m, start, clearance_m)
    return None if field is None else field.at(start.x_m, start.y_m)
