import pytest
import torch

from simnav.perception.stereovoxelnet.slice_conv import SliceConv3d


@pytest.mark.parametrize(("shape", "bias"), [((2, 5, 8, 8, 8), False), ((1, 3, 6, 4, 7), True),
                                             ((1, 4, 3, 5, 1), False)])
def test_slice_conv_is_the_conv3d_it_stands_for(shape, bias):
    # The dense levels' weights were trained as nn.Conv3d(k=3, padding=1): the sliced evaluation must be the same
    # function, on cubic and non-cubic grids, with a bias (BN folded in) and on a single z slice.
    gen = torch.Generator().manual_seed(sum(shape))
    x = torch.randn(*shape, generator=gen)
    fast = SliceConv3d(shape[1], 6, bias=bias)
    reference = torch.nn.Conv3d(shape[1], 6, 3, padding=1, bias=bias)
    reference.load_state_dict(fast.state_dict())
    assert torch.allclose(fast(x), reference(x), atol=1e-5)


def test_slice_conv_trains_like_the_conv3d():
    gen = torch.Generator().manual_seed(0)
    x = torch.randn(2, 4, 6, 6, 6, generator=gen)
    fast = SliceConv3d(4, 3)
    reference = torch.nn.Conv3d(4, 3, 3, padding=1, bias=False)
    reference.load_state_dict(fast.state_dict())
    fast(x).square().sum().backward()
    reference(x).square().sum().backward()
    assert torch.allclose(fast.weight.grad, reference.weight.grad, rtol=1e-4, atol=1e-4)
