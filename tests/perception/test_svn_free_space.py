"""SGBM's free space in the lifted network: where each voxel was seen through, and a branch grown from weights."""

import pytest
import torch
from svn_helpers import (
    TINY_H,
    TINY_W,
    backward_through_fine_levels,
    every_parent_open,
    grown_network,
    images,
    tiny_lifted,
)

from simnav.perception.stereovoxelnet.free_space import (
    FACE_SAMPLES,
    MACS_PER_SAMPLE,
    face_disparities,
    face_taps,
    free_space_features,
)
from simnav.perception.stereovoxelnet.macs import MacSink


def wall_disparity(cfg, depth_m: float) -> torch.Tensor:
    """(1, H, W) disparity of a fronto-parallel wall at `depth_m` over the left half of the image, no match on the
    right half."""
    disparity = torch.full((1, TINY_H, TINY_W), cfg.fx_px * cfg.baseline_m / depth_m)
    disparity[:, :, TINY_W // 2:] = -1.0
    return disparity


def test_voxels_before_a_wall_are_seen_through_those_behind_hidden_and_unmatched_ones_neither():
    cfg = tiny_lifted()
    rig, grid = cfg.rig(), cfg.grid()
    s = grid.voxel_size_m
    # One column of voxels straight ahead, left of the image centre (on the wall's half), at depths 1 to 3 m.
    depths = torch.tensor([1.0, 1.5, 2.05, 2.5, 3.0])
    x = -0.3 * depths  # a ray 17 degrees left of the optical axis
    left_column = torch.stack((x, torch.zeros_like(depths), depths), dim=1)
    right_column = torch.stack((-x, torch.zeros_like(depths), depths), dim=1)
    centres = torch.cat((left_column, right_column))
    taps = face_taps(centres, s, rig)
    near, far = face_disparities(centres[:, 2], s, rig)
    sink = MacSink()
    features = free_space_features(wall_disparity(cfg, 2.05), torch.zeros(len(centres), dtype=torch.long), taps,
                                   near, far, sink)
    through, hidden = features[:, 0].tolist(), features[:, 1].tolist()
    # On the wall's half: seen through in front of the wall (1, 1.5 m), neither in the voxel holding it (2.0-2.1 m),
    # hidden behind it (2.5, 3 m).
    assert through[:5] == [1.0, 1.0, 0.0, 0.0, 0.0]
    assert hidden[:5] == [0.0, 0.0, 0.0, 1.0, 1.0]
    # Where SGBM found no match nothing is known.
    assert through[5:] == [0.0] * 5 and hidden[5:] == [0.0] * 5
    assert sink.total == len(centres) * FACE_SAMPLES ** 2 * MACS_PER_SAMPLE


def test_face_samples_outside_the_image_count_in_neither_share():
    cfg = tiny_lifted()
    rig = cfg.rig()
    # A voxel far off to the side: its face projects outside the image.
    centre = torch.tensor([[5.0, 0.0, 1.0]])
    taps = face_taps(centre, 0.1, rig)
    assert (taps == -1).all()
    near, far = face_disparities(centre[:, 2], 0.1, rig)
    features = free_space_features(wall_disparity(cfg, 2.0), torch.zeros(1, dtype=torch.long), taps, near, far)
    assert features.tolist() == [[0.0, 0.0]]


def test_the_free_space_branch_grows_from_weights_without_it_and_trains(tmp_path):
    plain, grown = grown_network(tmp_path, tiny_lifted(sgbm_evidence=True),
                                 tiny_lifted(sgbm_evidence=True, sgbm_free_space=True))
    left, right = images(1)
    disparity = wall_disparity(grown.config, 1.5)
    masks = every_parent_open()
    with torch.no_grad():
        a = plain(left, right, masks=masks, disparity=disparity)
        b = grown(left, right, masks=masks, disparity=disparity)
    for pa, pb in zip(a.probabilities, b.probabilities, strict=True):
        assert torch.equal(pa, pb)
    # The lookups and the two branches are counted in the stages they run in.
    assert b.macs["lifting"] > a.macs["lifting"] and b.macs["decoder_l4"] > a.macs["decoder_l4"]
    backward_through_fine_levels(grown, left, right, masks, disparity)
    assert grown.sgbm_free3.out.weight.grad.abs().sum() > 0
    assert grown.sgbm_free4.out.weight.grad.abs().sum() > 0


def test_free_space_needs_the_sgbm_evidence():
    with pytest.raises(ValueError, match="set sgbm_evidence: true"):
        tiny_lifted(sgbm_free_space=True)
