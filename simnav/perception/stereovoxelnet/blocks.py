"""2D building blocks: MobileStereoNet's mobile residual blocks, the halved feature extractor, channel reduction.

Shapes are (B, C, H, W). All convolutions are bias-free and followed by BatchNorm unless stated otherwise,
as in MobileStereoNet (docs/references.md [MSNet]).
"""

from __future__ import annotations

import math

import torch
from torch import nn


def init_weights(module: nn.Module) -> None:
    """MobileStereoNet initialisation: conv weights ~ N(0, sqrt(2 / (prod(kernel) * out_ch))), BN 1/0, Linear bias 0.

    Transposed convolutions keep PyTorch's default initialisation, as upstream does.
    """
    for m in module.modules():
        if isinstance(m, (nn.Conv2d, nn.Conv3d)):
            n = math.prod(m.kernel_size) * m.out_channels
            nn.init.normal_(m.weight, 0.0, math.sqrt(2.0 / n))
        elif isinstance(m, (nn.BatchNorm2d, nn.BatchNorm3d)):
            nn.init.ones_(m.weight)
            nn.init.zeros_(m.bias)
        elif isinstance(m, nn.Linear) and m.bias is not None:
            nn.init.zeros_(m.bias)


def conv_bn(in_ch: int, out_ch: int, kernel: int, stride: int = 1, padding: int = 0, dilation: int = 1,
            groups: int = 1) -> nn.Sequential:
    """Conv2d (no bias) followed by BatchNorm2d."""
    return nn.Sequential(
        nn.Conv2d(in_ch, out_ch, kernel, stride, padding, dilation=dilation, groups=groups, bias=False),
        nn.BatchNorm2d(out_ch),
    )


class MobileV2Residual(nn.Module):
    """Inverted residual block (MobileNetV2): 1x1 expand, 3x3 depthwise, 1x1 linear projection.

    Args:
        in_ch: input channels.
        out_ch: output channels.
        stride: depthwise stride (1 or 2).
        expansion: hidden = int(in_ch * expansion); 1 drops the expanding 1x1 conv.
        dilation: depthwise dilation (padding equals it, so the size only depends on the stride).
    """

    def __init__(self, in_ch: int, out_ch: int, stride: int, expansion: float, dilation: int = 1) -> None:
        super().__init__()
        hidden = int(in_ch * expansion)
        self.use_residual = stride == 1 and in_ch == out_ch
        layers: list[nn.Module] = []
        if expansion != 1:
            layers += [nn.Conv2d(in_ch, hidden, 1, bias=False), nn.BatchNorm2d(hidden), nn.ReLU6(inplace=True)]
        layers += [
            nn.Conv2d(hidden, hidden, 3, stride, padding=dilation, dilation=dilation, groups=hidden, bias=False),
            nn.BatchNorm2d(hidden), nn.ReLU6(inplace=True),
            nn.Conv2d(hidden, out_ch, 1, bias=False), nn.BatchNorm2d(out_ch),
        ]
        self.conv = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, in_ch, H, W) -> (B, out_ch, H/stride, W/stride)."""
        out = self.conv(x)
        return x + out if self.use_residual else out


class MobileV1Residual(nn.Module):
    """Two depthwise-separable 3x3 convs with a skip connection and no activation after the add.

    Args:
        in_ch: input channels.
        out_ch: output channels.
        stride: stride of the first depthwise conv; a 1x1 conv + BN projects the skip when the stride or the
            width changes.
        dilation: dilation of both depthwise convs (padding = dilation).
    """

    def __init__(self, in_ch: int, out_ch: int, stride: int = 1, dilation: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Sequential(
            *conv_bn(in_ch, in_ch, 3, stride, dilation, dilation, groups=in_ch), nn.ReLU6(inplace=True),
            *conv_bn(in_ch, out_ch, 1), nn.ReLU6(inplace=True),
        )
        self.conv2 = nn.Sequential(
            *conv_bn(out_ch, out_ch, 3, 1, dilation, dilation, groups=out_ch), nn.ReLU6(inplace=True),
            *conv_bn(out_ch, out_ch, 1),
        )
        self.downsample = conv_bn(in_ch, out_ch, 1, stride) if stride != 1 or in_ch != out_ch else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, in_ch, H, W) -> (B, out_ch, H/stride, W/stride)."""
        skip = x if self.downsample is None else self.downsample(x)
        return self.conv2(self.conv1(x)) + skip


