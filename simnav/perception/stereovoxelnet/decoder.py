"""Octree decoder: latent (B, 128) -> occupancy probabilities at 8^3, 16^3, 32^3 and 64^3.

Grids are indexed [b, ix, iy, iz] (simnav.voxels convention: x right, y down, z forward); the 3D conv axes
(D, H, W) are (x, y, z).

Trunk (all convs bias-free, each followed by BN3d + ReLU; docs/references.md [SVN code]):
    deconv1  ConvT(128->64, k5, s2)      ; Conv(64->64, k2)   1 -> 5 -> 4
    deconv2  ConvT(64->32, k5, s2, p1)   ; Conv(32->32, k2)   -> 9 -> 8      head1: 1x1 Conv(32->1) + sigmoid = level 1
    deconv3  ConvT(32->16, k6, s2, p1)   ; Conv(16->16, k3)   -> 18 -> 16    head2 (16->1) = level 2
    deconv4  ConvT(16->8, k6, s2, p1)    ; Conv(8->8, k3)     -> 34 -> 32    head3 (8->1) = level 3
    deconv5  ConvT(8->1, k6, s2, p2, bias) + sigmoid          -> 64          = level 4

Modes:
- `straight`: the trunk only, one 64^3 output (no heads; upstream Voxel2D).
- `dense`: the trunk plus the side heads, nothing masked (upstream Voxel2D_hie).
- `sparse`: level 1 is dense. For level l+1 the mask M_l (the level-l prediction >= threshold, or a given
  ground-truth mask, or with `union_with_predictions` the union of both) selects the active coarse voxels; only
  their children A_{l+1} (8 per active voxel) are computed, with gather-GEMM sparse convolutions. Inactive
  voxels have probability exactly 0. An empty mask means nothing deeper is computed (zero MACs).

What sparse computes, exactly: the dense decoder in which (i) the input of level l+1 is F_l * M_l, (ii) after
every transposed conv, the valid conv and their BN + ReLU, features outside A_{l+1} are set to 0 (A is placed one
voxel in from the border in the (2g+2)^3 transposed-conv output, where the valid 3x3x3 conv reads it), (iii) in
training, BatchNorm statistics are taken over the active sites only, and (iv) the head's probability is
multiplied by A_{l+1}; M_{l+1} = (p >= threshold) and A_{l+1}. `decode_masked_dense` implements that definition
with dense convolutions; the tests check that sparse equals it, forward and backward.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from simnav.perception.stereovoxelnet.macs import MacSink, linear_macs
from simnav.perception.stereovoxelnet.sparse_conv import SparseVoxels, submanifold_conv3, upconv_children

LEVEL_SIZES = (8, 16, 32, 64)


class UpBlock(nn.Module):
    """ConvTranspose3d + BN + ReLU, then a valid Conv3d + BN + ReLU (both bias-free)."""

    def __init__(self, in_ch: int, out_ch: int, up_kernel: int, padding: int, conv_kernel: int) -> None:
        super().__init__()
        self.up = nn.ConvTranspose3d(in_ch, out_ch, up_kernel, 2, padding, bias=False)
        self.up_bn = nn.BatchNorm3d(out_ch)
        self.conv = nn.Conv3d(out_ch, out_ch, conv_kernel, bias=False)
        self.conv_bn = nn.BatchNorm3d(out_ch)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, in, g, g, g) -> (B, out, g', g', g')."""
        x = F.relu(self.up_bn(self.up(x)))
        return F.relu(self.conv_bn(self.conv(x)))


def sparse_bn_relu(x: torch.Tensor, bn: nn.modules.batchnorm._BatchNorm) -> torch.Tensor:
    """BN + ReLU on (N, C) active-site features; statistics over the active sites in training.

    A single active site has no batch variance: it is then normalised with the running statistics.
    """
    training = bn.training and x.shape[0] > 1
    return F.relu(F.batch_norm(x, bn.running_mean, bn.running_var, bn.weight, bn.bias, training,
                               0.1 if bn.momentum is None else bn.momentum, bn.eps))


def _masked_bn_relu(x: torch.Tensor, bn: nn.modules.batchnorm._BatchNorm, mask: torch.Tensor) -> torch.Tensor:
    """Dense reference of `sparse_bn_relu`: (B, C, g, g, g) -> same, 0 outside `mask` (B, g, g, g)."""
    sites = mask.nonzero()
    active = x.permute(0, 2, 3, 4, 1)[sites[:, 0], sites[:, 1], sites[:, 2], sites[:, 3]]
    return SparseVoxels(sites, sparse_bn_relu(active, bn), x.shape[0], x.shape[-1]).to_dense()


def children_mask(mask: torch.Tensor) -> torch.Tensor:
    """(B, g, g, g) bool -> (B, 2g, 2g, 2g): every child of a true voxel is true."""
    return mask.repeat_interleave(2, 1).repeat_interleave(2, 2).repeat_interleave(2, 3)


