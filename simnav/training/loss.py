"""The training loss: a weighted soft IoU over the octree levels (the public code's `model_loss`, facts file §5).

    IoU_l = (sum p*g + 1) / (sum (p + g - p*g) + 1),   loss = sum_l w_l * (1 - IoU_l)

summed over the whole batch tensor (not averaged per sample), with +1 smoothing so an empty prediction of an
empty scene costs nothing. With the sparse decoder, probabilities outside the active sites are exactly 0, so the
dense formula equals upstream's `sparse_loss` over the stored entries.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from simnav.training.config import PAPER_LEVEL_WEIGHTS


def soft_iou(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Smoothed soft IoU of a probability tensor and a 0/1 target of the same shape (any shape, e.g. (B, g, g, g)).

    Returns:
        A scalar tensor in (0, 1], differentiable in `pred`; the sums run over every element, batch included.
    """
    if pred.shape != target.shape:
        raise ValueError(f"prediction {tuple(pred.shape)} and target {tuple(target.shape)} differ in shape")
    target = target.to(pred.dtype)
    inter = (pred * target).sum()
    union = (pred + target - pred * target).sum()
    return (inter + 1.0) / (union + 1.0)


@dataclass
class LossOutput:
    """The weighted loss and its parts.

    Attributes:
        total: scalar tensor to back-propagate, sum_l w_l (1 - IoU_l).
        level_loss: 1 - IoU_l per decoded level (floats, coarse to fine).
        level_iou: soft IoU_l per decoded level (floats).
    """

    total: torch.Tensor
    level_loss: tuple[float, ...]
    level_iou: tuple[float, ...]


def octree_iou_loss(probabilities: Sequence[torch.Tensor], targets: Sequence[torch.Tensor],
                    weights: Sequence[float] = PAPER_LEVEL_WEIGHTS) -> LossOutput:
    """Weighted soft-IoU loss over the decoded levels.

    Args:
        probabilities: per level, coarse to fine, (B, g, g, g) occupancy probabilities.
        targets: ground truth per level, (B, g, g, g) 0/1 (at least as many levels as `probabilities`).
        weights: loss weight per level (at least as many as `probabilities`); not renormalised, so a run decoding
            fewer levels has a smaller loss scale.

    Returns:
        LossOutput with the total and the per-level losses and IoUs.
    """
    if len(probabilities) > min(len(targets), len(weights)):
        raise ValueError(f"{len(probabilities)} predicted levels but {len(targets)} targets and "
                         f"{len(weights)} weights")
    ious = [soft_iou(p, t) for p, t in zip(probabilities, targets, strict=False)]
    zero = torch.zeros((), device=probabilities[0].device)
    total = sum((w * (1.0 - iou) for w, iou in zip(weights, ious, strict=False)), zero)
    detached = [float(iou.detach()) for iou in ious]
    return LossOutput(total, tuple(1.0 - v for v in detached), tuple(detached))