def _stage(in_ch: int, out_ch: int, blocks: int, stride: int, dilation: int = 1) -> nn.Sequential:
    layers = [MobileV1Residual(in_ch, out_ch, stride, dilation)]
    layers += [MobileV1Residual(out_ch, out_ch, 1, dilation) for _ in range(blocks - 1)]
    return nn.Sequential(*layers)


class FeatureExtractor(nn.Module):
    """MobileStereoNet's 2D feature extractor with the widths halved (32/64/64), ReLUs after the first stage.

    (B, 3, H, W) normalised RGB -> (B, 160, H/4, W/4): the concatenation of layer2 (32), layer3 (64) and the
    dilated layer4 (64). 130,128 parameters.
    """

    out_channels = 160

    def __init__(self) -> None:
        super().__init__()
        self.firstconv = nn.Sequential(
            MobileV2Residual(3, 32, 2, 3), nn.ReLU(inplace=True),
            MobileV2Residual(32, 32, 1, 3), nn.ReLU(inplace=True),
            MobileV2Residual(32, 32, 1, 3), nn.ReLU(inplace=True),
        )
        self.layer1 = _stage(32, 32, 3, 1)
        self.layer2 = _stage(32, 32, 16, 2)
        self.layer3 = _stage(32, 64, 3, 1)
        self.layer4 = _stage(64, 64, 3, 1, dilation=2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) -> (B, 160, H/4, W/4)."""
        l2 = self.layer2(self.layer1(self.firstconv(x)))
        l3 = self.layer3(l2)
        l4 = self.layer4(l3)
        return torch.cat((l2, l3, l4), dim=1)


class ChannelReduction(nn.Module):
    """The 1x1 "preconv": 160 -> 128 -> 64 (conv+BN+ReLU) -> 32 (plain conv with bias). 31,136 parameters."""

    def __init__(self, in_ch: int = FeatureExtractor.out_channels, out_ch: int = 32) -> None:
        super().__init__()
        self.layers = nn.Sequential(
            *conv_bn(in_ch, 128, 1), nn.ReLU(inplace=True),
            *conv_bn(128, 64, 1), nn.ReLU(inplace=True),
            nn.Conv2d(64, out_ch, 1),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 160, h, w) -> (B, 32, h, w)."""
        return self.layers(x)


def _conv_then_bn(layer: nn.Module, following: nn.Module) -> bool:
    """A Conv2d followed by a BatchNorm2d, or a Conv3d followed by a BatchNorm3d: foldable into one conv."""
    return ((isinstance(layer, nn.Conv2d) and isinstance(following, nn.BatchNorm2d))
            or (isinstance(layer, nn.Conv3d) and isinstance(following, nn.BatchNorm3d)))


def fuse_conv_bn(module: nn.Module) -> nn.Module:
    """Fold every Conv2d (Conv3d) directly followed by a BatchNorm2d (BatchNorm3d) in an nn.Sequential into one conv.

    For inference only (eval-mode BN statistics are baked in; the module can no longer train). Works in place on
    every nested module, Sequentials inside Sequentials included, and returns `module`. Numerically equal up to
    float rounding.
    """
    for name, child in module.named_children():
        setattr(module, name, _fused(child))
    return module


def _fused(module: nn.Module) -> nn.Module:
    """`module` with its conv + BN pairs folded: a Sequential is rebuilt (its own pairs too), others in place."""
    from torch.nn.utils.fusion import fuse_conv_bn_eval  # noqa: PLC0415 - inference-only utility

    if not isinstance(module, nn.Sequential):
        return fuse_conv_bn(module)
    layers = [_fused(layer) for layer in module]
    fused: list[nn.Module] = []
    i = 0
    while i < len(layers):
        if i + 1 < len(layers) and _conv_then_bn(layers[i], layers[i + 1]):
            fused.append(fuse_conv_bn_eval(layers[i].eval(), layers[i + 1].eval()))
            i += 2
        else:
            fused.append(layers[i])
            i += 1
    return nn.Sequential(*fused)
