"""The constant-prior baseline of `simnav eval`."""

import numpy as np

from simnav.training.prior import OccupancyPrior
from simnav.voxels import VoxelGridSpec

GRID = VoxelGridSpec(64, 0.1, -3.2, -6.2, 0.0)


def pyramids_with(always: tuple[int, int, int], sometimes: tuple[int, int, int], n: int, every: int) -> list:
    """n samples, level-1 voxel `always` occupied in each, `sometimes` in every `every`-th; finer levels empty."""
    out = []
    for i in range(n):
        grids = [np.zeros((g, g, g), np.uint8) for g in (8, 16, 32, 64)]
        grids[0][always] = 1
        if i % every == 0:
            grids[0][sometimes] = 1
        out.append(grids)
    return out


def test_prior_keeps_the_voxels_that_are_usually_occupied_and_ignores_the_frame():
    prior = OccupancyPrior(GRID, pyramids_with((3, 7, 2), (5, 7, 6), n=20, every=10))  # 100% and 10% of samples
    first, record = prior.infer(None)
    level1 = first.probabilities[0]
    assert level1[3, 7, 2] == 1.0 and level1[5, 7, 6] == 0.0 and level1.sum() == 1.0
    assert prior.fit_iou[0] > 0.8 and prior.samples == 20
    assert record.macs == 0 and record.level == 4
    again, _ = prior.infer(None, max_level=2)
    assert len(again.probabilities) == 2 and np.array_equal(again.probabilities[0], level1)


def test_prior_picks_the_frequency_that_maximises_the_mean_iou():
    # B is occupied in 7 of 20 samples (35%): frequencies up to 0.3 would include it (mean IoU 0.78), 0.4 leaves it
    # out (0.88), so the prior holds A alone.
    prior = OccupancyPrior(GRID, pyramids_with((3, 7, 2), (5, 7, 6), n=20, every=3))
    assert prior.fractions[0] == 0.4
    assert prior.infer(None)[0].probabilities[0][5, 7, 6] == 0.0
    assert abs(prior.fit_iou[0] - (7 * 2 / 3 + 13) / 20) < 1e-9
