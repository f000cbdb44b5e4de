"""SGBM as a network with `sgbm_evidence` expects it: on its input pair, area-averaged by `sgbm_downsample`.

Trials, evaluation and training all compute the network's evidence here, so each sees the same disparity map for
the same pair. With `sgbm_downsample` k the pair is the network input area-averaged by k (H/k x W/k px) and the
disparity range is divided by k (rounded up to OpenCV's multiple of 16), so the near limit stays where the
configured range puts it: k = 2 matches an eighth of the pixel-disparities of the input-size pair. With
`sgbm_row_downsample` r the rows are averaged by k r instead (H/(k r) x W/k px) and the range stays that of k:
the depth resolution, which only the columns carry, is kept, and r = 4 matches a quarter of the pixel-disparities
(what each image costs SGBM and its occupancy: benchmarks/sgbm_images.py). The map is in px of that image;
`StereoVoxelNetConfig.sgbm_rig` is its camera.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from simnav.config import SgbmConfig
from simnav.perception.sgbm import make_matcher, pair_disparity
from simnav.perception.stereovoxelnet.model_config import StereoVoxelNetConfig
from simnav.perception.stereovoxelnet.network import fit_to_input

#: OpenCV's StereoSGBM takes a disparity range in multiples of this.
SGBM_RANGE_STEP = 16


def evidence_sgbm_config(sgbm: SgbmConfig, downsample: int) -> SgbmConfig:
    """The SGBM settings for a pair area-averaged by `downsample`: the same, with the range divided by it."""
    steps = math.ceil(sgbm.num_disparities / downsample / SGBM_RANGE_STEP)
    return dataclasses.replace(sgbm, num_disparities=max(1, steps) * SGBM_RANGE_STEP)


class EvidenceMatcher:
    """Computes the disparity map a network with `sgbm_evidence` takes (see the module docstring)."""

    def __init__(self, config: StereoVoxelNetConfig, sgbm: SgbmConfig | None = None) -> None:
        """SGBM for one network.

        Args:
            config: the network's config (input size, `sgbm_downsample`, `sgbm_row_downsample`).
            sgbm: the SGBM settings at the input size (None: simnav's defaults, those of the `sgbm` backend).
        """
        rig = config.sgbm_rig()
        self.size = (rig.width_px, rig.height_px)
        self.sgbm = evidence_sgbm_config(sgbm or SgbmConfig(), config.sgbm_downsample)
        self._matcher: Any = None  # made on first use in each process (an OpenCV matcher does not pickle)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_matcher"] = None  # DataLoader workers get a copy; each makes its own matcher
        return state

    @property
    def pixels(self) -> int:
        """Pixels of the image SGBM matches (its points are back-projected, one per matched pixel)."""
        return self.size[0] * self.size[1]

    @property
    def pixel_disparities(self) -> int:
        """Pixel-disparities SGBM matches per pair (what a device profile charges it by)."""
        return self.pixels * self.sgbm.num_disparities

    def __call__(self, left_rgb: np.ndarray, right_rgb: np.ndarray) -> np.ndarray:
        """A uint8 (H, W, 3) RGB pair (the render or the network input) -> (H/(k r), W/k) float32 disparity (px).

        Negative where SGBM found no match or the texture is too weak (`SgbmConfig.texture_threshold`).
        """
        if self._matcher is None:
            self._matcher = make_matcher(self.sgbm)
        return pair_disparity(fit_to_input(left_rgb, self.size), fit_to_input(right_rgb, self.size), self._matcher,
                              self.sgbm)
