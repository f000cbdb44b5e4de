"""Scoring a tick's perception against the truth: what `trial.score_perception` logs."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from trial_worlds import wall_world

from simnav.perception.oracle import OraclePerceiver
from simnav.trials.perception_score import score_perception
from simnav.trials.runner import run_trial
from simnav.voxels import OccupancyPyramid


@pytest.fixture
def wall_frame(fast_config):
    from simnav.sim.scene import open_scene

    cfg = fast_config()
    with open_scene(wall_world(wall_x_m=1.5), cfg) as scene:
        frame = scene.render()
    return cfg, frame


def test_the_truth_scores_perfectly_and_nothing_finds_no_near_obstacle(wall_frame):
    cfg, frame = wall_frame
    truth, _ = OraclePerceiver(cfg.occupancy.grid()).infer(frame)
    perfect = score_perception(truth, 4, frame, cfg.costmap, cfg.trial)
    assert perfect.iou == 1.0 and perfect.near_recall == 1.0 and perfect.near_truth_columns > 5
    empty = OccupancyPyramid.from_finest(np.zeros_like(truth.probabilities[-1]), truth.spec)
    blind = score_perception(empty, 4, frame, cfg.costmap, cfg.trial)
    assert blind.near_recall == 0.0 and blind.iou < 0.1
    # a wall 1.5 m ahead is out of reach when only obstacles within 1 m count
    short = score_perception(empty, 4, frame, cfg.costmap, replace(cfg.trial, score_range_m=1.0))
    assert short.near_truth_columns == 0 and math.isnan(short.near_recall)


def test_a_prediction_one_voxel_off_is_found_within_the_tolerance(wall_frame):
    cfg, frame = wall_frame
    truth, _ = OraclePerceiver(cfg.occupancy.grid()).infer(frame)
    # the wall moved one finest voxel (0.2 m in these test configs) further away along the optical axis
    shifted = OccupancyPyramid.from_finest(np.roll(truth.probabilities[-1], 1, axis=2), truth.spec)
    exact = score_perception(shifted, 4, frame, cfg.costmap, replace(cfg.trial, score_tolerance_m=0.0))
    tolerant = score_perception(shifted, 4, frame, cfg.costmap, replace(cfg.trial, score_tolerance_m=0.2))
    assert exact.near_recall < 0.5 and tolerant.near_recall == 1.0
    assert exact.iou == tolerant.iou < 1.0


def test_a_scored_trial_logs_each_tick_and_its_means(tmp_path, fast_config):
    cfg = fast_config("perception.backend=sgbm", "trial.latency=none", "trial.timeout_s=2",
                      "trial.score_perception=true")
    m = run_trial(wall_world(wall_x_m=1.5, timeout_s=2.0), cfg, tmp_path / "scored").metrics
    assert m.scores.ticks == m.ticks
    assert 0.0 < m.scores.iou_mean < 1.0 and 0.0 < m.scores.near_recall_mean <= 1.0
    assert json.loads((tmp_path / "scored" / "metrics.json").read_text())["scored_ticks"] == m.ticks
    plain = run_trial(wall_world(wall_x_m=1.5, timeout_s=2.0), replace(cfg, trial=replace(cfg.trial,
                      score_perception=False)), tmp_path / "plain").metrics
    assert plain.scores is None
    assert "perception_iou_mean" not in json.loads((tmp_path / "plain" / "metrics.json").read_text())
    # scoring runs outside the timed agent call: same commands, same path
    assert plain.path_length_m == pytest.approx(m.path_length_m, abs=1e-9)
