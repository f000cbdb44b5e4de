"""A 2D costmap in the odometry (= world) frame, fed by camera-frame occupancy from any perception backend.

Grid convention: arrays are indexed `[ix, iy]` (x first, like the voxel grids), cell (ix, iy) covers
world x in [origin_x + ix * res, origin_x + (ix + 1) * res) and likewise for y. The origin is always a multiple
of the resolution, so a rolling window that scrolls by whole cells keeps every cell's identity.

Each cell holds a log-odds occupancy and a "known" flag:
- a hit (an in-band voxel over the cell) adds `hit_log_odds`; a miss (the cell was in view, not hit, and in front of
  the first obstacle along its bearing, or with `clear_to: farthest` of the farthest) adds `miss_log_odds`; both
  are clamped to [min_log_odds, max_log_odds];
- a cell is OCCUPIED at or above `occupied_log_odds`, FREE if known and below it, UNKNOWN if never observed.
Cells outside the field of view, or behind that obstacle along their bearing (occluded), keep their value.
`clear_to: farthest` is for perception that streaks phantoms along the line of sight in front of a real surface
(stereo at a depth edge): the streak is each bearing's first hit, so the first-hit rule can never clear the
streaks of earlier frames behind this frame's one; the farthest-hit rule does, and clears what a real near obstacle
hides as well.
The cost grid (uint8, costmap_2d values) is recomputed lazily from the state: lethal obstacles, inflation around
them, unknown (255) where nothing was ever seen unless inflation makes it inscribed or lethal.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from simnav.body import JACKAL
from simnav.config import CostmapConfig
from simnav.mapping.footprint import Footprint
from simnav.mapping.inflation import (
    COST_INSCRIBED,
    COST_LETHAL,
    COST_UNKNOWN,
    distance_to_obstacles,
    inflate,
)
from simnav.mapping.observation import Observation
from simnav.types import CameraModel
from simnav.voxels import OccupancyPyramid

log = logging.getLogger(__name__)

STATE_UNKNOWN = -1
STATE_FREE = 0
STATE_OCCUPIED = 1

# Footprint samples: the outline ring at most a cell apart (and at most the default local cell), so no obstacle
# cell slips between two outline samples; a coarser interior lattice, which only has to notice an obstacle that
# appears inside the footprint (one first seen at close range marks a whole 0.1 m voxel at least).
FOOTPRINT_OUTLINE_SPACING_M = 0.05
FOOTPRINT_INTERIOR_SPACING_M = 0.15


@dataclass(frozen=True)
class CostmapUpdate:
    """What one observation changed.

    Attributes:
        hit_cells: cells that received a hit.
        miss_cells: cells that received a miss (seen free).
        obstacle_voxels: in-band occupied voxels in the observation.
    """

    hit_cells: int
    miss_cells: int
    obstacle_voxels: int


def _shift(grid: np.ndarray, dx: int, dy: int, fill: float | bool) -> np.ndarray:
    """Content of `grid` moved by (-dx, -dy) cells (the window moved by (+dx, +dy)); vacated cells get `fill`."""
    nx, ny = grid.shape
    out = np.full_like(grid, fill)
    if abs(dx) >= nx or abs(dy) >= ny:
        return out
    src_x = slice(max(dx, 0), nx + min(dx, 0))
    dst_x = slice(max(-dx, 0), nx + min(-dx, 0))
    src_y = slice(max(dy, 0), ny + min(dy, 0))
    dst_y = slice(max(-dy, 0), ny + min(-dy, 0))
    out[dst_x, dst_y] = grid[src_x, src_y]
    return out


class Costmap:
    """A rolling (robot-centred) or fixed 2D costmap.

    Use `Costmap.local(cfg)` for the move_base-like rolling window and `Costmap.global_map(cfg, centre_xy)` or
    `Costmap.covering(cfg, points_xy, margin_m)` for a fixed map that serves the global planner; both take the
    same observations.
    """

    def __init__(self, cfg: CostmapConfig, shape: tuple[int, int], resolution_m: float,
                 origin_xy: tuple[float, float] = (0.0, 0.0), rolling: bool = False) -> None:
        """Create an all-unknown map.

        Args:
            cfg: mapping parameters (height band, log-odds, inflation, footprint padding).
            shape: (nx, ny) cells.
            resolution_m: cell edge (m).
            origin_xy: world xy of the lower corner of cell (0, 0) (m); snapped down to a multiple of the
                resolution.
            rolling: whether `recenter` moves the window (else it is fixed and `recenter` does nothing).
        """
        if shape[0] < 1 or shape[1] < 1 or resolution_m <= 0:
            raise ValueError(f"bad costmap geometry: shape {shape}, resolution {resolution_m}")
        self.cfg = cfg
        self.resolution_m = float(resolution_m)
        self.shape = (int(shape[0]), int(shape[1]))
        self.rolling = rolling
        self._origin_cells = np.floor(np.asarray(origin_xy, dtype=np.float64) / resolution_m + 1e-9).astype(np.int64)
        # The robot's outline with the planners' own margin: the robot is not a setting, the margin is.
        self.footprint = Footprint.rectangle(JACKAL.length_m, JACKAL.width_m, cfg.footprint_padding_m,
                                             spacing_m=min(resolution_m, FOOTPRINT_OUTLINE_SPACING_M),
                                             interior_spacing_m=FOOTPRINT_INTERIOR_SPACING_M)
        self.log_odds = np.zeros(self.shape, dtype=np.float32)
        self.known = np.zeros(self.shape, dtype=bool)
        self._invalidate()

    # ------------------------------------------------------------------ construction

    @classmethod
    def local(cls, cfg: CostmapConfig, centre_xy: tuple[float, float] = (0.0, 0.0)) -> Costmap:
        """The rolling window: `cfg.size_m` square at `cfg.resolution_m`, centred on `centre_xy` (m, world)."""
        n = max(1, round(cfg.size_m / cfg.resolution_m))
        cmap = cls(cfg, (n, n), cfg.resolution_m, rolling=True)
        cmap.recenter(centre_xy)
        return cmap

    @classmethod
    def global_map(cls, cfg: CostmapConfig, centre_xy: tuple[float, float]) -> Costmap:
        """A fixed `cfg.global_size_m` square at `cfg.global_resolution_m` centred on `centre_xy` (m, world)."""
        n = max(1, round(cfg.global_size_m / cfg.global_resolution_m))
        half = n * cfg.global_resolution_m / 2
        return cls(cfg, (n, n), cfg.global_resolution_m, (centre_xy[0] - half, centre_xy[1] - half))

    @classmethod
    def covering(cls, cfg: CostmapConfig, points_xy: np.ndarray, margin_m: float = 5.0,
                 resolution_m: float | None = None) -> Costmap:
        """A fixed map over the bounding box of `points_xy` (e.g. start and goal) grown by `margin_m`.

        Args:
            cfg: mapping parameters.
            points_xy: (K, 2) world points to cover (m).
            margin_m: margin on every side (m).
            resolution_m: cell edge (m); None = `cfg.global_resolution_m`.
        """
        res = cfg.global_resolution_m if resolution_m is None else resolution_m
        pts = np.atleast_2d(np.asarray(points_xy, dtype=np.float64))
        lo = pts.min(axis=0) - margin_m
        hi = pts.max(axis=0) + margin_m
        shape = tuple(int(v) for v in np.maximum(np.ceil((hi - lo) / res), 1).astype(int) + 1)
        return cls(cfg, shape, res, (float(lo[0]), float(lo[1])))

    # ------------------------------------------------------------------ geometry

    @property
    def origin_xy(self) -> np.ndarray:
        """(2,) world xy of the lower corner of cell (0, 0) (m)."""
        return self._origin_cells * self.resolution_m

    @property
    def size_m(self) -> tuple[float, float]:
        """Extent along world x and y (m)."""
        return self.shape[0] * self.resolution_m, self.shape[1] * self.resolution_m

    @property
    def bounds_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """((2,) lower, (2,) upper) world corners of the map (m)."""
        lo = self.origin_xy
        return lo, lo + np.array(self.size_m)

    def world_to_cell(self, points_xy: np.ndarray) -> np.ndarray:
        """World xy (..., 2) (m) -> integer cells (..., 2) [ix, iy]; may lie outside the map (see `in_bounds`)."""
        p = np.asarray(points_xy, dtype=np.float64)
        return np.floor((p - self.origin_xy) / self.resolution_m).astype(np.int64)

    def cell_to_world(self, cells: np.ndarray) -> np.ndarray:
        """Integer cells (..., 2) [ix, iy] -> world xy of their centres (..., 2) (m)."""
        return (np.asarray(cells, dtype=np.float64) + 0.5) * self.resolution_m + self.origin_xy

    def in_bounds(self, cells: np.ndarray) -> np.ndarray:
        """Whether cells (..., 2) lie inside the map -> bool (...)."""
        c = np.asarray(cells)
        return (c[..., 0] >= 0) & (c[..., 0] < self.shape[0]) & (c[..., 1] >= 0) & (c[..., 1] < self.shape[1])

    def cell_centres(self) -> np.ndarray:
        """(nx, ny, 2) world xy of every cell centre (m)."""
        ix, iy = np.meshgrid(np.arange(self.shape[0]), np.arange(self.shape[1]), indexing="ij")
        return self.cell_to_world(np.stack([ix, iy], axis=-1))

    @property
    def inscribed_radius_m(self) -> float:
        """Inscribed radius of the padded footprint (m): cells this close to an obstacle are INSCRIBED."""
        return self.footprint.inscribed_radius_m

    # ------------------------------------------------------------------ rolling

    def recenter(self, centre_xy: tuple[float, float] | np.ndarray) -> None:
        """Move a rolling window so that it is centred on `centre_xy` (m, world); cells that scroll in are unknown.

        A fixed map ignores this.
        """
        if not self.rolling:
            return
        c = np.floor(np.asarray(centre_xy, dtype=np.float64)[:2] / self.resolution_m).astype(np.int64)
        new_origin = c - np.array(self.shape) // 2
        dx, dy = (int(v) for v in new_origin - self._origin_cells)
        if dx == 0 and dy == 0:
            return
        self.log_odds = _shift(self.log_odds, dx, dy, 0.0)
        self.known = _shift(self.known, dx, dy, False)
        self._origin_cells = new_origin
        self._invalidate()

    # ------------------------------------------------------------------ updates

    def update(self, occupancy: OccupancyPyramid, world_T_cam: np.ndarray, camera: CameraModel,
               level: int | None = None, robot_xy: tuple[float, float] | np.ndarray | None = None) -> CostmapUpdate:
        """Integrate one frame of camera-frame occupancy.

        Args:
            occupancy: the perception result (left optical frame, any backend).
            world_T_cam: (4, 4) pose of the left optical frame in the world (odometry) frame.
            camera: intrinsics of the left eye.
            level: pyramid level to use; None = the finest decoded.
            robot_xy: where to centre a rolling window (m, world); None = under the camera.

        Returns:
            Counts of what changed.
        """
        obs = Observation.from_occupancy(occupancy, world_T_cam, camera, self.cfg, level)
        return self.integrate(obs, robot_xy)

    def integrate(self, obs: Observation, robot_xy: tuple[float, float] | np.ndarray | None = None) -> CostmapUpdate:
        """Integrate a projected observation (lets a local and a global map share one projection).

        Args:
            obs: the frame's in-band obstacles and camera geometry.
            robot_xy: where to centre a rolling window (m, world); None = under the camera.

        Returns:
            Counts of what changed.
        """
        self.recenter(obs.camera_xy if robot_xy is None else robot_xy)
        cfg = self.cfg
        hits = np.zeros(self.shape, dtype=bool)
        if len(obs.obstacles_world):
            rng = np.hypot(*(obs.obstacles_world[:, :2] - obs.camera_xy).T)
            near = Observation(obs.obstacles_world[rng <= cfg.obstacle_range_m], obs.voxel_size_m,
                               obs.cam_axes_world, obs.cam_origin_world, obs.camera, obs.spec, obs.level, obs.band_m)
            cells = self.world_to_cell(near.footprint_points(self.resolution_m))
            cells = cells[self.in_bounds(cells)]
            hits[cells[:, 0], cells[:, 1]] = True
        misses = self._misses(obs, hits) if cfg.clearing else np.zeros(self.shape, dtype=bool)
        lo = self.log_odds
        lo[hits] += cfg.hit_log_odds
        lo[misses] += cfg.miss_log_odds
        np.clip(lo, cfg.min_log_odds, cfg.max_log_odds, out=lo)
        self.known |= hits | misses
        self._invalidate()
        return CostmapUpdate(int(hits.sum()), int(misses.sum()), len(obs.obstacles_world))

    def _misses(self, obs: Observation, hits: np.ndarray) -> np.ndarray:
        """Cells seen free this frame: in view, in raytrace range, not hit, in front of their bearing's limit.

        The limit is the bearing's first hit, or its farthest with `costmap.clear_to: farthest`.
        """
        cfg = self.cfg
        misses = np.zeros(self.shape, dtype=bool)
        # Only cells under the ROI and within raytrace range can be seen; bound the work to their bounding box.
        roi_lo, roi_hi = obs.roi_bounds_xy()
        reach = np.array([cfg.raytrace_range_m, cfg.raytrace_range_m])
        lo = np.maximum(roi_lo, obs.camera_xy - reach)
        hi = np.minimum(roi_hi, obs.camera_xy + reach)
        c_lo = np.maximum(self.world_to_cell(lo), 0)
        c_hi = np.minimum(self.world_to_cell(hi), np.array(self.shape) - 1)
        if np.any(c_hi < c_lo):
            return misses
        ix = np.arange(c_lo[0], c_hi[0] + 1)
        iy = np.arange(c_lo[1], c_hi[1] + 1)
        gx, gy = np.meshgrid(ix, iy, indexing="ij")
        cells = np.stack([gx.ravel(), gy.ravel()], axis=1)
        centres = self.cell_to_world(cells)
        d = centres - obs.camera_xy
        r = np.hypot(d[:, 0], d[:, 1])
        keep = (r <= cfg.raytrace_range_m) & ~hits[cells[:, 0], cells[:, 1]]
        cells, centres, d, r = cells[keep], centres[keep], d[keep], r[keep]
        bins = np.floor((np.arctan2(d[:, 1], d[:, 0]) + math.pi) / cfg.bearing_bin_rad).astype(np.int64)
        limit = obs.hit_range(cfg.bearing_bin_rad, cfg.clear_to)
        in_front = r < limit[bins % len(limit)]
        cells, centres = cells[in_front], centres[in_front]
        seen = obs.observable(centres)
        cells = cells[seen]
        misses[cells[:, 0], cells[:, 1]] = True
        return misses

    def mark_obstacles_world(self, points_xy: np.ndarray) -> None:
        """Make the cells under world points (N, 2) (m) certain obstacles (tests, scripted maps, priors)."""
        self._set_cells(points_xy, self.cfg.max_log_odds)

    def mark_free_world(self, points_xy: np.ndarray) -> None:
        """Make the cells under world points (N, 2) (m) certainly free."""
        self._set_cells(points_xy, self.cfg.min_log_odds)

    def _set_cells(self, points_xy: np.ndarray, log_odds: float) -> None:
        cells = self.world_to_cell(np.atleast_2d(np.asarray(points_xy, dtype=np.float64)))
        cells = cells[self.in_bounds(cells)]
        self.log_odds[cells[:, 0], cells[:, 1]] = log_odds
        self.known[cells[:, 0], cells[:, 1]] = True
        self._invalidate()

    def reset(self) -> None:
        """Forget everything (all cells unknown)."""
        self.log_odds[:] = 0.0
        self.known[:] = False
        self._invalidate()

    # ------------------------------------------------------------------ derived grids

    def _invalidate(self) -> None:
        self._state: np.ndarray | None = None
        self._distance: np.ndarray | None = None
        self._cost: np.ndarray | None = None
        self._clearance_cost: np.ndarray | None = None
        self._lookup: dict[tuple[str, int], np.ndarray] = {}

    @property
    def occupied(self) -> np.ndarray:
        """(nx, ny) bool: cells that are obstacles."""
        return self.log_odds >= self.cfg.occupied_log_odds

    @property
    def state(self) -> np.ndarray:
        """(nx, ny) int8: STATE_OCCUPIED (1), STATE_FREE (0) or STATE_UNKNOWN (-1)."""
        if self._state is None:
            state = np.full(self.shape, STATE_UNKNOWN, dtype=np.int8)
            state[self.known] = STATE_FREE
            state[self.occupied] = STATE_OCCUPIED
            self._state = state
        return self._state

    @property
    def distance_m(self) -> np.ndarray:
        """(nx, ny) float32 distance from each cell centre to the nearest obstacle cell centre (m); inf if none."""
        if self._distance is None:
            self._distance = distance_to_obstacles(self.occupied, self.resolution_m)
        return self._distance

    @property
    def cost(self) -> np.ndarray:
        """(nx, ny) uint8 costmap_2d costs: 0 free .. 252 inflated, 253 inscribed, 254 lethal, 255 unknown."""
        if self._cost is None:
            cfg = self.cfg
            cost = inflate(self.distance_m, self.inscribed_radius_m, cfg.inflation_radius_m, cfg.inflation_decay_per_m)
            # As costmap_2d's InflationLayer: unknown stays unknown unless inflation makes it inscribed or lethal.
            cost[~self.known & (cost < COST_INSCRIBED)] = COST_UNKNOWN
            self._cost = cost
        return self._cost

    @property
    def clearance_cost(self) -> np.ndarray:
        """(nx, ny) uint8 cost of a footprint *sample point* in each cell (not of the robot centre).

        254 on obstacles, else `252 * exp(-inflation_decay_per_m * d)` out to the inflation radius (d: distance to
        the nearest obstacle), 255 where unknown.

        `cost` is inflated for the robot centre (it already includes the inscribed radius); looking it up at
        footprint points would count the robot's size twice, so every outline point within the inscribed radius
        of an obstacle would read 253 and clearance could no longer be compared. This grid is the same inflation
        with a zero radius, for the footprint samples.
        """
        if self._clearance_cost is None:
            cfg = self.cfg
            cost = inflate(self.distance_m, 0.0, cfg.inflation_radius_m, cfg.inflation_decay_per_m)
            cost[~self.known & (cost < COST_INSCRIBED)] = COST_UNKNOWN
            self._clearance_cost = cost
        return self._clearance_cost

    def _lookup_grid(self, unknown_cost: int, kind: str = "cost") -> np.ndarray:
        """A cost grid (`cost` or `clearance`) with unknown replaced by `unknown_cost`, padded by one cell of it.

        Out-of-map lookups clip onto the pad, so a single clip replaces a bounds test in the batched lookups.
        """
        grid = self._lookup.get((kind, unknown_cost))
        if grid is None:
            grid = np.full((self.shape[0] + 2, self.shape[1] + 2), unknown_cost, dtype=np.uint8)
            cost = self.cost if kind == "cost" else self.clearance_cost
            grid[1:-1, 1:-1] = np.where(cost == COST_UNKNOWN, np.uint8(unknown_cost), cost)
            self._lookup[(kind, unknown_cost)] = grid
        return grid

    def _cells_f32(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World xy -> float32 cell coordinates in the padded lookup grid (cell (0, 0) of the map is at 1)."""
        inv = np.float32(1.0 / self.resolution_m)
        ox, oy = (np.float32(v) for v in self.origin_xy)
        return ((np.asarray(x, dtype=np.float32) - ox) * inv + np.float32(1.0),
                (np.asarray(y, dtype=np.float32) - oy) * inv + np.float32(1.0))

    def _padded_lookup(self, cx: np.ndarray, cy: np.ndarray, unknown_cost: int, kind: str = "cost") -> np.ndarray:
        """Cost at float32 padded-grid cell coordinates; everything off the map lands on the pad."""
        grid = self._lookup_grid(unknown_cost, kind)
        shape = np.shape(cx)
        cx = np.atleast_1d(np.asarray(cx, dtype=np.float32))
        cy = np.atleast_1d(np.asarray(cy, dtype=np.float32))
        # Clipping in float first keeps the int conversion defined; truncation is floor on the non-negative range.
        np.clip(cx, 0.0, self.shape[0] + 1.5, out=cx)
        np.clip(cy, 0.0, self.shape[1] + 1.5, out=cy)
        flat = cx.astype(np.int32) * np.int32(self.shape[1] + 2)
        flat += cy.astype(np.int32)
        return grid.ravel()[flat].reshape(shape)

    def cost_at(self, points_xy: np.ndarray, unknown_cost: int = COST_UNKNOWN) -> np.ndarray:
        """Cost under world points.

        Args:
            points_xy: (..., 2) world xy (m).
            unknown_cost: value reported for unknown cells and for points outside the map.

        Returns:
            (...) uint8 costs.
        """
        p = np.asarray(points_xy, dtype=np.float64)
        cx, cy = self._cells_f32(p[..., 0], p[..., 1])
        return self._padded_lookup(cx, cy, unknown_cost)

    def footprint_check(self, poses: np.ndarray, unknown_cost: int = 0,
                        inscribed_collides: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Footprint cost and collision at many poses in one vectorised lookup.

        A pose collides when any footprint sample (outline, interior or centre) lies on a lethal cell: the padded
        rectangle itself touches an obstacle. With `inscribed_collides` the centre on an inscribed cell collides
        too (costmap_2d's circular-robot test); for a rectangle that is stricter than its geometry, because the
        inflation counts from obstacle cell centres and adds a cell of quantisation, enough to close BARN's
        narrowest gaps. The cost is the largest `clearance_cost` under the samples: how close the footprint
        itself comes to an obstacle.

        Args:
            poses: (..., 3) world poses (x_m, y_m, yaw_rad), e.g. (N, T, 3) rollouts.
            unknown_cost: cost of unknown and out-of-map cells; 0 treats them as free, COST_LETHAL as obstacles
                (COST_UNKNOWN keeps 255, which never counts as a collision).
            inscribed_collides: also reject a centre on an inscribed cell.

        Returns:
            ((...) uint8 max clearance cost over the footprint samples, (...) bool collides).
        """
        poses = np.asarray(poses, dtype=np.float64)
        cx, cy = self._cells_f32(poses[..., 0], poses[..., 1])
        # The footprint in cell units, rotated per pose: (..., P) in a handful of fused array passes.
        fp = (self.footprint.points / self.resolution_m).astype(np.float32)
        c = np.cos(poses[..., 2]).astype(np.float32)[..., None]
        s = np.sin(poses[..., 2]).astype(np.float32)[..., None]
        px = cx[..., None] + c * fp[:, 0] - s * fp[:, 1]
        py = cy[..., None] + s * fp[:, 0] + c * fp[:, 1]
        max_cost = self._padded_lookup(px, py, unknown_cost, "clearance").max(axis=-1)
        centre = self._padded_lookup(cx, cy, unknown_cost)
        collides = (max_cost == COST_LETHAL) | (centre == COST_LETHAL)
        if inscribed_collides:
            collides |= centre == COST_INSCRIBED
        return max_cost, collides

    def footprint_cost(self, poses: np.ndarray, unknown_cost: int = 0) -> np.ndarray:
        """(...) uint8 max footprint cost at world poses (..., 3); see `footprint_check`."""
        return self.footprint_check(poses, unknown_cost)[0]

    def footprint_collides(self, poses: np.ndarray, unknown_cost: int = 0,
                           inscribed_collides: bool = False) -> np.ndarray:
        """(...) bool collision at world poses (..., 3); see `footprint_check`."""
        return self.footprint_check(poses, unknown_cost, inscribed_collides)[1]
