import math

import numpy as np
import pytest

from simnav.perception.metrics import chamfer_distance, evaluate_pyramid, smoothed_iou
from simnav.voxels import OccupancyPyramid, VoxelGridSpec


def test_iou_matches_hand_computation():
    pred = np.zeros((4, 4, 4), dtype=bool)
    gt = np.zeros((4, 4, 4), dtype=bool)
    pred[0, 0, 0] = pred[1, 0, 0] = pred[2, 0, 0] = True
    gt[1, 0, 0] = gt[2, 0, 0] = gt[3, 3, 3] = True
    # intersection 2, union 4 -> (2 + 1) / (4 + 1)
    assert smoothed_iou(pred, gt) == pytest.approx(3 / 5)
    assert smoothed_iou(np.zeros_like(pred), np.zeros_like(gt)) == 1.0
    assert smoothed_iou(np.zeros_like(pred), gt) == pytest.approx(1 / 4)


def test_chamfer_matches_hand_computation():
    pred = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    gt = np.array([[0.0, 0.0, 0.5]])
    # pred -> gt: 0.25 and 1 + 0.25 -> mean 0.75; gt -> pred: 0.25; sum 1.0 m^2
    result = chamfer_distance(pred, gt)
    assert result.value_m2 == pytest.approx(1.0)
    assert result.defined and not result.pred_empty and not result.gt_empty


def test_chamfer_reports_empty_clouds():
    empty = np.zeros((0, 3))
    both = chamfer_distance(empty, empty)
    assert both.value_m2 == 0.0 and both.pred_empty and both.gt_empty
    one = chamfer_distance(empty, np.ones((3, 3)))
    assert math.isnan(one.value_m2) and not one.defined and one.pred_empty and not one.gt_empty


def test_evaluate_pyramid_per_level():
    spec = VoxelGridSpec(n_voxels=16, voxel_size_m=0.5, x_min_m=-4, y_min_m=-4, z_min_m=0)
    gt_grid = np.zeros((16, 16, 16), dtype=bool)
    gt_grid[3, 4, 5] = True
    pred_grid = np.zeros_like(gt_grid)
    pred_grid[3, 4, 6] = True  # one voxel (0.5 m) further along z
    gt = OccupancyPyramid.from_finest(gt_grid, spec)
    pred = OccupancyPyramid(spec, OccupancyPyramid.from_finest(pred_grid, spec).probabilities[:4])
    metrics = evaluate_pyramid(pred, gt)
    assert [m.level for m in metrics] == [1, 2, 3, 4]
    finest = metrics[-1]
    assert finest.iou == pytest.approx(1 / 3)
    assert finest.chamfer.value_m2 == pytest.approx(0.25 + 0.25)
    # coarse levels merge both voxels into one cell: perfect there
    assert metrics[0].iou == 1.0 and metrics[0].chamfer.value_m2 == 0.0
