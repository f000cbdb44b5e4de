"""How well a backend's occupancy matched the truth on the frames of a closed-loop trial (`trial.score_perception`).

Two numbers per perceived tick, both against the visible occupancy of the frame (the true depth of the left eye,
voxelised on the same ROI: what the oracle backend reports):

- `perception_iou`: the IoU of the decoded level, as `simnav eval` scores a dataset frame;
- `near_recall`: of the obstacle columns near the robot in the truth (camera-grid columns (ix, iz) of the
  decoded level holding a voxel in the costmap's height band whose centre lies within `score_range_m` of the
  camera, measured in the camera's x-z plane), the share the prediction also marks as an obstacle, in the same
  column or one within `score_tolerance_m`. A miss there is what ends a trial in a collision, so this is a
  recall; phantoms (which block the way instead) show in the IoU.

The truth costs one back-projection per tick (about as much as the oracle backend); it runs outside the timed
agent call, so it changes neither the measured latency nor the outcome.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import binary_dilation

from simnav.config import CostmapConfig, TrialConfig
from simnav.mapping.observation import in_band_voxels
from simnav.perception.metrics import smoothed_iou
from simnav.sim.occupancy import visible_occupancy
from simnav.types import StereoFrame
from simnav.voxels import OccupancyPyramid


@dataclass(frozen=True)
class PerceptionScore:
    """One tick's perception against the truth.

    Attributes:
        iou: IoU of the decoded level against the visible occupancy.
        near_recall: share of the truth's near obstacle columns the prediction marked; NaN when there were none.
        near_truth_columns: how many near obstacle columns the truth had.
    """

    iou: float
    near_recall: float
    near_truth_columns: int


def band_columns(pyramid: OccupancyPyramid, level: int, world_T_cam: np.ndarray, costmap: CostmapConfig,
                 threshold: float) -> np.ndarray:
    """Camera-grid columns of `level` that hold an occupied voxel in the costmap's obstacle height band.

    Args:
        pyramid: camera-frame occupancy probabilities.
        level: the pyramid level (1 = 8^3).
        world_T_cam: (4, 4) pose of the left optical frame in the world (its z is up: heights are world z).
        costmap: the obstacle band (obstacle_min_height_m .. obstacle_max_height_m).
        threshold: probability at which a voxel counts as occupied.

    Returns:
        (n, n) bool indexed [ix, iz], n = the level's voxels per axis.
    """
    band = (costmap.obstacle_min_height_m, costmap.obstacle_max_height_m)
    indices, _ = in_band_voxels(pyramid, level, world_T_cam, band, threshold)
    n = pyramid.spec.level_size(level)
    columns = np.zeros((n, n), dtype=bool)
    columns[indices[:, 0], indices[:, 2]] = True
    return columns


def column_ranges(pyramid: OccupancyPyramid, level: int) -> np.ndarray:
    """Distance from the camera to each column centre of `level` in the camera's x-z plane (m), (n, n) [ix, iz].

    For the level camera of the default mount that plane is parallel to the ground, so this is the ground range.
    """
    spec = pyramid.spec
    n = pyramid.spec.level_size(level)
    size = spec.level_voxel_size_m(level)
    x = spec.min_m[0] + (np.arange(n) + 0.5) * size
    z = spec.min_m[2] + (np.arange(n) + 0.5) * size
    return np.hypot(x[:, None], z[None, :])


def score_perception(perceived: OccupancyPyramid, level: int, frame: StereoFrame, costmap: CostmapConfig,
                     trial: TrialConfig) -> PerceptionScore:
    """Score one tick's decoded level against the frame's visible occupancy.

    Args:
        perceived: the backend's occupancy this tick (levels 1..at least `level`).
        level: the level the costmap was fed (the finest decoded).
        frame: the tick's frame (its true depth gives the truth).
        costmap: occupancy threshold and obstacle band, as the costmap used them.
        trial: score_range_m and score_tolerance_m.

    Returns:
        The tick's score.
    """
    truth = visible_occupancy(frame, perceived.spec)
    threshold = costmap.occupancy_threshold
    iou = smoothed_iou(perceived.binary(level, threshold), truth.binary(level))
    near = band_columns(truth, level, frame.world_T_cam, costmap, 0.5) & \
        (column_ranges(truth, level) <= trial.score_range_m)
    found = band_columns(perceived, level, frame.world_T_cam, costmap, threshold)
    reach = math.floor(trial.score_tolerance_m / perceived.spec.level_voxel_size_m(level) + 1e-9)
    if reach > 0:
        found = binary_dilation(found, np.ones((2 * reach + 1, 2 * reach + 1), dtype=bool))
    count = int(near.sum())
    recall = float((near & found).sum() / count) if count else math.nan
    return PerceptionScore(iou=iou, near_recall=recall, near_truth_columns=count)
