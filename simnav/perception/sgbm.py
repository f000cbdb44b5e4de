"""The `sgbm` backend: OpenCV semi-global block matching -> depth -> point cloud -> voxels.

This is the paper's "standard pipeline" baseline. Its cost does not depend on the octree level: the disparity
map is always computed in full; only the voxelisation is cut at `max_level`.
"""

from __future__ import annotations

import cv2
import numpy as np

from simnav.config import SgbmConfig
from simnav.perception.base import StageTimer, active_voxels, check_level, truncate
from simnav.types import CameraModel, ComputeRecord, StereoFrame
from simnav.voxels import NUM_LEVELS, OccupancyPyramid, VoxelGridSpec, depth_to_occupancy

_MODES = {"sgbm": cv2.STEREO_SGBM_MODE_SGBM, "sgbm3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY,
          "hh": cv2.STEREO_SGBM_MODE_HH, "hh4": cv2.STEREO_SGBM_MODE_HH4}


def make_matcher(cfg: SgbmConfig) -> cv2.StereoSGBM:
    """An OpenCV StereoSGBM matcher for single-channel 8-bit images."""
    area = cfg.block_size * cfg.block_size
    return cv2.StereoSGBM_create(
        minDisparity=0, numDisparities=cfg.num_disparities, blockSize=cfg.block_size,
        P1=cfg.p1_factor * area, P2=cfg.p2_factor * area, disp12MaxDiff=cfg.disp12_max_diff,
        preFilterCap=cfg.pre_filter_cap, uniquenessRatio=cfg.uniqueness_ratio,
        speckleWindowSize=cfg.speckle_window_size, speckleRange=cfg.speckle_range, mode=_MODES[cfg.mode])


def textured(grey: np.ndarray, block_size: int, threshold: float) -> np.ndarray:
    """(H, W) bool: pixels whose block_size^2 neighbourhood has a grey-level std of at least `threshold`.

    SGBM matches sensor noise on blank surfaces (sky, painted walls) and returns confident-looking but random
    disparities there; like StereoBM's texture threshold, this rejects them before they become phantom obstacles.
    """
    g = grey.astype(np.float32)
    mean = cv2.boxFilter(g, -1, (block_size, block_size))
    mean_sq = cv2.boxFilter(g * g, -1, (block_size, block_size))
    return np.sqrt(np.maximum(mean_sq - mean * mean, 0.0)) >= threshold


def pair_disparity(left_rgb: np.ndarray, right_rgb: np.ndarray, matcher: cv2.StereoSGBM, cfg: SgbmConfig
                   ) -> np.ndarray:
    """SGBM on a rectified uint8 (H, W, 3) RGB pair -> (H, W) float32 left disparity (px), negative where invalid.

    Untextured pixels (`cfg.texture_threshold`) are marked invalid, as SGBM's matches there are noise.
    """
    left = cv2.cvtColor(left_rgb, cv2.COLOR_RGB2GRAY)
    right = cv2.cvtColor(right_rgb, cv2.COLOR_RGB2GRAY)
    # OpenCV returns fixed-point disparities with 4 fractional bits.
    disparity = matcher.compute(left, right).astype(np.float32) / 16.0
    if cfg.texture_threshold > 0:
        disparity[~textured(left, cfg.block_size, cfg.texture_threshold)] = -1.0
    return disparity


def disparity_to_depth(disparity_px: np.ndarray, camera: CameraModel, max_depth_m: float) -> np.ndarray:
    """Z-depth (m) from disparity (px); pixels without a valid match (<= 0) or too far become NaN."""
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = (camera.fx_px * camera.baseline_m) / disparity_px
    depth[(disparity_px <= 0) | ~np.isfinite(depth) | (depth > max_depth_m)] = np.nan
    return depth.astype(np.float32)


def disparity_to_occupancy(disparity_px: np.ndarray, camera: CameraModel, grid: VoxelGridSpec, max_depth_m: float,
                           max_level: int) -> OccupancyPyramid:
    """The octree levels 1..max_level of a left-image disparity map: triangulated, back-projected, voxelised.

    The depth-based pipeline every stereo matcher shares (SGBM here, the StereoBM and torch examples in
    examples/): pixels without a valid match (<= 0) or beyond `max_depth_m` are left out.

    Args:
        disparity_px: (H, W) float32 disparity of the left image (px), negative where invalid.
        camera: the rig that produced it (fx and baseline triangulate, K back-projects).
        grid: the ROI (left camera optical frame).
        max_depth_m: farthest depth kept (m).
        max_level: finest level returned (1..4).
    """
    depth_m = disparity_to_depth(disparity_px, camera, max_depth_m)
    return truncate(depth_to_occupancy(depth_m, camera.K, grid), max_level)


class SgbmPerceiver:
    """Classical stereo: SGBM disparity on the grey pair, triangulated and voxelised."""

    name = "sgbm"

    def __init__(self, grid: VoxelGridSpec, cfg: SgbmConfig) -> None:
        self.grid = grid
        self.cfg = cfg
        self._matcher = make_matcher(cfg)

    def disparity(self, frame: StereoFrame) -> np.ndarray:
        """(H, W) float32 disparity of the left image (px); invalid pixels are negative."""
        return pair_disparity(frame.left_rgb, frame.right_rgb, self._matcher, self.cfg)

    def infer(self, frame: StereoFrame, max_level: int = NUM_LEVELS) -> tuple[OccupancyPyramid, ComputeRecord]:
        """Occupancy of levels 1..max_level from SGBM depth."""
        check_level(max_level)
        timer = StageTimer()
        with timer.stage("disparity"):
            disparity = self.disparity(frame)
        with timer.stage("voxelize"):
            pyramid = disparity_to_occupancy(disparity, frame.camera, self.grid, self.cfg.max_depth_m, max_level)
        pixels = int(disparity.size)
        return pyramid, ComputeRecord(timer.stage_ms, 0, active_voxels(pyramid), max_level, pixels=pixels,
                                      pixel_disparities=pixels * self.cfg.num_disparities)
