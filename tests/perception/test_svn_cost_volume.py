import copy
import math

import pytest
import torch
from svn_helpers import randomise_batchnorm

from simnav.perception.stereovoxelnet.cost_volume import InterlaceCostVolume, shifted_right
from simnav.perception.stereovoxelnet.macs import MacSink

PLANES = (0, 1, 2, 3, 5, 8, 11, 19)
SUBPIXEL_PLANES = (0, 0.5, 0.75, 1.0, 2.25, 3.25, 9.5, 19)


def _features(seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    gen = torch.Generator().manual_seed(seed)
    left = torch.randn(2, 32, 12, 40, generator=gen).contiguous(memory_format=torch.channels_last)
    return left, torch.randn(2, 32, 12, 40, generator=gen)


@pytest.mark.parametrize("planes", [PLANES, SUBPIXEL_PLANES], ids=["whole", "subpixel"])
@pytest.mark.parametrize("training", [False, True])
def test_batched_cost_volume_equals_per_plane_reference(training, planes):
    torch.manual_seed(0)
    fast = InterlaceCostVolume(planes)
    randomise_batchnorm(fast)
    fast.train(training)
    ref = copy.deepcopy(fast)
    ref.impl = "per_plane"
    left, right = _features(1)
    lf, lr = left.clone().requires_grad_(), left.clone().requires_grad_()
    out_fast, out_ref = fast(lf, right), ref(lr, right)
    assert out_fast.shape == (2, len(planes), 12, 40)
    torch.testing.assert_close(out_fast, out_ref, atol=1e-5, rtol=1e-5)
    # The first j columns of plane j are exactly 0, as upstream's zero-initialised volume.
    assert torch.all(out_fast[:, 7, :, :19] == 0)
    weights = torch.randn_like(out_ref)
    (out_fast * weights).sum().backward()
    (out_ref * weights).sum().backward()
    torch.testing.assert_close(lf.grad, lr.grad, atol=1e-5, rtol=1e-4)
    for (name, a), (_, b) in zip(fast.named_parameters(), ref.named_parameters(), strict=True):
        scale = max(1.0, b.grad.abs().max().item())
        assert (a.grad - b.grad).abs().max().item() <= 1e-5 * scale, name
    for a, b in zip(fast.buffers(), ref.buffers(), strict=True):  # running stats: one update per plane, in order
        torch.testing.assert_close(a, b, atol=1e-6, rtol=1e-5)


def test_batched_cost_volume_counts_its_executed_macs():
    cv = InterlaceCostVolume(PLANES).eval()
    left, right = _features(2)
    sink = MacSink()
    with torch.no_grad():
        cv(left, right, sink)
    # Every plane runs at the full width (zero padded): per pixel 8x(8*9) + 2x16x(32*9) + 8x(32*9) + 1x8 MACs.
    per_pixel = 8 * 8 * 72 + 2 * 16 * 288 + 8 * 288 + 8
    assert sink.total == len(PLANES) * 2 * 12 * 40 * per_pixel


def test_a_fractional_plane_pairs_each_left_column_with_the_right_view_at_x_minus_j():
    # Features that vary linearly along the columns: linear interpolation reproduces a fractional shift exactly.
    cols = torch.arange(40, dtype=torch.float64)
    right = (0.3 * cols - 2.0).expand(1, 2, 3, 40)
    for shift in (0.25, 1.25, 2.75, 3.0):
        start = math.ceil(shift)
        left_seen = 0.3 * (cols[start:] - shift) - 2.0  # what left column x sees at x - shift
        torch.testing.assert_close(shifted_right(right, shift)[0, 0, 0], left_seen)
    # Whole shifts are upstream's plain slice.
    assert torch.equal(shifted_right(right, 3.0), right[..., :37])
