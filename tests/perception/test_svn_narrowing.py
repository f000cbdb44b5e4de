"""A lifted network with a narrower quarter map starts from a wider one's weights (`simnav train --init`)."""

from __future__ import annotations

import pytest
import torch
from svn_helpers import images, tiny_camera, tiny_lifted

from simnav.perception.stereovoxelnet import CheckpointError, build_model, save_checkpoint
from simnav.training.narrowing import quarter_channel_subsets
from simnav.training.state import load_initial_weights


def test_quarter_channels_must_split_into_the_correlation_groups():
    with pytest.raises(ValueError, match="multiple of lift_groups"):
        tiny_lifted(quarter_channels=12)


def test_a_narrow_network_starts_from_a_wide_ones_weights_with_a_subset_of_its_quarter_channels(tmp_path):
    wide_cfg = tiny_lifted(half_context=True, separable_features=True)
    wide = build_model(wide_cfg, seed=1).eval()
    path = save_checkpoint(tmp_path / "wide.pt", wide, wide_cfg, tiny_camera(wide_cfg))
    narrow_cfg = tiny_lifted(half_context=True, separable_features=True, quarter_channels=16)
    narrow = build_model(narrow_cfg, seed=2)
    weights = load_initial_weights(path, narrow_cfg)
    narrow.load_state_dict(weights)  # every key, every shape
    stream, output = quarter_channel_subsets(32, 16, 8)
    assert stream.tolist() == list(range(16))
    # Two of each group's four channels: each correlation group keeps a part of the sum it was trained on.
    assert output.tolist() == [c for g in range(8) for c in (4 * g, 4 * g + 1)]
    wide_state = wide.state_dict()
    assert torch.equal(weights["features.quarter_out.weight"],
                       wide_state["features.quarter_out.weight"][output][:, stream])
    assert torch.equal(weights["features.half_context.0.weight"],
                       wide_state["features.half_context.0.weight"][:, stream])
    assert torch.equal(weights["features.down.0.0.weight"], wide_state["features.down.0.0.weight"][stream])
    # Everything outside the quarter map loads as it was.
    assert torch.equal(weights["features.stem.0.0.weight"], wide_state["features.stem.0.0.weight"])
    assert torch.equal(weights["embed3.linear.weight"], wide_state["embed3.linear.weight"])
    # The narrow network runs, and its features cost fewer MACs.
    left, right = images(1)
    with torch.no_grad():
        out_narrow, out_wide = narrow.eval().infer(left, right), wide.infer(left, right)
    assert out_narrow.macs["features"] < out_wide.macs["features"]
    assert out_narrow.macs["lifting"] < out_wide.macs["lifting"]


def test_weights_of_a_narrower_quarter_map_do_not_start_a_wider_one(tmp_path):
    narrow_cfg = tiny_lifted(quarter_channels=16)
    path = save_checkpoint(tmp_path / "narrow.pt", build_model(narrow_cfg), narrow_cfg, tiny_camera(narrow_cfg))
    with pytest.raises(CheckpointError, match="quarter_channels 16 vs 32"):
        load_initial_weights(path, tiny_lifted())
