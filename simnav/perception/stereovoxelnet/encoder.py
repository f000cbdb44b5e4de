"""Encoder: cost volume (B, P, h, w) -> non-negative latent (B, 128). Three strided convs then three linears.

Upstream has no normalisation and no skip connections (it calls it UNet). `norm="batch"` (a simnav option, off by
default) adds BatchNorm after the three convs and the first two linears, an experiment on why training stalls:
from ground-truth plane volumes it learns the mapping from (column, disparity plane) to voxels faster
(benchmarks/encoder_capacity.py), on images it has not helped so far (docs/results/paper-network.md, "Where
training stalls"). The first linear layer's input size follows from the configured feature size h x w instead
of upstream's hard-wired 5376 (= 256 x 3 x 7 for 100 x 220).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from simnav.perception.stereovoxelnet.model_config import encoder_grid


class Encoder(nn.Module):
    """(B, P, h, w) -> (B, latent).

    Args:
        planes: cost-volume channels P.
        feature_height: h.
        feature_width: w.
        latent: output size (128).
        norm: "none" (upstream) or "batch" (BatchNorm after conv1-3 and linear1-2; those layers then have no bias).
    """

    def __init__(self, planes: int, feature_height: int, feature_width: int, latent: int = 128,
                 norm: str = "none") -> None:
        super().__init__()
        if norm not in ("none", "batch"):
            raise ValueError(f"encoder norm must be none or batch, got {norm!r}")
        self.norm = norm
        bias = norm == "none"
        self.conv1 = nn.Conv2d(planes, 64, 6, 2, (2, 10), bias=bias)
        self.conv2 = nn.Conv2d(64, 128, 4, 4, bias=bias)
        self.conv3 = nn.Conv2d(128, 256, 4, 4, bias=bias)
        gh, gw = encoder_grid(feature_height, feature_width)
        if gh < 1 or gw < 1:
            raise ValueError(f"a {feature_height}x{feature_width} cost volume is too small for the encoder")
        self.flat_features = 256 * gh * gw
        self.linear1 = nn.Linear(self.flat_features, 512, bias=bias)
        self.linear2 = nn.Linear(512, 512, bias=bias)
        self.linear3 = nn.Linear(512, latent)
        # Identity when norm is "none", so one forward serves both and upstream state_dicts keep their keys.
        self.bn_conv = nn.ModuleList(_norm(nn.BatchNorm2d, c, norm) for c in (64, 128, 256))
        self.bn_linear = nn.ModuleList(_norm(nn.BatchNorm1d, 512, norm) for _ in range(2))

    def forward(self, volume: torch.Tensor) -> torch.Tensor:
        """(B, P, h, w) cost volume -> (B, latent) latent >= 0."""
        x = F.relu(self.bn_conv[0](self.conv1(volume)))
        x = F.relu(self.bn_conv[1](self.conv2(x)))
        x = F.relu(self.bn_conv[2](self.conv3(x)))
        x = torch.flatten(x, 1)
        x = F.relu(self.bn_linear[0](self.linear1(x)))
        x = F.relu(self.bn_linear[1](self.linear2(x)))
        return F.relu(self.linear3(x))


def _norm(kind: type[nn.Module], channels: int, norm: str) -> nn.Module:
    return kind(channels) if norm == "batch" else nn.Identity()
