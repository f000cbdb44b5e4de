"""Camera-frame voxel grids and octree pyramids: the one place that defines their axes and bounds.

Convention (the paper's, StereoVoxelNet section "ground truth"):
- The grid lives in the left camera's OpenCV optical frame: x right, y down, z forward (metres).
- A grid of `n` voxels of edge `voxel_size_m` spans
  x in [x_min_m, x_min_m + n*s), y in [y_min_m, y_min_m + n*s), z in [z_min_m, z_min_m + n*s).
- Arrays are indexed `grid[ix, iy, iz]` with `ix = floor((x - x_min_m) / s)` and likewise for y and z, so index 0
  is the left / top / nearest slab. With the paper's own-robot preset (64 voxels of 0.1 m,
  x_min -3.2, y_min -6.3, z_min 0) that is x in [-3.2, 3.2), y in [-6.3, 0.1), z in [0, 6.4).
- Level 1 is the coarsest grid (n/8 per side, 8^3 for n = 64), level 4 the finest (n per side). Coarser levels are
  the max-pool of the finest one by 2, 4 and 8, so a coarse voxel is occupied iff any voxel inside it is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NUM_LEVELS = 4


@dataclass(frozen=True)
class VoxelGridSpec:
    """Bounds and resolution of the finest voxel grid (camera optical frame).

    Attributes:
        n_voxels: voxels per side at the finest level; divisible by 8 (8^3 ... n^3 pyramid).
        voxel_size_m: edge of a finest-level voxel (m).
        x_min_m: left bound (m, camera x is right).
        y_min_m: top bound (m, camera y is down).
        z_min_m: near bound (m, camera z is forward).
    """

    n_voxels: int = 64
    voxel_size_m: float = 0.1
    x_min_m: float = -3.2
    y_min_m: float = -6.3
    z_min_m: float = 0.0

    def __post_init__(self) -> None:
        if self.n_voxels < 8 or self.n_voxels % 8:
            raise ValueError(f"n_voxels must be a positive multiple of 8, got {self.n_voxels}")
        if self.voxel_size_m <= 0:
            raise ValueError(f"voxel_size_m must be > 0, got {self.voxel_size_m}")

    @property
    def min_m(self) -> np.ndarray:
        """(3,) lower corner of the grid (m)."""
        return np.array([self.x_min_m, self.y_min_m, self.z_min_m])

    @property
    def max_m(self) -> np.ndarray:
        """(3,) upper corner of the grid (m), exclusive."""
        return self.min_m + self.n_voxels * self.voxel_size_m

    def level_size(self, level: int) -> int:
        """Voxels per side at `level` (1 = coarsest ... 4 = finest)."""
        if not 1 <= level <= NUM_LEVELS:
            raise ValueError(f"level must be in 1..{NUM_LEVELS}, got {level}")
        return self.n_voxels >> (NUM_LEVELS - level)

    def level_voxel_size_m(self, level: int) -> float:
        """Edge of a voxel at `level` (m)."""
        return self.voxel_size_m * (self.n_voxels // self.level_size(level))

    def centres(self, level: int = NUM_LEVELS) -> np.ndarray:
        """Centres of every voxel at `level` in the camera frame, shape (g, g, g, 3), metres."""
        g = self.level_size(level)
        s = self.level_voxel_size_m(level)
        axis = (np.arange(g) + 0.5) * s
        ix, iy, iz = np.meshgrid(axis, axis, axis, indexing="ij")
        return np.stack([ix, iy, iz], axis=-1) + self.min_m

    def indices_to_points(self, indices: np.ndarray, level: int = NUM_LEVELS) -> np.ndarray:
        """Voxel indices (N, 3) at `level` -> voxel centres (N, 3) in the camera frame (m)."""
        s = self.level_voxel_size_m(level)
        return (np.asarray(indices, dtype=np.float64) + 0.5) * s + self.min_m


def voxelize_points(points_cam: np.ndarray, spec: VoxelGridSpec) -> np.ndarray:
    """Mark every finest-level voxel that holds at least one point.

    Args:
        points_cam: (N, 3) points in the camera optical frame (m). Points outside the grid are ignored.
        spec: grid bounds and resolution.

    Returns:
        (n, n, n) bool grid indexed [ix, iy, iz].
    """
    n = spec.n_voxels
    grid = np.zeros((n, n, n), dtype=bool)
    if len(points_cam) == 0:
        return grid
    idx = np.floor((np.asarray(points_cam, dtype=np.float64) - spec.min_m) / spec.voxel_size_m).astype(np.int64)
    inside = np.all((idx >= 0) & (idx < n), axis=1)
    idx = idx[inside]
    grid[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    return grid


def halve(grid: np.ndarray) -> np.ndarray:
    """Max-pool a cubic grid (g, g, g) with even g by 2 along every axis -> (g/2, g/2, g/2).

    Three elementwise maxima of strided halves: about 80x faster than a reduction over a (g/2, 2, ...) reshape,
    which numpy runs over non-contiguous axes. It is on every tick of the oracle and SGBM backends.
    """
    x = np.maximum(grid[0::2], grid[1::2])
    x = np.maximum(x[:, 0::2], x[:, 1::2])
    return np.maximum(x[:, :, 0::2], x[:, :, 1::2])


def max_pool(grid: np.ndarray, factor: int) -> np.ndarray:
    """Max-pool a cubic grid (g, g, g) by an integer `factor` along every axis -> (g/f, g/f, g/f)."""
    g = grid.shape[0]
    if factor < 1 or g % factor:
        raise ValueError(f"grid size {g} is not divisible by {factor}")
    while factor > 1 and factor % 2 == 0:
        grid, factor = halve(grid), factor // 2
    if factor == 1:
        return grid
    c = grid.shape[0] // factor
    return grid.reshape(c, factor, c, factor, c, factor).max(axis=(1, 3, 5))


@dataclass(frozen=True)
class OccupancyPyramid:
    """Occupancy probabilities for the decoded octree levels of one frame.

    Attributes:
        spec: the finest grid's bounds (camera optical frame).
        probabilities: one float32 array per decoded level, coarse to fine; level l has shape
            (g_l, g_l, g_l) with g_l = spec.level_size(l), indexed [ix, iy, iz]. A pyramid decoded only to
            level 2 holds two arrays.
    """

    spec: VoxelGridSpec
    probabilities: tuple[np.ndarray, ...]

    @property
    def max_level(self) -> int:
        """Finest level present (1..4)."""
        return len(self.probabilities)

    def probability(self, level: int) -> np.ndarray:
        """Occupancy probability grid at `level` (1-based)."""
        if not 1 <= level <= self.max_level:
            raise ValueError(f"level {level} not decoded; this pyramid holds levels 1..{self.max_level}")
        return self.probabilities[level - 1]

    def binary(self, level: int, threshold: float = 0.5) -> np.ndarray:
        """Occupied voxels at `level`: probability >= threshold, a bool grid."""
        return self.probability(level) >= threshold

    def finest_binary(self) -> np.ndarray:
        """The binary grid of the finest decoded level."""
        return self.binary(self.max_level)

    @classmethod
    def from_finest(cls, finest: np.ndarray, spec: VoxelGridSpec) -> OccupancyPyramid:
        """Build all levels from a finest-level bool or probability grid by max-pooling."""
        levels = [np.asarray(finest, dtype=np.float32)]
        for _ in range(NUM_LEVELS - 1):
            levels.append(halve(levels[-1]))
        return cls(spec=spec, probabilities=tuple(reversed(levels)))


def backproject_depth(depth_m: np.ndarray, K: np.ndarray, max_depth_m: float | None = None) -> np.ndarray:
    """Back-project a z-depth image into camera-frame points.

    Args:
        depth_m: (H, W) z-depth (m); non-finite or non-positive values are skipped.
        K: (3, 3) pinhole intrinsics.
        max_depth_m: drop pixels at or beyond this depth (e.g. the far plane: nothing was hit there).

    Returns:
        (N, 3) float64 points in the camera optical frame (m).
    """
    h, w = depth_m.shape
    valid = np.isfinite(depth_m) & (depth_m > 0)
    if max_depth_m is not None:
        valid &= depth_m < max_depth_m
    v, u = np.nonzero(valid)
    z = depth_m[v, u].astype(np.float64)
    x = (u - K[0, 2]) * z / K[0, 0]
    y = (v - K[1, 2]) * z / K[1, 1]
    return np.stack([x, y, z], axis=1)


def depth_to_occupancy(depth_m: np.ndarray, K: np.ndarray, spec: VoxelGridSpec,
                       max_depth_m: float | None = None) -> OccupancyPyramid:
    """Back-project a z-depth image, keep the points inside the ROI and voxelise them into a pyramid.

    Args:
        depth_m: (H, W) z-depth of the left eye (m); invalid pixels are NaN, <= 0 or >= `max_depth_m`.
        K: (3, 3) intrinsics of the left eye.
        spec: camera-frame ROI and resolution.
        max_depth_m: pixels at or beyond this depth are dropped (the far plane: nothing was hit).

    Returns:
        A 4-level pyramid of 0/1 float32 grids, indexed [ix, iy, iz].
    """
    points = backproject_depth(depth_m, K, max_depth_m=max_depth_m)
    return OccupancyPyramid.from_finest(voxelize_points(points, spec), spec)
