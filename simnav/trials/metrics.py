"""Trial metrics: outcome, efficiency (SPL, BARN score), safety (collisions, clearance) and compute."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from simnav.trials.records import StepRecord
from simnav.types import CollisionEvent

# BARN's optimal time assumes the Jackal's top speed.
BARN_REFERENCE_SPEED_MPS = 2.0


def polyline_length(points_xy: np.ndarray) -> float:
    """Length (m) of a polyline given as (N, 2) points."""
    points_xy = np.asarray(points_xy, dtype=float)
    if len(points_xy) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(points_xy, axis=0), axis=1).sum())


def spl(success: bool, shortest_m: float, taken_m: float) -> float:
    """Success weighted by path length (Anderson et al. 2018): S * l / max(p, l)."""
    if not success or shortest_m <= 0:
        return 0.0
    return float(shortest_m / max(taken_m, shortest_m))


def barn_score(success: bool, reference_path_m: float, traversal_time_s: float) -> float:
    """The BARN challenge score of one trial: S * OT / clip(AT, 2 OT, 8 OT), OT = reference length / 2 m/s."""
    if not success:
        return 0.0
    optimal = reference_path_m / BARN_REFERENCE_SPEED_MPS
    return float(optimal / np.clip(traversal_time_s, 2 * optimal, 8 * optimal))


def _stats(values: Sequence[float]) -> dict[str, float | None]:
    if len(values) == 0:
        return {"mean": None, "p95": None, "max": None}
    arr = np.asarray(values, dtype=float)
    return {"mean": float(arr.mean()), "p95": float(np.percentile(arr, 95)), "max": float(arr.max())}


@dataclass(frozen=True)
class TrialSummary:
    """What the runner knows at the end of a trial, beyond the step rows."""

    outcome: str
    message: str
    sim_time_s: float
    wall_time_s: float
    motion_start_s: float | None
    goal_time_s: float | None
    time_in_contact_s: float
    collision_events: tuple[CollisionEvent, ...]
    shortest_path_m: float | None
    reference_path_m: float | None
    path_length_m: float


def trial_metrics(records: Sequence[StepRecord], summary: TrialSummary) -> dict[str, object]:
    """Assemble metrics.json from the tick rows and the runner's summary."""
    success = summary.outcome == "goal"
    time_to_goal = None
    if success and summary.goal_time_s is not None:
        time_to_goal = summary.goal_time_s - (summary.motion_start_s or 0.0)
    perception_ms = [r.perception_ms for r in records]
    macs = [r.macs for r in records]
    levels = Counter(r.level for r in records)
    metrics: dict[str, object] = {
        "outcome": summary.outcome,
        "success": success,
        "message": summary.message,
        "ticks": len(records),
        "sim_time_s": summary.sim_time_s,
        "time_to_goal_s": time_to_goal,
        "path_length_m": summary.path_length_m,
        "shortest_path_m": summary.shortest_path_m,
        "spl": spl(success, summary.shortest_path_m or 0.0, summary.path_length_m),
        "collisions": len(summary.collision_events),
        "collision_events": [{"time_s": e.time_s, "body": e.body_name} for e in summary.collision_events],
        "time_in_contact_s": summary.time_in_contact_s,
        "min_clearance_m": float(min(r.clearance_m for r in records)) if records else None,
        "mean_clearance_m": float(np.mean([r.clearance_m for r in records])) if records else None,
        "perception_ms": _stats(perception_ms),
        "macs_per_tick": float(np.mean(macs)) if macs else 0.0,
        "macs_per_sim_s": float(np.sum(macs) / summary.sim_time_s) if summary.sim_time_s > 0 else 0.0,
        "level_histogram": {str(k): levels[k] for k in sorted(levels)},
        "planner_ms": _stats([r.planner_ms for r in records]),
        "mapping_ms": _stats([r.mapping_ms for r in records]),
        "render_ms": _stats([r.render_ms for r in records]),
        "physics_ms_per_tick": _stats([r.physics_ms for r in records]),
        "latency_s": _stats([r.latency_s for r in records]),
        "wall_time_s": summary.wall_time_s,
        "real_time_factor": summary.sim_time_s / summary.wall_time_s if summary.wall_time_s > 0 else None,
    }
    scored = [r for r in records if not math.isnan(r.perception_iou)]
    if scored:
        # Only with trial.score_perception: the mean over perceived ticks; near recall over the ticks whose truth
        # held a near obstacle.
        near = [r.near_recall for r in scored if not math.isnan(r.near_recall)]
        metrics["perception_iou_mean"] = float(np.mean([r.perception_iou for r in scored]))
        metrics["near_recall_mean"] = float(np.mean(near)) if near else None
        metrics["scored_ticks"] = len(scored)
    if summary.reference_path_m is not None:
        metrics["barn_reference_path_m"] = summary.reference_path_m
        metrics["barn_optimal_time_s"] = summary.reference_path_m / BARN_REFERENCE_SPEED_MPS
        metrics["barn_score"] = barn_score(success, summary.reference_path_m, time_to_goal or 0.0)
    return metrics