def gate_mask(p: torch.Tensor, level: int, masks: Sequence[torch.Tensor] | None, threshold: float,
              union_with_predictions: bool) -> torch.Tensor:
    """Which voxels of `level` open their children at the next level.

    Args:
        p: (B, g, g, g) probabilities of `level`.
        level: 1-based level of `p`.
        masks: ground-truth masks of levels 1.. (teacher forcing), or None for the model's own predictions.
        threshold: probability counted as occupied.
        union_with_predictions: with masks, also open the voxels the model itself calls occupied.

    Returns:
        (B, g, g, g) bool, detached.
    """
    if masks is None:
        return (p >= threshold).detach()
    if len(masks) < level:
        raise ValueError(f"masks must cover levels 1..max_level-1; got {len(masks)}")
    mask = masks[level - 1].to(device=p.device, dtype=torch.bool)
    if mask.shape != p.shape:
        raise ValueError(f"mask of level {level} has shape {tuple(mask.shape)}, expected {tuple(p.shape)}")
    if union_with_predictions:
        mask = mask | (p >= threshold).detach()
    return mask


class OctreeDecoder(nn.Module):
    """Latent -> coarse-to-fine occupancy probabilities.

    Args:
        mode: "straight", "dense" or "sparse".
        latent: latent size (128).
        threshold: probability at which a voxel counts as occupied (sparse masks).
    """

    def __init__(self, mode: str = "dense", latent: int = 128, threshold: float = 0.5) -> None:
        super().__init__()
        if mode not in ("straight", "dense", "sparse"):
            raise ValueError(f"decoder mode must be straight, dense or sparse, got {mode!r}")
        self.mode = mode
        self.threshold = threshold
        # Training option: gate by ground truth OR own prediction, so the finer levels also learn to empty the
        # children of falsely occupied voxels, which they meet when deployed (ground truth alone never shows them).
        self.union_with_predictions = False
        self.deconv1 = UpBlock(latent, 64, 5, 0, 2)
        self.deconv2 = UpBlock(64, 32, 5, 1, 2)
        self.deconv3 = UpBlock(32, 16, 6, 1, 3)
        self.deconv4 = UpBlock(16, 8, 6, 1, 3)
        self.deconv5 = nn.ConvTranspose3d(8, 1, 6, 2, 2, bias=True)
        if mode != "straight":
            self.heads = nn.ModuleList([nn.Conv3d(c, 1, 1, bias=False) for c in (32, 16, 8)])

    @property
    def blocks(self) -> tuple[UpBlock, UpBlock, UpBlock]:
        """The up blocks producing levels 1, 2, 3."""
        return self.deconv2, self.deconv3, self.deconv4

    def forward(self, latent: torch.Tensor, max_level: int = 4, masks: Sequence[torch.Tensor] | None = None,
                sink: MacSink | None = None, stage_ms: dict[str, float] | None = None
                ) -> tuple[tuple[torch.Tensor, ...], tuple[int, ...]]:
        """Decode levels 1..max_level.

        Args:
            latent: (B, 128) latent vector.
            max_level: finest level decoded (1..4); straight mode only supports 4.
            masks: sparse mode only: ground-truth masks (B, g_l, g_l, g_l) bool for levels 1..max_level-1
                (teacher forcing); None uses the model's own binarised predictions.
            sink: counts executed MACs into stages "decoder_l1" ... (optional).
            stage_ms: receives the wall time of each level, keys "decoder_l1" ... (optional).

        Returns:
            (probabilities, active): probabilities per decoded level, (B, g, g, g) in [0, 1] indexed [b, ix, iy, iz];
            active voxels (computed sites summed over the batch) per level.
        """
        if not 1 <= max_level <= 4:
            raise ValueError(f"max_level must be in 1..4, got {max_level}")
        if self.mode == "straight" and max_level != 4:
            raise ValueError("the straight decoder only has the 64^3 output; use max_level=4")
        if masks is not None and self.mode != "sparse":
            raise ValueError("masks are only used by the sparse decoder")
        sink = sink if sink is not None else MacSink()
        stage_ms = stage_ms if stage_ms is not None else {}
        x = latent.reshape(latent.shape[0], -1, 1, 1, 1)
        if self.mode == "straight":
            with sink.in_stage("decoder_l4"):
                t0 = time.perf_counter()
                x = self.deconv4(self.deconv3(self.deconv2(self.deconv1(x))))
                out = torch.sigmoid(self.deconv5(x)).squeeze(1)
                stage_ms["decoder_l4"] = (time.perf_counter() - t0) * 1e3
            return (out,), (out[0].numel() * out.shape[0],)
        probs: list[torch.Tensor] = []
        active: list[int] = []
        with sink.in_stage("decoder_l1"):
            t0 = time.perf_counter()
            x = self.deconv2(self.deconv1(x))
            p = torch.sigmoid(self.heads[0](x)).squeeze(1)
            stage_ms["decoder_l1"] = (time.perf_counter() - t0) * 1e3
        probs.append(p)
        active.append(p.numel())
        if self.mode == "dense":
            for level in range(2, max_level + 1):
                with sink.in_stage(f"decoder_l{level}"):
                    t0 = time.perf_counter()
                    if level < 4:
                        x = self.blocks[level - 1](x)
                        p = torch.sigmoid(self.heads[level - 1](x)).squeeze(1)
                    else:
                        p = torch.sigmoid(self.deconv5(x)).squeeze(1)
                    stage_ms[f"decoder_l{level}"] = (time.perf_counter() - t0) * 1e3
                probs.append(p)
                active.append(p.numel())
            return tuple(probs), tuple(active)
        return self._sparse_levels(x, p, max_level, masks, sink, stage_ms)

    def _level_mask(self, p: torch.Tensor, level: int, masks: Sequence[torch.Tensor] | None) -> torch.Tensor:
        return gate_mask(p, level, masks, self.threshold, self.union_with_predictions)

    def _sparse_levels(self, x: torch.Tensor, p: torch.Tensor, max_level: int,
                       masks: Sequence[torch.Tensor] | None, sink: MacSink, stage_ms: dict[str, float]
                       ) -> tuple[tuple[torch.Tensor, ...], tuple[int, ...]]:
        probs = [p]
        active = [p.numel()]
        b = p.shape[0]
        if max_level == 1:
            return tuple(probs), tuple(active)
        # Level-1 mask: all of level 1 was computed, so every masked site has features.
        sv = SparseVoxels.from_dense(x, self._level_mask(p, 1, masks))
        for level in range(2, max_level + 1):
            name = f"decoder_l{level}"
            g = LEVEL_SIZES[level - 1]
            with sink.in_stage(name):
                t0 = time.perf_counter()
                if level < 4:
                    block = self.blocks[level - 1]
                    up = upconv_children(sv, block.up.weight, sink=sink)
                    up.features = sparse_bn_relu(up.features, block.up_bn)
                    feats = sparse_bn_relu(submanifold_conv3(up, block.conv.weight, sink=sink), block.conv_bn)
                    head = self.heads[level - 1].weight.reshape(1, -1)
                    logits = feats @ head.t()
                    sink.add(linear_macs(feats.shape[0], head.shape[1], 1))
                    sv = SparseVoxels(up.sites, feats, b, g)
                else:
                    up = upconv_children(sv, self.deconv5.weight, self.deconv5.bias, sink=sink)
                    logits = up.features
                site_p = torch.sigmoid(logits[:, 0])
                s = up.sites
                p = site_p.new_zeros(b, g, g, g).index_put((s[:, 0], s[:, 1], s[:, 2], s[:, 3]), site_p)
                stage_ms[name] = (time.perf_counter() - t0) * 1e3
            probs.append(p)
            active.append(up.count)
            if level < max_level:
                if masks is None:
                    keep = (site_p >= self.threshold).detach()
                else:
                    m = self._level_mask(p, level, masks)
                    keep = m[s[:, 0], s[:, 1], s[:, 2], s[:, 3]]
                sv = sv.select(keep)
        return tuple(probs), tuple(active)

    def decode_masked_dense(self, latent: torch.Tensor, max_level: int = 4,
                            masks: Sequence[torch.Tensor] | None = None) -> tuple[torch.Tensor, ...]:
        """Reference for the sparse mode with dense convolutions and masks (see the module docstring).

        Args:
            latent: (B, 128).
            max_level: 1..4.
            masks: optional ground-truth masks for levels 1..max_level-1, as in `forward`.

        Returns:
            Probabilities per level, (B, g, g, g), equal to the sparse mode's.
        """
        if self.mode == "straight":
            raise ValueError("the straight decoder has no side heads to mask with")
        x = self.deconv2(self.deconv1(latent.reshape(latent.shape[0], -1, 1, 1, 1)))
        p = torch.sigmoid(self.heads[0](x)).squeeze(1)
        probs = [p]
        mask = self._level_mask(p, 1, masks)
        for level in range(2, max_level + 1):
            area = children_mask(mask)
            xin = x * mask.unsqueeze(1).to(x.dtype)
            if level < 4:
                block = self.blocks[level - 1]
                y = _masked_bn_relu(block.up(xin), block.up_bn, F.pad(area, (1, 1, 1, 1, 1, 1)))
                x = _masked_bn_relu(block.conv(y), block.conv_bn, area)
                p = torch.sigmoid(self.heads[level - 1](x)).squeeze(1) * area
            else:
                p = torch.sigmoid(self.deconv5(xin)).squeeze(1) * area
            probs.append(p)
            if level < max_level:
                mask = (self._level_mask(p, level, masks) if masks is not None else (p >= self.threshold)) & area
        return tuple(probs)
