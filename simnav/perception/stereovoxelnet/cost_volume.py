"""The interlacing voxel cost volume (MobileStereoNet's interlace operator over the planes of D_vox).

For a plane of shift j (feature columns) the left features at column x and the right features at column x - j
are interleaved channel by channel (L0, R0, L1, R1, ...: 64 channels), the interleaved channel axis is treated
as a depth axis of length 64 and three depth-strided 3D convolutions (1->8, 8->16, 16->8, kernels (8|4|2, 3, 3),
depth stride = depth kernel, bias-free, BN + ReLU) squeeze it to 8 channels, then a 1x1 conv + BN + ReLU gives one
channel. Weights are shared by all planes. The first j columns of plane j stay 0.

A fractional shift j = k + f (the `subpixel` planes) pairs left column x with the right features linearly
interpolated at x - j, (1 - f) * right[x - k] + f * right[x - k - 1]; its first ceil(j) columns stay 0. Whole
shifts give exactly upstream's numbers.

Two implementations compute the same numbers:
- `per_plane` (the reference, as upstream): one Conv3d call per plane on the (W - j)-wide overlap. PyTorch runs
  these batch-1, 3x3 Conv3d calls on its slow im2col path.
- `batched` (default): every plane is zero-padded on the left to the full width W and all planes go through one
  Conv2d call per layer. A depth-strided Conv3d whose depth kernel equals its stride never mixes depth windows,
  so it is exactly a Conv2d on (depth windows folded into the batch) x (window depth x channels folded into the
  channels). Zeroing columns x < j after every layer reproduces the reference's zero padding at the overlap's left
  edge. In training, BatchNorm statistics are taken per plane over the valid columns only, and the running
  statistics are updated once per plane in plane order, exactly like the per-plane calls.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from simnav.perception.stereovoxelnet.macs import MacSink, conv_macs

#: Interleaved channels (2 x 32 reduced features) = depth of the 3D convolutions' input.
_INTERLACED = 64


class InterlaceCostVolume(nn.Module):
    """(B, 32, h, w) left and right features -> (B, P, h, w) cost volume, one channel per disparity plane.

    Args:
        planes: shift of each plane in feature columns (0 first), e.g. (0, 4, 5, ..., 30); may be fractional.
        feature_channels: channels of each input feature map (2 x this must be 64).

    Attributes:
        impl: "batched" (fast, default) or "per_plane" (the reference; thop counts its Conv3d per call).
    """

    def __init__(self, planes: tuple[float, ...], feature_channels: int = 32) -> None:
        super().__init__()
        if 2 * feature_channels != _INTERLACED:
            raise ValueError(f"the interlace convs expect 2 x {feature_channels} = {_INTERLACED} channels")
        self.planes = tuple(int(j) if float(j).is_integer() else float(j) for j in planes)
        self.impl = "batched"
        self.conv3d1 = nn.Conv3d(1, 8, (8, 3, 3), (8, 1, 1), (0, 1, 1), bias=False)
        self.bn1 = nn.BatchNorm3d(8)
        self.conv3d2 = nn.Conv3d(8, 16, (4, 3, 3), (4, 1, 1), (0, 1, 1), bias=False)
        self.bn2 = nn.BatchNorm3d(16)
        self.conv3d3 = nn.Conv3d(16, 8, (2, 3, 3), (2, 1, 1), (0, 1, 1), bias=False)
        self.bn3 = nn.BatchNorm3d(8)
        self.volume11 = nn.Conv2d(8, 1, 1, bias=False)
        self.bn11 = nn.BatchNorm2d(1)

    def forward(self, left: torch.Tensor, right: torch.Tensor, sink: MacSink | None = None) -> torch.Tensor:
        """Build the cost volume.

        Args:
            left: (B, 32, h, w) reduced left features.
            right: (B, 32, h, w) reduced right features.
            sink: where executed MACs are added (optional).

        Returns:
            (B, P, h, w) cost volume, P = len(planes).
        """
        if self.impl == "per_plane":
            return self._per_plane(left, right)
        return self._batched(left, right, sink)

    # -- reference ------------------------------------------------------------------------------------------
    def _per_plane(self, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
        b, c, h, w = left.shape
        volume = left.new_zeros(b, len(self.planes), h, w)
        for i, j in enumerate(self.planes):
            start = math.ceil(j)
            lslice = left[..., start:]
            rslice = shifted_right(right, j)
            x = torch.stack((lslice, rslice), dim=2).reshape(b, 2 * c, h, w - start).unsqueeze(1)
            x = F.relu(self.bn1(self.conv3d1(x)))
            x = F.relu(self.bn2(self.conv3d2(x)))
            x = F.relu(self.bn3(self.conv3d3(x))).squeeze(2)
            x = F.relu(self.bn11(self.volume11(x)))
            volume[:, i, :, start:] = x[:, 0]
        return volume

    # -- fast path -----------------------------------------------------------------------------------------
    def _batched(self, left: torch.Tensor, right: torch.Tensor, sink: MacSink | None) -> torch.Tensor:
        b, c, h, w = left.shape
        p = len(self.planes)
        cols = torch.arange(w, device=left.device)
        starts = torch.tensor([math.ceil(j) for j in self.planes], device=left.device)
        # (P, 1, 1, w, 1): 1 where plane p has a left/right overlap.
        valid = (cols[None, :] >= starts[:, None]).to(left.dtype).view(p, 1, 1, w, 1)
        # Work in NHWC (channels_last) throughout: oneDNN's fast kernels, and the depth folds below need no copy.
        lnhwc = left.permute(0, 2, 3, 1)
        rnhwc = right.permute(0, 2, 3, 1)
        # Interleaved pairs, (P, B, h, w, C, 2): left x and right x - j at column x >= j, zeros before.
        x = left.new_zeros(p, b, h, w, c, 2)
        for i, j in enumerate(self.planes):
            start = math.ceil(j)
            x[i, :, :, start:, :, 0] = lnhwc[:, :, start:]
            x[i, :, :, start:, :, 1] = shifted_right(rnhwc, j, dim=2)
        x = x.view(p * b, h, w, 2 * c)  # L0, R0, L1, R1, ...: the 64-deep axis
        # conv3d1 (depth kernel 8 = stride): 8 depth windows of 8 channels = a grouped conv with shared weights.
        x = self._layer(x, self.conv3d1.weight[:, 0], 8, self.bn1, valid, p, sink)  # (P*B, h, w, 8 x 8)
        # conv3d2 (depth 4 = stride): channels are ordered (depth, channel), so 2 windows = 2 groups of 32.
        x = self._layer(x, _fold(self.conv3d2.weight), 2, self.bn2, valid, p, sink)  # (P*B, h, w, 2 x 16)
        x = self._layer(x, _fold(self.conv3d3.weight), 1, self.bn3, valid, p, sink)  # (P*B, h, w, 8)
        x = self._layer(x, self.volume11.weight, 1, self.bn11, valid, p, sink)  # (P*B, h, w, 1)
        return x.reshape(p, b, h, w).transpose(0, 1)

    def _layer(self, x: torch.Tensor, weight: torch.Tensor, windows: int, bn: nn.modules.batchnorm._BatchNorm,
               valid: torch.Tensor, planes: int, sink: MacSink | None) -> torch.Tensor:
        """One depth-strided layer as a grouped Conv2d + per-plane BN + ReLU, zero outside each plane's overlap.

        Args:
            x: (P*B, h, w, windows * in) NHWC input, channels ordered (window, channel within the window).
            weight: (out, in, k, k) weight shared by the windows.
            windows: depth windows (groups).
            bn: BatchNorm over `out` channels (shared by the windows).
            valid: (P, 1, 1, w, 1) column mask.
            planes: P.
            sink: receives the executed MACs (optional).

        Returns:
            (P*B, h, w, windows * out) NHWC.
        """
        out_ch, _, k, _ = weight.shape
        n, h, w, _ = x.shape
        nchw = x.permute(0, 3, 1, 2)  # channels_last strides, no copy
        full = weight.repeat(windows, 1, 1, 1) if windows > 1 else weight
        if not bn.training and bn.running_mean is not None:
            # Inference: fold BN into the conv so the layer is one oneDNN call plus ReLU and the mask.
            scale = bn.weight * torch.rsqrt(bn.running_var + bn.eps)
            shift = bn.bias - bn.running_mean * scale
            full = full * scale.repeat(windows).view(-1, 1, 1, 1)
            y = F.conv2d(nchw, full.contiguous(memory_format=torch.channels_last), shift.repeat(windows),
                         padding=k // 2, groups=windows)
            y = y.permute(0, 2, 3, 1)
        else:
            y = F.conv2d(nchw, full.contiguous(memory_format=torch.channels_last), padding=k // 2, groups=windows)
            y = _plane_batch_norm(y.permute(0, 2, 3, 1), bn, valid, planes, windows)
        if sink is not None:
            sink.add(conv_macs(y.numel(), x.shape[-1] // windows, k * k))
        y = y.reshape(planes, n // planes, h, w, windows * out_ch)
        # relu(y) * valid in place (valid is 0/1); autograd needs out-of-place ops when it records.
        y = y.relu_().mul_(valid) if not torch.is_grad_enabled() else F.relu(y) * valid
        return y.reshape(n, h, w, windows * out_ch)


def shifted_right(right: torch.Tensor, shift: float, dim: int = -1) -> torch.Tensor:
    """The right features seen from left columns x = ceil(shift) .. w - 1, at column x - shift.

    Args:
        right: features with the image columns (w of them) along `dim`.
        shift: disparity in feature columns, >= 0; a fractional one interpolates linearly between columns.
        dim: the column axis.

    Returns:
        `right` narrowed to w - ceil(shift) columns along `dim`: entry x - ceil(shift) holds right(x - shift).
    """
    w = right.shape[dim]
    k = math.floor(shift)
    f = shift - k
    if f == 0:
        return right.narrow(dim, 0, w - k)
    # x - shift lies between columns x - k - 1 and x - k, for x = k + 1 .. w - 1.
    return (1.0 - f) * right.narrow(dim, 1, w - k - 1) + f * right.narrow(dim, 0, w - k - 1)


def _fold(weight: torch.Tensor) -> torch.Tensor:
    """Conv3d weight (O, I, kd, 3, 3) -> Conv2d weight (O, kd*I, 3, 3) for input channels ordered (depth, channel)."""
    o, i, kd, kh, kw = weight.shape
    return weight.permute(0, 2, 1, 3, 4).reshape(o, kd * i, kh, kw)


def _plane_batch_norm(y: torch.Tensor, bn: nn.modules.batchnorm._BatchNorm, valid: torch.Tensor,
                      planes: int, windows: int) -> torch.Tensor:
    """Training-mode BatchNorm with statistics per plane over its valid columns and all depth windows.

    Args:
        y: (P*N, h, w, windows * C) NHWC conv output, planes outermost.
        bn: supplies the affine parameters and the running statistics (updated once per plane, in order).
        valid: (P, 1, 1, w, 1) column mask.
        planes: P.
        windows: depth windows sharing each BN channel.

    Returns:
        Same shape; normalised (garbage in masked columns, which the caller zeroes).
    """
    n, h, w, wc = y.shape
    c = wc // windows
    y6 = y.reshape(planes, n // planes, h, w, windows, c)
    mask = valid.unsqueeze(-1)  # (P, 1, 1, w, 1, 1)
    count = valid.sum(dim=3).view(planes, 1, 1, 1, 1, 1) * (n // planes) * h * windows
    dims = (1, 2, 3, 4)
    mean = (y6 * mask).sum(dim=dims, keepdim=True) / count
    centred = (y6 - mean) * mask
    var = (centred * centred).sum(dim=dims, keepdim=True) / count
    if bn.track_running_stats and bn.running_mean is not None:
        with torch.no_grad():
            momentum = 0.1 if bn.momentum is None else bn.momentum
            unbiased = var * count / (count - 1).clamp(min=1)
            for p in range(planes):
                bn.running_mean.mul_(1 - momentum).add_(momentum * mean[p].flatten())
                bn.running_var.mul_(1 - momentum).add_(momentum * unbiased[p].flatten())
            bn.num_batches_tracked.add_(planes)
    out = (y6 - mean) * torch.rsqrt(var + bn.eps)
    if bn.affine:
        out = out * bn.weight + bn.bias
    return out.reshape(n, h, w, wc)
