"""The training loss: a weighted soft IoU over the octree levels (the public code's `model_loss`, docs/references.md).

    IoU_l = (sum p*g + 1) / (sum (p + g - p*g) + 1),   loss = sum_l w_l * (1 - IoU_l)

summed over the whole batch tensor (not averaged per sample), with +1 smoothing so an empty prediction of an
empty scene costs nothing. With the sparse decoder, probabilities outside the active sites are exactly 0, so the
dense formula equals upstream's `sparse_loss` over the stored entries.

Two options that make the loss match what the robot needs (`TrainingConfig.iou_reduction`, `band_weight`):
- per sample: IoU_l is computed for each sample and averaged, so a frame with few obstacles counts as much as a
  cluttered one (summed over the batch, a few near voxels drown in a wall's hundreds);
- voxel weights: every sum is weighted, w = band_weight for the voxel rows in the costmap's height band (what the
  robot can hit), 1 elsewhere; times near_weight for the voxel slabs nearer than near_z_max_m (camera z), where
  an imagined obstacle closes a doorway and a missed one is hit before the next replan.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch

from simnav.training.config import PAPER_LEVEL_WEIGHTS
from simnav.voxels import NUM_LEVELS, VoxelGridSpec


def soft_iou(pred: torch.Tensor, target: torch.Tensor, per_sample: bool = False,
             weight: torch.Tensor | None = None) -> torch.Tensor:
    """Smoothed soft IoU of a probability tensor and a 0/1 target of the same shape (any shape, e.g. (B, g, g, g)).

    Args:
        pred: probabilities.
        target: 0/1 ground truth of the same shape.
        per_sample: one IoU per element of the first axis, then their mean (else one IoU over every element).
        weight: optional voxel weights broadcastable to `pred` (e.g. (1, 1, g, 1) per row).

    Returns:
        A scalar tensor in (0, 1], differentiable in `pred`.
    """
    if pred.shape != target.shape:
        raise ValueError(f"prediction {tuple(pred.shape)} and target {tuple(target.shape)} differ in shape")
    target = target.to(pred.dtype)
    inter = pred * target
    union = pred + target - inter
    if weight is not None:
        inter, union = inter * weight, union * weight
    if per_sample:
        dims = tuple(range(1, pred.dim()))
        return ((inter.sum(dims) + 1.0) / (union.sum(dims) + 1.0)).mean()
    return (inter.sum() + 1.0) / (union.sum() + 1.0)


def _slab_weights(grid: VoxelGridSpec, axis: int, lo_m: float, hi_m: float, weight: float
                  ) -> tuple[torch.Tensor, ...]:
    """Per level, voxel weights along one grid axis: `weight` for the slabs overlapping [lo_m, hi_m), 1 elsewhere.

    Args:
        grid: the finest grid (camera optical frame).
        axis: 1 (y, rows: shape (1, 1, g, 1)) or 2 (z, depth: shape (1, 1, 1, g)).
        lo_m: start of the range along that axis (m).
        hi_m: end of the range along that axis (m).
        weight: weight of the overlapping slabs.
    """
    out = []
    shape = [1, 1, 1, 1]
    for level in range(1, NUM_LEVELS + 1):
        g = grid.level_size(level)
        s = grid.level_voxel_size_m(level)
        start = float(grid.min_m[axis]) + s * torch.arange(g, dtype=torch.float64)
        inside = (start < hi_m) & (start + s > lo_m)
        shape[axis + 1] = g
        out.append(torch.where(inside, weight, 1.0).float().reshape(shape))
        shape[axis + 1] = 1
    return tuple(out)


def band_weights(grid: VoxelGridSpec, y_min_m: float, y_max_m: float, band_weight: float
                 ) -> tuple[torch.Tensor, ...]:
    """Per level, (1, 1, g, 1) voxel weights: `band_weight` for the rows whose y-range overlaps [y_min, y_max).

    Args:
        grid: the finest grid (camera optical frame; y down, so the band lies near the bottom rows).
        y_min_m: top of the band in camera y (m).
        y_max_m: bottom of the band in camera y (m).
        band_weight: weight of the band's rows; 1 elsewhere.
    """
    return _slab_weights(grid, 1, y_min_m, y_max_m, band_weight)


def near_weights(grid: VoxelGridSpec, z_max_m: float, near_weight: float) -> tuple[torch.Tensor, ...]:
    """Per level, (1, 1, 1, g) voxel weights: `near_weight` for the slabs whose z-range starts before `z_max_m`.

    Args:
        grid: the finest grid (camera optical frame; z forward from the camera).
        z_max_m: far end of the near range in camera z (m).
        near_weight: weight of the near slabs; 1 elsewhere.
    """
    return _slab_weights(grid, 2, -math.inf, z_max_m, near_weight)


@dataclass
class LossOutput:
    """The weighted loss and its parts.

    Attributes:
        total: scalar tensor to back-propagate, sum_l w_l (1 - IoU_l).
        level_loss: 1 - IoU_l per decoded level (floats, coarse to fine).
        level_iou: soft IoU_l per decoded level (floats).
        plane: the auxiliary cost-volume plane loss (nats) when it was used (already weighted into `total`).
    """

    total: torch.Tensor
    level_loss: tuple[float, ...]
    level_iou: tuple[float, ...]
    plane: float | None = None


def octree_iou_loss(probabilities: Sequence[torch.Tensor], targets: Sequence[torch.Tensor],
                    weights: Sequence[float] = PAPER_LEVEL_WEIGHTS, per_sample: bool = False,
                    voxel_weights: Sequence[torch.Tensor] | None = None) -> LossOutput:
    """Weighted soft-IoU loss over the decoded levels.

    Args:
        probabilities: per level, coarse to fine, (B, g, g, g) occupancy probabilities.
        targets: ground truth per level, (B, g, g, g) 0/1 (at least as many levels as `probabilities`).
        weights: loss weight per level (at least as many as `probabilities`); not renormalised, so a run decoding
            fewer levels has a smaller loss scale.
        per_sample: IoU per sample, averaged over the batch (else summed over the batch, the paper's).
        voxel_weights: per level, voxel weights broadcastable to (B, g, g, g) (`band_weights`), or None.

    Returns:
        LossOutput with the total and the per-level losses and IoUs.
    """
    if len(probabilities) > min(len(targets), len(weights)):
        raise ValueError(f"{len(probabilities)} predicted levels but {len(targets)} targets and "
                         f"{len(weights)} weights")
    vw = list(voxel_weights) if voxel_weights is not None else [None] * len(probabilities)
    ious = [soft_iou(p, t, per_sample, None if w is None else w.to(p.device))
            for p, t, w in zip(probabilities, targets, vw, strict=False)]
    zero = torch.zeros((), device=probabilities[0].device)
    total = sum((w * (1.0 - iou) for w, iou in zip(weights, ious, strict=False)), zero)
    detached = [float(iou.detach()) for iou in ious]
    return LossOutput(total, tuple(1.0 - v for v in detached), tuple(detached))


# ---------------------------------------------------------------------------------------------------------------
# Auxiliary: the cost volume as a classifier of disparity planes
# ---------------------------------------------------------------------------------------------------------------


def plane_targets(disparity_px: torch.Tensor, planes: Sequence[float], feature_hw: tuple[int, int]) -> torch.Tensor:
    """Soft plane labels of a cost volume from a full-resolution disparity map.

    Each feature pixel covers an s x s block of the disparity map (s = H / h, a whole number); its disparity is
    the block's median, converted to feature columns (x w / W), clipped to the planes' range and split between
    the two planes that bracket it in proportion to closeness ("two-hot"), so a target between planes keeps its
    sub-plane value. Pixels with no valid disparity (0: nothing hit within range) belong to plane 0 (infinity).

    Args:
        disparity_px: (B, H, W) disparity in pixels of the stored images (0 = invalid / infinitely far).
        planes: the cost volume's plane shifts in feature columns, ascending from 0 (`plane_disparities`).
        feature_hw: (h, w) of the cost volume.

    Returns:
        (B, P, h, w) targets summing to 1 over the planes.
    """
    b, height, width = disparity_px.shape
    h, w = feature_hw
    if height % h or width % w or height // h != width // w:
        raise ValueError(f"a {height}x{width} disparity map does not cover a {h}x{w} cost volume in square blocks")
    s = height // h
    blocks = disparity_px.reshape(b, h, s, w, s).permute(0, 1, 3, 2, 4).reshape(b, h, w, s * s)
    d = blocks.median(dim=-1).values * (w / width)
    shifts = torch.tensor(planes, dtype=d.dtype, device=d.device)
    if shifts[0] != 0 or bool((shifts[1:] <= shifts[:-1]).any()):
        raise ValueError(f"planes must ascend from 0, got {list(planes)}")
    d = d.clamp(0.0, float(shifts[-1]))
    upper = torch.searchsorted(shifts, d.contiguous(), right=False).clamp(1, len(planes) - 1)
    lower = upper - 1
    frac = (d - shifts[lower]) / (shifts[upper] - shifts[lower])
    targets = torch.zeros(b, len(planes), h, w, dtype=d.dtype, device=d.device)
    targets.scatter_(1, lower.unsqueeze(1), (1.0 - frac).unsqueeze(1))
    targets.scatter_add_(1, upper.unsqueeze(1), frac.unsqueeze(1))
    return targets


def plane_loss(cost_volume: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """Cross-entropy of a softmax over the cost volume's planes against soft plane targets, mean over pixels.

    It teaches the feature extractor to match the two images at the planes' shifts, which the occupancy loss
    alone, reaching the features only through the encoder's global latent, does slowly.

    Args:
        cost_volume: (B, P, h, w) matching scores (higher = the plane fits better).
        targets: (B, P, h, w) from `plane_targets`.

    Returns:
        A scalar tensor (nats).
    """
    if cost_volume.shape != targets.shape:
        raise ValueError(f"cost volume {tuple(cost_volume.shape)} and targets {tuple(targets.shape)} differ")
    return -(targets * torch.log_softmax(cost_volume.float(), dim=1)).sum(dim=1).mean()
