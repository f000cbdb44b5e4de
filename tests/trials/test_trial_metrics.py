"""TrialMetrics: what metrics.json holds, under its keys and in their order, and reading it back."""

import json
import math
from dataclasses import replace

import pytest

from simnav.trials.metrics import TrialLabels, TrialMetrics, TrialSummary, trial_metrics
from simnav.trials.records import StepRecord
from simnav.types import CollisionEvent

KEYS = ["outcome", "success", "message", "ticks", "sim_time_s", "time_to_goal_s", "path_length_m", "shortest_path_m",
        "spl", "collisions", "collision_events", "time_in_contact_s", "min_clearance_m", "mean_clearance_m",
        "perception_ms", "macs_per_tick", "macs_per_sim_s", "level_histogram", "planner_ms", "mapping_ms",
        "render_ms", "physics_ms_per_tick", "latency_s", "wall_time_s", "real_time_factor"]
SCORED = ["perception_iou_mean", "near_recall_mean", "scored_ticks"]
BARN = ["barn_reference_path_m", "barn_optimal_time_s", "barn_score"]
LABELS = ["world", "perception", "early_exit", "seed"]


def record(tick: int, level: int = 4, clearance_m: float = 1.0, **changes) -> StepRecord:
    row = StepRecord(tick=tick, time_s=0.1 * tick, x_m=0.1 * tick, y_m=0.0, yaw_rad=0.0, cmd_v_mps=0.5,
                     cmd_w_radps=0.0, meas_v_mps=0.5, meas_w_radps=0.0, collisions=0, contact_bodies="",
                     in_contact=False, clearance_m=clearance_m, goal_distance_m=1.0, level=level,
                     perception_ms=10.0 * tick, macs=1000 * level, active_voxels="", mapping_ms=1.0, planner_ms=2.0,
                     render_ms=3.0, physics_ms=4.0, latency_s=0.05, recovery=False)
    return replace(row, **changes)


def summary(outcome: str = "goal", reference_path_m: float | None = None) -> TrialSummary:
    return TrialSummary(outcome=outcome, message="", sim_time_s=2.0, wall_time_s=4.0, motion_start_s=0.2,
                        goal_time_s=1.7 if outcome == "goal" else None, time_in_contact_s=0.0,
                        collision_events=(CollisionEvent(0.9, 7, "post"),), shortest_path_m=1.0,
                        reference_path_m=reference_path_m, path_length_m=1.25)


def test_metrics_json_has_its_keys_in_order_and_the_optional_groups_only_where_they_apply():
    plain = trial_metrics([record(0), record(1, level=0), record(2)], summary())
    data = plain.to_json()
    assert list(data) == KEYS
    assert data["success"] and data["collisions"] == 1
    assert data["collision_events"] == [{"time_s": 0.9, "body": "post"}]
    assert data["level_histogram"] == {"0": 1, "4": 2}
    assert data["time_to_goal_s"] == pytest.approx(1.5) and data["spl"] == pytest.approx(0.8)
    assert data["perception_ms"] == {"mean": 10.0, "p95": pytest.approx(19.0), "max": 20.0}
    assert plain.perceived_tick_fraction == pytest.approx(2 / 3)

    scored = [record(0, perception_iou=0.5, near_recall=math.nan), record(1, perception_iou=0.7, near_recall=0.5)]
    labels = TrialLabels(world="w", perception="oracle", early_exit="paper", seed=3)
    full = replace(trial_metrics(scored, summary("collision", reference_path_m=4.0)), labels=labels)
    data = full.to_json()
    assert list(data) == KEYS + SCORED + BARN + LABELS
    assert data["perception_iou_mean"] == pytest.approx(0.6) and data["near_recall_mean"] == 0.5
    assert data["scored_ticks"] == 2 and data["barn_score"] == 0.0 and data["barn_optimal_time_s"] == 2.0
    assert data["seed"] == 3 and not data["success"] and data["time_to_goal_s"] is None


def test_non_finite_figures_are_strict_json_null_and_read_back_as_none():
    # No obstacle anywhere: the clearance is infinite, which strict JSON cannot hold.
    metrics = trial_metrics([record(0, clearance_m=math.inf)], summary())
    assert metrics.min_clearance_m == math.inf
    text = json.dumps(metrics.to_json(), allow_nan=False)
    back = TrialMetrics.from_json(json.loads(text))
    assert back.min_clearance_m is None and back.mean_clearance_m is None


def test_from_json_reads_back_what_to_json_wrote():
    labels = TrialLabels(world="w", perception="sgbm", early_exit="motion", seed=1)
    scored = [record(0, perception_iou=0.5, near_recall=0.25)]
    for metrics in (trial_metrics([record(0), record(1)], summary()),
                    replace(trial_metrics(scored, summary(reference_path_m=3.0)), labels=labels)):
        data = json.loads(json.dumps(metrics.to_json()))
        back = TrialMetrics.from_json(data)
        assert back == metrics and back.to_json() == data


def test_metrics_of_trials_run_before_physics_was_timed_still_read():
    data = trial_metrics([record(0)], summary()).to_json()
    del data["physics_ms_per_tick"]
    assert TrialMetrics.from_json(data).physics_ms_per_tick.mean is None
