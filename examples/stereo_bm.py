"""An example perception plug-in: OpenCV's StereoBM block matcher with its own settings.

From the repository root (examples/ is not installed; see docs/perception-plugins.md)::

    simnav trial --world office --set perception.backend=examples.stereo_bm:build
    simnav trial --set perception.backend=examples/stereo_bm.py:build --set perception.options.block_size=21
    simnav render --world office --out out/bm --perception examples.stereo_bm:build --perception sgbm
    simnav eval --data DATASET --out out/eval --perception examples/stereo_bm.py:build

Its settings are the `perception.options` keys of `StereoBmSettings`, read with simnav's strict config loader, so
a misspelt or out-of-range one is a one-line error naming `perception.options.<key>`, and sweeps and tuning can
vary them like any other config key. Depth -> point cloud -> voxels is simnav's own (the SGBM backend's helpers).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from simnav.config import SimnavConfig, build_config, spec
from simnav.perception.base import StageTimer, active_voxels, check_level
from simnav.perception.sgbm import disparity_to_occupancy
from simnav.types import ComputeRecord, StereoFrame
from simnav.voxels import NUM_LEVELS, OccupancyPyramid, VoxelGridSpec


@dataclass(frozen=True)
class StereoBmSettings:
    """OpenCV StereoBM settings (`perception.options.<name>`); 64 disparities reach 0.35 m at the default camera."""

    num_disparities: int = spec(64, ge=16, le=512, doc="search range (px), a multiple of 16")
    block_size: int = spec(15, ge=5, le=51, doc="matching block edge (px), odd")
    pre_filter_cap: int = spec(31, ge=1, le=63)
    texture_threshold: int = spec(10, ge=0, le=1000, doc="minimum block texture; weaker blocks are invalid")
    uniqueness_ratio: int = spec(15, ge=0, le=100, doc="margin (%) by which the best match must win")
    speckle_window_size: int = spec(100, ge=0, le=1000, doc="max size (px) of a disparity blob treated as noise")
    speckle_range: int = spec(2, ge=0, le=64)
    max_depth_m: float = spec(20.0, gt=0.0, doc="points farther than this are dropped (m)")

    def __post_init__(self) -> None:
        if self.num_disparities % 16:
            raise ValueError(f"num_disparities must be a multiple of 16, got {self.num_disparities}")
        if self.block_size % 2 == 0:
            raise ValueError(f"block_size must be odd, got {self.block_size}")


class StereoBmPerceiver:
    """StereoBM disparity on the grey pair -> depth -> voxels of the ROI (a simnav Perceiver).

    Like the SGBM backend, its cost does not depend on the level: the disparity map is computed in full and only
    the voxelisation stops at `max_level`. It executes no network, so it reports 0 MACs.
    """

    name = "stereo_bm"

    def __init__(self, grid: VoxelGridSpec, settings: StereoBmSettings) -> None:
        self.grid = grid
        self.settings = settings
        self._matcher = cv2.StereoBM_create(numDisparities=settings.num_disparities, blockSize=settings.block_size)
        self._matcher.setPreFilterCap(settings.pre_filter_cap)
        self._matcher.setTextureThreshold(settings.texture_threshold)
        self._matcher.setUniquenessRatio(settings.uniqueness_ratio)
        self._matcher.setSpeckleWindowSize(settings.speckle_window_size)
        self._matcher.setSpeckleRange(settings.speckle_range)

    def disparity(self, frame: StereoFrame) -> np.ndarray:
        """(H, W) float32 disparity of the left image (px); invalid pixels are negative."""
        left = cv2.cvtColor(frame.left_rgb, cv2.COLOR_RGB2GRAY)
        right = cv2.cvtColor(frame.right_rgb, cv2.COLOR_RGB2GRAY)
        return self._matcher.compute(left, right).astype(np.float32) / 16.0  # 4 fractional bits

    def infer(self, frame: StereoFrame, max_level: int = NUM_LEVELS) -> tuple[OccupancyPyramid, ComputeRecord]:
        """Occupancy of levels 1..max_level in the left camera frame over the ROI, and what it cost."""
        check_level(max_level)
        timer = StageTimer()
        with timer.stage("disparity"):
            disparity = self.disparity(frame)
        with timer.stage("voxelize"):
            pyramid = disparity_to_occupancy(disparity, frame.camera, self.grid, self.settings.max_depth_m,
                                             max_level)
        return pyramid, ComputeRecord(timer.stage_ms, 0, active_voxels(pyramid), max_level)


def build(cfg: SimnavConfig) -> StereoBmPerceiver:
    """The plug-in's entry point: a StereoBM perceiver on the config's ROI with `perception.options` settings."""
    settings = build_config(StereoBmSettings, dict(cfg.perception.options), "perception.options.")
    cv2.setNumThreads(cfg.perception.threads)  # trials side by side share the cores (as the SGBM backend does)
    return StereoBmPerceiver(cfg.occupancy.grid(), settings)
