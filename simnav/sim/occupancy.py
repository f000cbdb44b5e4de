"""Ground-truth occupancy in the left camera frame, as octree pyramids (see simnav.voxels for the axes).

Two kinds:
- "visible": what the left eye sees. The metric depth map is back-projected, points inside the ROI are kept and
  voxelised. This is what a perfect stereo matcher could know, and what the network is trained to predict.
- "geometry": every voxel whose volume lies (partly) inside an obstacle, seen or not. This is the full occupancy
  used for clearance studies and for judging what perception missed behind the visible surfaces.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from simnav.types import StereoFrame
from simnav.voxels import OccupancyPyramid, VoxelGridSpec, depth_to_occupancy


class SolidGeometry(Protocol):
    """Anything that can say whether world points lie inside an obstacle (e.g. a BuiltWorld)."""

    def contains(self, points_world: np.ndarray) -> np.ndarray:
        """(N, 3) world points (m) -> (N,) bool."""
        ...


def visible_occupancy(frame: StereoFrame, spec: VoxelGridSpec) -> OccupancyPyramid:
    """Voxelise the points the left eye sees.

    Pixels at the far plane saw nothing and are dropped; so is the ground wherever the ROI excludes it.

    Args:
        frame: a rendered frame with metric z-depth of the left eye.
        spec: camera-frame ROI and resolution.

    Returns:
        A 4-level pyramid of 0/1 float32 grids, indexed [ix, iy, iz].
    """
    return depth_to_occupancy(frame.depth_m, frame.camera.K, spec, max_depth_m=frame.camera.far_m * 0.999)


def _subvoxel_offsets(samples_per_axis: int, voxel_size_m: float) -> np.ndarray:
    """(S^3, 3) offsets from a voxel's min corner to a regular S x S x S lattice of sample points inside it."""
    axis = (np.arange(samples_per_axis) + 0.5) / samples_per_axis * voxel_size_m
    ox, oy, oz = np.meshgrid(axis, axis, axis, indexing="ij")
    return np.stack([ox.ravel(), oy.ravel(), oz.ravel()], axis=1)


def geometry_occupancy(world: SolidGeometry, world_T_cam: np.ndarray, spec: VoxelGridSpec,
                       samples_per_axis: int = 3, chunk: int = 1 << 20) -> OccupancyPyramid:
    """Mark every voxel of the ROI that holds obstacle volume.

    Each voxel is probed at `samples_per_axis`^3 points; it is occupied if any lies inside an obstacle. Three
    samples per axis at 0.1 m voxels resolve solids down to about 3 cm, which keeps thin BARN cylinders
    (r = 7.5 cm) and walls from slipping between probes.

    Args:
        world: the obstacle geometry in the world frame.
        world_T_cam: (4, 4) pose of the left optical frame in the world.
        spec: camera-frame ROI and resolution.
        samples_per_axis: probes per voxel edge.
        chunk: points tested per call, bounding memory.

    Returns:
        A 4-level pyramid of 0/1 float32 grids, indexed [ix, iy, iz].
    """
    n = spec.n_voxels
    corners = spec.centres().reshape(-1, 3) - spec.voxel_size_m / 2
    offsets = _subvoxel_offsets(samples_per_axis, spec.voxel_size_m)
    occupied = np.zeros(n**3, dtype=bool)
    rotation, translation = world_T_cam[:3, :3], world_T_cam[:3, 3]
    voxels_per_chunk = max(1, chunk // len(offsets))
    for start in range(0, len(corners), voxels_per_chunk):
        block = corners[start:start + voxels_per_chunk]
        probes_cam = (block[:, None, :] + offsets[None, :, :]).reshape(-1, 3)
        probes_world = probes_cam @ rotation.T + translation
        inside = world.contains(probes_world).reshape(len(block), len(offsets))
        occupied[start:start + len(block)] = inside.any(axis=1)
    return OccupancyPyramid.from_finest(occupied.reshape(n, n, n), spec)
