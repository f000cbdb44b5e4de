"""Hand-built camera geometry and occupancy pyramids for the mapping tests (numpy only, no simulator)."""

from __future__ import annotations

import numpy as np

from simnav.types import CameraModel, Pose2D
from simnav.voxels import OccupancyPyramid, VoxelGridSpec, voxelize_points

# Columns: the optical frame's x (right), y (down), z (forward) axes in the robot frame (x forward, y left, z up).
ROBOT_R_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
CAMERA = CameraModel(width_px=448, height_px=256, fx_px=188.0, fy_px=188.0, cx_px=223.5, cy_px=127.5,
                     baseline_m=0.12, near_m=0.05, far_m=20.0)
# The paper's own-robot ROI, but reaching 0.4 m below the camera so the whole obstacle band is inside it.
SPEC = VoxelGridSpec(n_voxels=64, voxel_size_m=0.1, x_min_m=-3.2, y_min_m=-6.0, z_min_m=0.0)


def world_T_cam(pose: Pose2D, mount_xyz: tuple[float, float, float] = (0.2, 0.0, 0.3)) -> np.ndarray:
    """(4, 4) left optical frame in the world for a level camera mounted at `mount_xyz` on the robot."""
    robot_T_cam = np.eye(4)
    robot_T_cam[:3, :3] = ROBOT_R_OPTICAL
    robot_T_cam[:3, 3] = mount_xyz
    return pose.matrix() @ robot_T_cam


def box_points(lo: tuple[float, float, float], hi: tuple[float, float, float], step: float = 0.02) -> np.ndarray:
    """(N, 3) world points filling an axis-aligned box (m)."""
    axes = [np.arange(a, b + 1e-9, step) for a, b in zip(lo, hi, strict=True)]
    grid = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in grid], axis=1)


def pyramid_of(points_world: np.ndarray, w_T_c: np.ndarray, spec: VoxelGridSpec = SPEC) -> OccupancyPyramid:
    """Occupancy pyramid (camera frame) with every voxel holding one of `points_world` (N, 3) occupied."""
    c_T_w = np.linalg.inv(w_T_c)
    pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    cam = pts @ c_T_w[:3, :3].T + c_T_w[:3, 3]
    return OccupancyPyramid.from_finest(voxelize_points(cam, spec), spec)


def empty_pyramid(spec: VoxelGridSpec = SPEC) -> OccupancyPyramid:
    """A pyramid with nothing occupied: the camera saw free space everywhere in its ROI."""
    n = spec.n_voxels
    return OccupancyPyramid.from_finest(np.zeros((n, n, n), dtype=bool), spec)
