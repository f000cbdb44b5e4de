"""Occupancy metrics, per octree level: IoU with +1 smoothing and Chamfer distance (the paper's conventions)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from simnav.voxels import OccupancyPyramid, VoxelGridSpec


def smoothed_iou(pred: np.ndarray, gt: np.ndarray) -> float:
    """IoU of two binary grids with +1 smoothing: (|P and G| + 1) / (|P or G| + 1).

    The smoothing makes an empty prediction of an empty scene score 1, as in the paper's evaluation.
    """
    pred, gt = np.asarray(pred, dtype=bool), np.asarray(gt, dtype=bool)
    if pred.shape != gt.shape:
        raise ValueError(f"grids differ in shape: {pred.shape} vs {gt.shape}")
    return float((np.logical_and(pred, gt).sum() + 1) / (np.logical_or(pred, gt).sum() + 1))


@dataclass(frozen=True)
class ChamferResult:
    """Chamfer distance of two point clouds and whether either was empty.

    Attributes:
        value_m2: squared nearest-neighbour distance averaged over each cloud, both directions summed (m^2);
            0 when both clouds are empty, NaN when exactly one is (undefined, reported by the flags).
        pred_empty: the predicted cloud had no points.
        gt_empty: the ground-truth cloud had no points.
    """

    value_m2: float
    pred_empty: bool
    gt_empty: bool

    @property
    def defined(self) -> bool:
        """True unless exactly one cloud was empty."""
        return not math.isnan(self.value_m2)


def chamfer_distance(pred_points: np.ndarray, gt_points: np.ndarray) -> ChamferResult:
    """Chamfer distance with pytorch3d's default convention, as the paper reports it.

    Args:
        pred_points: (N, 3) predicted points (m).
        gt_points: (M, 3) ground-truth points (m).

    Returns:
        mean_i min_j |p_i - g_j|^2 + mean_j min_i |g_j - p_i|^2 in m^2, with explicit empty-cloud flags.
    """
    pred_empty, gt_empty = len(pred_points) == 0, len(gt_points) == 0
    if pred_empty and gt_empty:
        return ChamferResult(0.0, True, True)
    if pred_empty or gt_empty:
        return ChamferResult(float("nan"), pred_empty, gt_empty)
    d_pred, _ = cKDTree(gt_points).query(pred_points)
    d_gt, _ = cKDTree(pred_points).query(gt_points)
    return ChamferResult(float(np.mean(d_pred**2) + np.mean(d_gt**2)), False, False)


def occupied_points(grid: np.ndarray, spec: VoxelGridSpec, level: int) -> np.ndarray:
    """Centres (N, 3) in the camera frame (m) of the occupied voxels of a binary grid at `level`."""
    return spec.indices_to_points(np.argwhere(grid), level)


@dataclass(frozen=True)
class LevelMetrics:
    """Accuracy of one octree level of one sample."""

    level: int
    iou: float
    chamfer: ChamferResult
    pred_occupied: int
    gt_occupied: int


def evaluate_pyramid(pred: OccupancyPyramid, gt: OccupancyPyramid, threshold: float = 0.5) -> list[LevelMetrics]:
    """IoU and Chamfer distance for every level the prediction decoded.

    Args:
        pred: predicted probabilities (levels 1..pred.max_level).
        gt: ground truth with at least as many levels, on the same ROI.
        threshold: probability at which a predicted voxel counts as occupied.
    """
    if pred.spec != gt.spec:
        raise ValueError("prediction and ground truth use different voxel grids")
    results = []
    for level in range(1, pred.max_level + 1):
        p, g = pred.binary(level, threshold), gt.binary(level)
        cd = chamfer_distance(occupied_points(p, pred.spec, level), occupied_points(g, gt.spec, level))
        results.append(LevelMetrics(level, smoothed_iou(p, g), cd, int(p.sum()), int(g.sum())))
    return results
