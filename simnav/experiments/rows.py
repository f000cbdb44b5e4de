"""One summary row per sweep trial: the columns of summary.csv, from a trial's metrics or its failure."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from simnav.trials.metrics import TrialMetrics


@dataclass(frozen=True)
class TrialRow:
    """A trial of a sweep as summary.csv lists it (fields in column order).

    A `failed` trial (it raised before it could finish) has only its identity and message; the figures are None,
    and summary.csv leaves them empty.

    Attributes:
        config_id, world, seed: which trial.
        outcome: the trial's outcome, or `failed`.
        perception_ms_mean: mean perception wall time per tick (ms).
        perceived_tick_fraction: share of ticks that ran perception.
        The others: as in the trial's metrics (simnav.trials.metrics.TrialMetrics); barn_score, perception_iou_mean
        and near_recall_mean are None where the trial had no such figure.
    """

    config_id: str
    world: str
    seed: int
    outcome: str
    success: bool | None = None
    collisions: int | None = None
    time_to_goal_s: float | None = None
    spl: float | None = None
    barn_score: float | None = None
    path_length_m: float | None = None
    min_clearance_m: float | None = None
    perception_ms_mean: float | None = None
    perceived_tick_fraction: float | None = None
    macs_per_sim_s: float | None = None
    real_time_factor: float | None = None
    perception_iou_mean: float | None = None
    near_recall_mean: float | None = None
    message: str = ""

    @classmethod
    def from_metrics(cls, config_id: str, world: str, seed: int, metrics: TrialMetrics) -> TrialRow:
        """The row of a trial that ran (whatever its outcome)."""
        scores = metrics.scores
        return cls(config_id=config_id, world=world, seed=seed, outcome=metrics.outcome, success=metrics.success,
                   collisions=metrics.collisions, time_to_goal_s=metrics.time_to_goal_s, spl=metrics.spl,
                   barn_score=metrics.barn.score if metrics.barn is not None else None,
                   path_length_m=metrics.path_length_m, min_clearance_m=metrics.min_clearance_m,
                   perception_ms_mean=metrics.perception_ms.mean,
                   perceived_tick_fraction=metrics.perceived_tick_fraction, macs_per_sim_s=metrics.macs_per_sim_s,
                   real_time_factor=metrics.real_time_factor,
                   perception_iou_mean=scores.iou_mean if scores is not None else None,
                   near_recall_mean=scores.near_recall_mean if scores is not None else None, message=metrics.message)

    @classmethod
    def failed(cls, config_id: str, world: str, seed: int, message: str) -> TrialRow:
        """The row of a trial that raised instead of finishing."""
        return cls(config_id=config_id, world=world, seed=seed, outcome="failed", message=message)

    @property
    def key(self) -> tuple[str, str, int]:
        """(config id, world, seed): which trial of the sweep this is."""
        return (self.config_id, self.world, self.seed)


#: summary.csv's header.
COLUMNS = tuple(f.name for f in dataclasses.fields(TrialRow))
