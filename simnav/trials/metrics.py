"""Trial metrics: outcome, efficiency (SPL, BARN score), safety (collisions, clearance) and compute.

`TrialMetrics` holds them; its `to_json` is the trial's metrics.json and `from_json` reads one back.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from simnav.io import finite_json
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


@dataclass(frozen=True)
class TickStats:
    """Mean, 95th percentile and maximum of a per-tick figure; None for a trial without ticks."""

    mean: float | None = None
    p95: float | None = None
    max: float | None = None

    @classmethod
    def of(cls, values: Sequence[float]) -> TickStats:
        """The statistics of one value per tick."""
        if len(values) == 0:
            return cls()
        arr = np.asarray(values, dtype=float)
        return cls(mean=float(arr.mean()), p95=float(np.percentile(arr, 95)), max=float(arr.max()))

    def to_json(self) -> dict[str, float | None]:
        """As metrics.json holds it: {"mean", "p95", "max"}."""
        return {"mean": self.mean, "p95": self.p95, "max": self.max}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> TickStats:
        """Read back what `to_json` wrote."""
        return cls(mean=data["mean"], p95=data["p95"], max=data["max"])


@dataclass(frozen=True)
class Collision:
    """One collision of a trial: when it began (simulated s) and the name of the body hit."""

    time_s: float
    body: str


@dataclass(frozen=True)
class PerceptionScores:
    """Means over a trial's scored ticks (only with `trial.score_perception`; simnav.trials.perception_score).

    Attributes:
        iou_mean: mean tick IoU of the decoded level against the true depth's occupancy.
        near_recall_mean: mean near recall over the ticks whose truth held a near obstacle; None if none did.
        ticks: how many ticks were scored (the perceived ones).
    """

    iou_mean: float
    near_recall_mean: float | None
    ticks: int


@dataclass(frozen=True)
class BarnScore:
    """The BARN challenge figures of a world with a reference path.

    Attributes:
        reference_path_m: length of the world's reference path (m).
        optimal_time_s: that length at BARN's reference speed (s).
        score: the trial's BARN score (0 when it failed).
    """

    reference_path_m: float
    optimal_time_s: float
    score: float


@dataclass(frozen=True)
class TrialLabels:
    """What a trial ran: its world, perception backend, early-exit policy and seed (the runner sets them)."""

    world: str
    perception: str
    early_exit: str
    seed: int


@dataclass(frozen=True)
class TrialMetrics:
    """A trial's metrics: outcome, efficiency, safety and compute; `to_json` is metrics.json.

    Times are simulated seconds except `wall_time_s` and the `*_ms` statistics, which are wall time of the
    machine that ran the trial. The optional groups are None where they do not apply, and their keys are then
    absent from metrics.json.

    Attributes:
        outcome: goal, collision, stuck, timeout or error.
        message: the error of an `error` outcome, else empty.
        ticks: control ticks run.
        sim_time_s: simulated time at the end.
        time_to_goal_s: from the first motion to the goal; None unless the goal was reached.
        path_length_m: distance driven.
        shortest_path_m: the shortest collision-free path from start to goal; None where none was computed.
        spl: success weighted by path length.
        collision_events: each collision, in time order.
        time_in_contact_s: simulated time in contact with an obstacle.
        min_clearance_m: least footprint clearance over the ticks (inf in a world without obstacles; None when
            read back from metrics.json, which holds null there).
        mean_clearance_m: mean footprint clearance over the ticks.
        perception_ms: wall time of perception per tick (a skipped tick counts 0).
        macs_per_tick: mean multiply-accumulates of perception per tick.
        macs_per_sim_s: perception MACs per simulated second.
        level_histogram: ticks per octree level decoded (0: perception skipped).
        planner_ms, mapping_ms, render_ms, physics_ms_per_tick: wall time per tick of each part.
        latency_s: the delay of each tick's command (simulated s).
        wall_time_s: wall time of the loop.
        real_time_factor: simulated over wall time; None when no wall time passed.
        scores: the perception scores, with `trial.score_perception`.
        barn: the BARN figures, in worlds with a reference path.
        labels: world, backend, policy and seed, in trials the runner ran.
    """

    outcome: str
    message: str
    ticks: int
    sim_time_s: float
    time_to_goal_s: float | None
    path_length_m: float
    shortest_path_m: float | None
    spl: float
    collision_events: tuple[Collision, ...]
    time_in_contact_s: float
    min_clearance_m: float | None
    mean_clearance_m: float | None
    perception_ms: TickStats
    macs_per_tick: float
    macs_per_sim_s: float
    level_histogram: dict[int, int]
    planner_ms: TickStats
    mapping_ms: TickStats
    render_ms: TickStats
    physics_ms_per_tick: TickStats
    latency_s: TickStats
    wall_time_s: float
    real_time_factor: float | None
    scores: PerceptionScores | None = None
    barn: BarnScore | None = None
    labels: TrialLabels | None = None

    @property
    def success(self) -> bool:
        """Whether the robot reached the goal."""
        return self.outcome == "goal"

    @property
    def collisions(self) -> int:
        """How many collisions the trial had."""
        return len(self.collision_events)

    @property
    def perceived_tick_fraction(self) -> float | None:
        """Share of the control ticks that ran perception (level 0 = a tick the early-exit policy skipped)."""
        if not self.ticks:
            return None
        return 1.0 - self.level_histogram.get(0, 0) / self.ticks

    def to_json(self) -> dict[str, Any]:
        """metrics.json: these figures under their keys, in this order; strict JSON (inf and NaN become null)."""
        data: dict[str, Any] = {
            "outcome": self.outcome,
            "success": self.success,
            "message": self.message,
            "ticks": self.ticks,
            "sim_time_s": self.sim_time_s,
            "time_to_goal_s": self.time_to_goal_s,
            "path_length_m": self.path_length_m,
            "shortest_path_m": self.shortest_path_m,
            "spl": self.spl,
            "collisions": self.collisions,
            "collision_events": [{"time_s": e.time_s, "body": e.body} for e in self.collision_events],
            "time_in_contact_s": self.time_in_contact_s,
            "min_clearance_m": self.min_clearance_m,
            "mean_clearance_m": self.mean_clearance_m,
            "perception_ms": self.perception_ms.to_json(),
            "macs_per_tick": self.macs_per_tick,
            "macs_per_sim_s": self.macs_per_sim_s,
            "level_histogram": {str(k): v for k, v in self.level_histogram.items()},
            "planner_ms": self.planner_ms.to_json(),
            "mapping_ms": self.mapping_ms.to_json(),
            "render_ms": self.render_ms.to_json(),
            "physics_ms_per_tick": self.physics_ms_per_tick.to_json(),
            "latency_s": self.latency_s.to_json(),
            "wall_time_s": self.wall_time_s,
            "real_time_factor": self.real_time_factor,
        }
        if self.scores is not None:
            data.update(perception_iou_mean=self.scores.iou_mean, near_recall_mean=self.scores.near_recall_mean,
                        scored_ticks=self.scores.ticks)
        if self.barn is not None:
            data.update(barn_reference_path_m=self.barn.reference_path_m,
                        barn_optimal_time_s=self.barn.optimal_time_s, barn_score=self.barn.score)
        if self.labels is not None:
            data.update(world=self.labels.world, perception=self.labels.perception,
                        early_exit=self.labels.early_exit, seed=self.labels.seed)
        return finite_json(data)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> TrialMetrics:
        """Read back a metrics.json (e.g. of a sweep's finished trial).

        Trials run before `physics_ms_per_tick` was measured lack it; it reads as empty statistics.

        Raises:
            KeyError: a key every metrics.json has is missing.
        """
        scores = barn = labels = None
        if "perception_iou_mean" in data:
            scores = PerceptionScores(data["perception_iou_mean"], data["near_recall_mean"], data["scored_ticks"])
        if "barn_score" in data:
            barn = BarnScore(data["barn_reference_path_m"], data["barn_optimal_time_s"], data["barn_score"])
        if "world" in data:
            labels = TrialLabels(data["world"], data["perception"], data["early_exit"], data["seed"])
        physics = data.get("physics_ms_per_tick")
        return cls(
            outcome=data["outcome"], message=data["message"], ticks=data["ticks"], sim_time_s=data["sim_time_s"],
            time_to_goal_s=data["time_to_goal_s"], path_length_m=data["path_length_m"],
            shortest_path_m=data["shortest_path_m"], spl=data["spl"],
            collision_events=tuple(Collision(e["time_s"], e["body"]) for e in data["collision_events"]),
            time_in_contact_s=data["time_in_contact_s"], min_clearance_m=data["min_clearance_m"],
            mean_clearance_m=data["mean_clearance_m"], perception_ms=TickStats.from_json(data["perception_ms"]),
            macs_per_tick=data["macs_per_tick"], macs_per_sim_s=data["macs_per_sim_s"],
            level_histogram={int(k): v for k, v in data["level_histogram"].items()},
            planner_ms=TickStats.from_json(data["planner_ms"]), mapping_ms=TickStats.from_json(data["mapping_ms"]),
            render_ms=TickStats.from_json(data["render_ms"]),
            physics_ms_per_tick=TickStats() if physics is None else TickStats.from_json(physics),
            latency_s=TickStats.from_json(data["latency_s"]), wall_time_s=data["wall_time_s"],
            real_time_factor=data["real_time_factor"], scores=scores, barn=barn, labels=labels)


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


def trial_metrics(records: Sequence[StepRecord], summary: TrialSummary) -> TrialMetrics:
    """The trial's metrics from its tick rows and the runner's summary (no labels: the runner adds them)."""
    success = summary.outcome == "goal"
    time_to_goal = None
    if success and summary.goal_time_s is not None:
        time_to_goal = summary.goal_time_s - (summary.motion_start_s or 0.0)
    macs = [r.macs for r in records]
    levels = Counter(r.level for r in records)
    scores = None
    scored = [r for r in records if not math.isnan(r.perception_iou)]
    if scored:
        # Only with trial.score_perception: the mean over perceived ticks; near recall over the ticks whose truth
        # held a near obstacle.
        near = [r.near_recall for r in scored if not math.isnan(r.near_recall)]
        scores = PerceptionScores(iou_mean=float(np.mean([r.perception_iou for r in scored])),
                                  near_recall_mean=float(np.mean(near)) if near else None, ticks=len(scored))
    barn = None
    if summary.reference_path_m is not None:
        barn = BarnScore(reference_path_m=summary.reference_path_m,
                         optimal_time_s=summary.reference_path_m / BARN_REFERENCE_SPEED_MPS,
                         score=barn_score(success, summary.reference_path_m, time_to_goal or 0.0))
    return TrialMetrics(
        outcome=summary.outcome,
        message=summary.message,
        ticks=len(records),
        sim_time_s=summary.sim_time_s,
        time_to_goal_s=time_to_goal,
        path_length_m=summary.path_length_m,
        shortest_path_m=summary.shortest_path_m,
        spl=spl(success, summary.shortest_path_m or 0.0, summary.path_length_m),
        collision_events=tuple(Collision(e.time_s, e.body_name) for e in summary.collision_events),
        time_in_contact_s=summary.time_in_contact_s,
        min_clearance_m=float(min(r.clearance_m for r in records)) if records else None,
        mean_clearance_m=float(np.mean([r.clearance_m for r in records])) if records else None,
        perception_ms=TickStats.of([r.perception_ms for r in records]),
        macs_per_tick=float(np.mean(macs)) if macs else 0.0,
        macs_per_sim_s=float(np.sum(macs) / summary.sim_time_s) if summary.sim_time_s > 0 else 0.0,
        level_histogram={k: levels[k] for k in sorted(levels)},
        planner_ms=TickStats.of([r.planner_ms for r in records]),
        mapping_ms=TickStats.of([r.mapping_ms for r in records]),
        render_ms=TickStats.of([r.render_ms for r in records]),
        physics_ms_per_tick=TickStats.of([r.physics_ms for r in records]),
        latency_s=TickStats.of([r.latency_s for r in records]),
        wall_time_s=summary.wall_time_s,
        real_time_factor=summary.sim_time_s / summary.wall_time_s if summary.wall_time_s > 0 else None,
        scores=scores,
        barn=barn,
    )
