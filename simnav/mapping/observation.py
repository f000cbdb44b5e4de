"""One frame of camera-frame occupancy, projected for 2D mapping: obstacle columns and what the camera saw.

The perception backends give an OccupancyPyramid in the left optical frame (x right, y down, z forward; see
simnav.voxels). For a ground robot only voxels in a height band matter: lower ones are ground (or bumps the
robot rolls over), higher ones pass above it. An `Observation` holds the in-band occupied voxel centres in the
world frame plus the camera's pose, intrinsics and voxel ROI, so that a costmap can decide which of its cells the
camera could see this frame (`observable`) and where each bearing's first obstacle lies (`first_hit_range`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simnav.config import CostmapConfig
from simnav.types import CameraModel
from simnav.voxels import OccupancyPyramid, VoxelGridSpec

# Heights sampled in the band when deciding whether a cell's column was in view: six resolve a 0.4 m band to
# 8 cm, finer than the voxels that matter.
_BAND_SAMPLES = 6


def in_band_voxels(occupancy: OccupancyPyramid, level: int, world_T_cam: np.ndarray, band_m: tuple[float, float],
                   threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """The occupied voxels of `level` whose centres lie in a world height band.

    Args:
        occupancy: camera-frame occupancy probabilities.
        level: pyramid level (1 = coarsest).
        world_T_cam: (4, 4) pose of the left optical frame in the world (world z is up).
        band_m: (min, max) world heights (m), both included.
        threshold: probability at which a voxel counts as occupied.

    Returns:
        ((K, 3) int64 voxel indices [ix, iy, iz] at `level`, (K, 3) float64 world-frame centres (m)).
    """
    world_T_cam = np.asarray(world_T_cam, dtype=np.float64)
    occupied = np.argwhere(occupancy.binary(level, threshold))
    centres_world = occupancy.spec.indices_to_points(occupied, level) @ world_T_cam[:3, :3].T + world_T_cam[:3, 3]
    z = centres_world[:, 2]
    in_band = (z >= band_m[0]) & (z <= band_m[1])
    return occupied[in_band], centres_world[in_band]


@dataclass(frozen=True)
class Observation:
    """In-band obstacles of one frame and the geometry needed to clear free space.

    Attributes:
        obstacles_world: (N, 3) float64 world-frame centres of occupied voxels inside the height band (m).
        voxel_size_m: edge of those voxels (m): the decoded level's voxel size.
        cam_axes_world: (3, 3) columns are the camera's x (right), y (down) and z (forward) axes in the world.
        cam_origin_world: (3,) optical centre in the world (m).
        camera: intrinsics of the left eye.
        spec: the voxel ROI of the finest level (camera frame).
        level: the pyramid level the obstacles came from (1 = coarsest).
        band_m: (min, max) world heights of the obstacle band (m).
    """

    obstacles_world: np.ndarray
    voxel_size_m: float
    cam_axes_world: np.ndarray
    cam_origin_world: np.ndarray
    camera: CameraModel
    spec: VoxelGridSpec
    level: int
    band_m: tuple[float, float]

    @classmethod
    def from_occupancy(cls, occupancy: OccupancyPyramid, world_T_cam: np.ndarray, camera: CameraModel,
                       cfg: CostmapConfig, level: int | None = None) -> Observation:
        """Project a pyramid's occupied voxels into the world and keep those in the height band.

        Args:
            occupancy: camera-frame occupancy probabilities (any backend).
            world_T_cam: (4, 4) pose of the left optical frame in the world.
            camera: intrinsics of the left eye (its field of view bounds what was seen).
            cfg: height band and occupancy threshold.
            level: pyramid level to use; None = the finest decoded.

        Returns:
            The observation.
        """
        level = occupancy.max_level if level is None else level
        world_T_cam = np.asarray(world_T_cam, dtype=np.float64)
        band = (cfg.obstacle_min_height_m, cfg.obstacle_max_height_m)
        _, centres_world = in_band_voxels(occupancy, level, world_T_cam, band, cfg.occupancy_threshold)
        return cls(obstacles_world=centres_world, voxel_size_m=occupancy.spec.level_voxel_size_m(level),
                   cam_axes_world=world_T_cam[:3, :3].copy(), cam_origin_world=world_T_cam[:3, 3].copy(),
                   camera=camera, spec=occupancy.spec, level=level, band_m=band)

    @property
    def camera_xy(self) -> np.ndarray:
        """(2,) optical centre projected on the ground (m, world)."""
        return self.cam_origin_world[:2]

    def footprint_points(self, resolution_m: float) -> np.ndarray:
        """World xy points covering each obstacle voxel's horizontal extent at a cell resolution.

        A voxel coarser than a cell marks every cell under it, so coarse early-exit levels still block the space
        they claim. The extent is laid out along the camera's x and z axes, exact for a level camera.

        Args:
            resolution_m: costmap cell edge (m).

        Returns:
            (N * k^2, 2) float64 world xy (m), k = max(1, round(voxel / cell)).
        """
        if len(self.obstacles_world) == 0:
            return np.zeros((0, 2))
        s = self.voxel_size_m
        k = max(1, round(s / resolution_m))
        offsets = (np.arange(k) + 0.5) / k * s - s / 2
        a, b = np.meshgrid(offsets, offsets, indexing="ij")
        ex = self.cam_axes_world[:2, 0]
        ez = self.cam_axes_world[:2, 2]
        shifts = a.reshape(-1, 1) * ex + b.reshape(-1, 1) * ez
        return (self.obstacles_world[:, None, :2] + shifts[None, :, :]).reshape(-1, 2)

    def observable(self, points_xy: np.ndarray) -> np.ndarray:
        """Whether the camera could see a cell's column this frame.

        A column counts as seen when every height sample of the band that the voxel ROI can hold (its vertical
        extent; perception never reports the rest) lies inside the ROI's lateral and depth extent and inside the
        image frustum (horizontal and vertical FOV from the intrinsics, beyond the near plane). Close to the
        robot the bottom of the band leaves the vertical FOV, so a low obstacle there could be missed: nothing
        there is cleared.

        Args:
            points_xy: (M, 2) world xy of cell centres (m).

        Returns:
            (M,) bool.
        """
        points_xy = np.asarray(points_xy, dtype=np.float64)
        heights = np.linspace(self.band_m[0], self.band_m[1], _BAND_SAMPLES)
        # R^T (p - t) per camera axis, split into the cell's xy part (M, 1) and the height's part (1, S): the
        # (M, S) samples come from two broadcasts instead of an (M, S, 3) array and a matrix product.
        d = points_xy - self.cam_origin_world[:2]
        dh = heights - self.cam_origin_world[2]
        axes = self.cam_axes_world
        x, y, z = ((d[:, 0] * axes[0, k] + d[:, 1] * axes[1, k])[:, None] + (dh * axes[2, k])[None, :]
                   for k in range(3))
        lo, hi = self.spec.min_m, self.spec.max_m
        relevant = (y >= lo[1]) & (y < hi[1])
        in_extent = (x >= lo[0]) & (x < hi[0]) & (z >= lo[2]) & (z < hi[2])
        c = self.camera
        in_front = z > c.near_m
        zs = np.where(in_front, z, 1.0)
        u = c.fx_px * x / zs + c.cx_px
        v = c.fy_px * y / zs + c.cy_px
        in_image = (u >= -0.5) & (u <= c.width_px - 0.5) & (v >= -0.5) & (v <= c.height_px - 0.5)
        seen = in_extent & in_front & in_image
        return relevant.any(axis=1) & np.all(seen | ~relevant, axis=1)

    def roi_bounds_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """World xy bounding box of the voxel ROI (m): ((2,) lower, (2,) upper)."""
        lo, hi = self.spec.min_m, self.spec.max_m
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        world = corners @ self.cam_axes_world.T + self.cam_origin_world
        return world[:, :2].min(axis=0), world[:, :2].max(axis=0)

    def first_hit_range(self, bin_rad: float) -> np.ndarray:
        """Ground range from the camera to the nearest in-band obstacle, per world bearing bin.

        Each obstacle voxel covers the bins its horizontal extent subtends, at the range of its near side, so a
        thin obstacle shadows every ray that would pass through it.

        Args:
            bin_rad: bin width (rad); bin b spans world bearings [-pi + b * bin_rad, -pi + (b + 1) * bin_rad).

        Returns:
            (n_bins,) float64 ranges (m); +inf where no obstacle was seen.
        """
        return self.hit_range(bin_rad, "first")

    def hit_range(self, bin_rad: float, which: str) -> np.ndarray:
        """Ground range from the camera to the nearest ("first") or farthest ("farthest") in-band obstacle, per bin.

        Either way a voxel counts at the range of its near side, over every bin its horizontal extent subtends
        (`first_hit_range`).

        Args:
            bin_rad: bin width (rad); bin b spans world bearings [-pi + b * bin_rad, -pi + (b + 1) * bin_rad).
            which: "first" or "farthest".

        Returns:
            (n_bins,) float64 ranges (m); +inf where no obstacle was seen.
        """
        if which not in ("first", "farthest"):
            raise ValueError(f"a hit range is the first or the farthest, not {which!r}")
        n_bins = math.ceil(2 * math.pi / bin_rad)
        if len(self.obstacles_world) == 0:
            return np.full(n_bins, np.inf)
        d = self.obstacles_world[:, :2] - self.camera_xy
        r = np.hypot(d[:, 0], d[:, 1])
        half = self.voxel_size_m / 2 * math.sqrt(2.0)  # half-diagonal: the widest the voxel can look
        near = np.maximum(r - half, 0.0)
        half_angle = np.arctan2(half, r)
        bearing = np.arctan2(d[:, 1], d[:, 0])
        lo = np.floor((bearing - half_angle + math.pi) / bin_rad).astype(np.int64)
        hi = np.floor((bearing + half_angle + math.pi) / bin_rad).astype(np.int64)
        count = np.minimum(hi - lo + 1, n_bins)
        starts = np.repeat(lo, count)
        # Offsets 0..count-1 within each voxel's run of bins.
        run_start = np.repeat(np.cumsum(count) - count, count)
        bins = (starts + np.arange(count.sum()) - run_start) % n_bins
        if which == "first":
            ranges = np.full(n_bins, np.inf)
            np.minimum.at(ranges, bins, np.repeat(near, count))
            return ranges
        ranges = np.full(n_bins, -np.inf)
        np.maximum.at(ranges, bins, np.repeat(near, count))
        return np.where(np.isfinite(ranges), ranges, np.inf)
