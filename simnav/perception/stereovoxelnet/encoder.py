"""Encoder: cost volume (B, P, h, w) -> non-negative latent (B, 128). Three strided convs then three linears.

No BatchNorm and no skip connections (upstream calls it UNet). The first linear layer's input size follows from
the configured feature size h x w instead of upstream's hard-wired 5376 (= 256 x 3 x 7 for 100 x 220).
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
    """

    def __init__(self, planes: int, feature_height: int, feature_width: int, latent: int = 128) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(planes, 64, 6, 2, (2, 10))
        self.conv2 = nn.Conv2d(64, 128, 4, 4)
        self.conv3 = nn.Conv2d(128, 256, 4, 4)
        gh, gw = encoder_grid(feature_height, feature_width)
        if gh < 1 or gw < 1:
            raise ValueError(f"a {feature_height}x{feature_width} cost volume is too small for the encoder")
        self.flat_features = 256 * gh * gw
        self.linear1 = nn.Linear(self.flat_features, 512)
        self.linear2 = nn.Linear(512, 512)
        self.linear3 = nn.Linear(512, latent)

    def forward(self, volume: torch.Tensor) -> torch.Tensor:
        """(B, P, h, w) cost volume -> (B, latent) latent >= 0."""
        x = F.relu(self.conv1(volume))
        x = F.relu(self.conv2(x))
        x = F.relu(self.conv3(x))
        x = torch.flatten(x, 1)
        x = F.relu(self.linear1(x))
        x = F.relu(self.linear2(x))
        return F.relu(self.linear3(x))
