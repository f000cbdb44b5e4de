"""The constant-prior baseline of `simnav eval`: the same occupancy grid for every frame, never looking at images.

Per level it marks the voxels that are occupied in at least a fraction t of the training samples, with t chosen
on those samples to maximise their mean IoU. A stereo method that does not beat it has learned where obstacles
usually are (the ground row ahead, say), not what it sees.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from simnav.perception.base import active_voxels, check_level, truncate
from simnav.perception.metrics import smoothed_iou
from simnav.types import ComputeRecord, StereoFrame
from simnav.voxels import NUM_LEVELS, OccupancyPyramid, VoxelGridSpec

#: Candidate occupancy frequencies; the best per level on the fitting samples is kept.
FRACTIONS = (0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5)


class OccupancyPrior:
    """A Perceiver that answers every frame with the per-level occupancy prior of some ground-truth pyramids.

    Args:
        grid: the finest voxel grid.
        pyramids: per sample, the 0/1 grids of levels 1..4 (g, g, g), coarse to fine.

    Attributes:
        fractions: the chosen occupancy frequency per level.
        fit_iou: the mean IoU of the prior on the fitting samples per level.
        samples: how many pyramids it was fitted on.
    """

    name = "prior"

    def __init__(self, grid: VoxelGridSpec, pyramids: Sequence[Sequence[np.ndarray]]) -> None:
        if not pyramids:
            raise ValueError("the occupancy prior needs at least one ground-truth pyramid")
        self.grid = grid
        self.samples = len(pyramids)
        grids, fractions, fit_iou = [], [], []
        for level in range(NUM_LEVELS):
            gt = np.stack([np.asarray(p[level]) > 0.5 for p in pyramids])
            frequency = gt.mean(axis=0)
            scores = [float(np.mean([smoothed_iou(frequency >= t, g) for g in gt])) for t in FRACTIONS]
            best = int(np.argmax(scores))
            grids.append((frequency >= FRACTIONS[best]).astype(np.float32))
            fractions.append(FRACTIONS[best])
            fit_iou.append(scores[best])
        self.pyramid = OccupancyPyramid(grid, tuple(grids))
        self.fractions = tuple(fractions)
        self.fit_iou = tuple(fit_iou)

    def infer(self, frame: StereoFrame, max_level: int = NUM_LEVELS) -> tuple[OccupancyPyramid, ComputeRecord]:
        """The prior's levels 1..max_level; the frame is not looked at."""
        check_level(max_level)
        t0 = time.perf_counter()
        pyramid = truncate(self.pyramid, max_level)
        return pyramid, ComputeRecord({"prior": (time.perf_counter() - t0) * 1e3}, 0, active_voxels(pyramid),
                                      max_level)
