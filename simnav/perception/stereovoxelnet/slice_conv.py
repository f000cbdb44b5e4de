"""A same-size 3x3x3 Conv3d computed as one Conv2d over the grid's z slices: the same function, faster.

PyTorch runs a batch-1 Conv3d with few channels on its slow im2col path; the lifted network's dense levels (8^3,
16^3) are such layers (docs/results/lifted-network.md: the decoder_l2 stage before and after). A 3x3x3 kernel is
three 3x3 kernels, one per z offset: stack them as 3 * C_out output channels of a single Conv2d over every (x, y)
slice, then add each slice's three partial outputs into the z neighbours they belong to:

    out[..., z] = P_0[..., z - 1] + P_1[..., z] + P_2[..., z + 1],   P_k = conv2d(slice, weight[..., k])

(zero beyond the grid: the Conv3d's padding 1), equal to float rounding. The module is a `nn.Conv3d`, so
checkpoints, BN folding and the MAC counter see the layer they always saw.

Shapes: (B, C_in, X, Y, Z) -> (B, C_out, X, Y, Z), indexed [b, c, ix, iy, iz] as every grid in simnav.voxels.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class SliceConv3d(nn.Conv3d):
    """`nn.Conv3d(in_ch, out_ch, 3, padding=1)` (stride 1, no dilation or groups), evaluated slice by slice."""

    def __init__(self, in_ch: int, out_ch: int, bias: bool = False) -> None:
        super().__init__(in_ch, out_ch, 3, padding=1, bias=bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C_in, X, Y, Z) -> (B, C_out, X, Y, Z)."""
        b, c, nx, ny, nz = x.shape
        out_ch = self.out_channels
        slices = x.permute(0, 4, 1, 2, 3).reshape(b * nz, c, nx, ny)
        # (3 * C_out, C_in, 3, 3): the kernel at z offset k fills output channels k * C_out ... (k + 1) * C_out - 1.
        stacked = self.weight.permute(4, 0, 1, 2, 3).reshape(3 * out_ch, c, 3, 3)
        partial = F.conv2d(slices, stacked, padding=1).view(b, nz, 3, out_ch, nx, ny)
        out = partial[:, :, 1]
        if nz > 1:
            out = out + F.pad(partial[:, :-1, 0], (0, 0, 0, 0, 0, 0, 1, 0)) + F.pad(partial[:, 1:, 2],
                                                                                  (0, 0, 0, 0, 0, 0, 0, 1))
        if self.bias is not None:
            out = out + self.bias.view(1, 1, out_ch, 1, 1)
        return out.permute(0, 2, 3, 4, 1)
