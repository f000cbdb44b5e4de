"""Sweep summaries: the per-configuration table, and summary.csv's columns and empty cells."""

import csv

import numpy as np

from simnav.experiments.rows import COLUMNS, TrialRow
from simnav.experiments.summary import _label_ranks, summary_markdown, write_summary


def _row(config_id: str, **scores) -> TrialRow:
    return TrialRow(config_id=config_id, world="w", seed=0, outcome="goal", success=True, collisions=0,
                    time_to_goal_s=10.0, spl=0.9, path_length_m=5.0, min_clearance_m=0.2, perception_ms_mean=20.0,
                    perceived_tick_fraction=1.0, macs_per_sim_s=0.0, real_time_factor=1.0, **scores)


def test_sweep_tables_show_the_scores_only_when_trials_were_scored():
    scored = summary_markdown([_row("a", perception_iou_mean=0.4, near_recall_mean=0.75),
                               _row("a", perception_iou_mean=0.2, near_recall_mean=0.25)], "s")
    header, _, row = scored.splitlines()[4:7]
    assert header.endswith("| tick IoU | near recall |")
    assert row.split("|")[-3:-1] == [" 0.30 [0.10, 0.50] ", " 0.50 [0.01, 0.99] "]
    plain = summary_markdown([_row("a")], "s")
    assert "near recall" not in plain


def test_summary_csv_keeps_its_columns_and_leaves_missing_figures_empty(tmp_path):
    write_summary([_row("a"), TrialRow.failed("b", "w", 1, "RuntimeError: boom")], tmp_path, "s")
    with open(tmp_path / "summary.csv", newline="") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    assert tuple(reader.fieldnames) == COLUMNS == (
        "config_id", "world", "seed", "outcome", "success", "collisions", "time_to_goal_s", "spl", "barn_score",
        "path_length_m", "min_clearance_m", "perception_ms_mean", "perceived_tick_fraction", "macs_per_sim_s",
        "real_time_factor", "perception_iou_mean", "near_recall_mean", "message")
    assert rows[0]["success"] == "True" and rows[0]["barn_score"] == "" and rows[0]["spl"] == "0.9"
    assert rows[1]["outcome"] == "failed" and rows[1]["success"] == "" and rows[1]["message"] == "RuntimeError: boom"
    assert "b / w / seed 1: RuntimeError: boom" in (tmp_path / "summary.md").read_text()


def test_labels_of_points_whose_labels_would_overlap_are_stacked_and_others_stay_beside_their_point():
    # Two policies at the same success 0.2 apart in compute, their labels 0.5 wide: the second goes one row up; a
    # third far to the left keeps the first row, and a fourth above the first pair's labels needs no row of its own.
    x = np.array([3.5, 3.3, 1.5, 3.4])
    y = np.array([1.0, 1.0, 1.0, 1.3])
    assert _label_ranks(x, y, widths=np.full(4, 0.5), row_height=0.05) == [0, 1, 0, 0]
