"""Sweep summaries: summary.csv (a row per trial), summary.md (per configuration, with 95% intervals), a plot."""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from simnav.experiments.rows import COLUMNS, TrialRow  # noqa: E402
from simnav.io import atomic_write_bytes  # noqa: E402
from simnav.trials.plots import save_figure  # noqa: E402

#: (mean, low, high) of a 95% interval.
Interval = tuple[float, float, float]


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval of a success rate (sound for small n and rates near 0 or 1)."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_interval(values: Sequence[float | None], z: float = 1.96) -> Interval:
    """Mean and a normal-approximation 95% interval of the mean, None and NaN values left out; NaN where undefined."""
    arr = np.asarray([v for v in values if v is not None and not math.isnan(v)], dtype=float)
    if len(arr) == 0:
        return (math.nan, math.nan, math.nan)
    mean = float(arr.mean())
    if len(arr) < 2:
        return (mean, math.nan, math.nan)
    half = z * float(arr.std(ddof=1)) / math.sqrt(len(arr))
    # A count or a rate cannot be negative; do not let the normal approximation say otherwise.
    low = max(mean - half, 0.0) if arr.min() >= 0 else mean - half
    return (mean, low, mean + half)


def _float(value: float | None) -> float:
    """A row's value as a float; NaN when it is missing (None)."""
    return math.nan if value is None else float(value)


def _fmt(mean: float, lo: float, hi: float, digits: int = 2) -> str:
    if math.isnan(mean):
        return "-"
    if math.isnan(lo):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


@dataclass(frozen=True)
class ConfigSummary:
    """One configuration of a sweep over its worlds and seeds: rates, and means with 95% intervals.

    Intervals are (mean, low, high), NaN where undefined; rates and means leave the failed trials out.
    """

    config_id: str
    trials: int
    failed: int
    success: float
    success_ci: tuple[float, float]
    collisions: Interval
    collision_rate: float
    timeout_rate: float
    barn_score: Interval
    spl: Interval
    time_to_goal_s: Interval
    perception_ms: Interval
    perceived_ticks: Interval
    gmacs_per_sim_s: Interval
    perception_iou: Interval
    near_recall: Interval


def _rate(ran: Sequence[TrialRow], outcomes: tuple[str, ...]) -> float:
    return sum(1 for r in ran if r.outcome in outcomes) / len(ran) if ran else math.nan


def per_config(rows: Sequence[TrialRow]) -> list[ConfigSummary]:
    """Aggregate trial rows by configuration, in the order the configurations first appear."""
    out = []
    for cid in dict.fromkeys(r.config_id for r in rows):
        group = [r for r in rows if r.config_id == cid]
        ran = [r for r in group if r.outcome != "failed"]
        successes = sum(1 for r in ran if r.success)
        out.append(ConfigSummary(
            config_id=cid, trials=len(group), failed=len(group) - len(ran),
            success=(successes / len(ran)) if ran else math.nan,
            success_ci=wilson_interval(successes, len(ran)),
            collisions=mean_interval([float(r.collisions) for r in ran]),
            collision_rate=_rate(ran, ("collision",)),
            timeout_rate=_rate(ran, ("timeout", "stuck")),
            barn_score=mean_interval([r.barn_score for r in ran if r.barn_score is not None]),
            spl=mean_interval([float(r.spl) for r in ran]),
            time_to_goal_s=mean_interval([r.time_to_goal_s for r in ran if r.success]),
            perception_ms=mean_interval([r.perception_ms_mean for r in ran]),
            perceived_ticks=mean_interval([_float(r.perceived_tick_fraction) for r in ran]),
            gmacs_per_sim_s=mean_interval([float(r.macs_per_sim_s) / 1e9 for r in ran]),
            perception_iou=mean_interval([_float(r.perception_iou_mean) for r in ran]),
            near_recall=mean_interval([_float(r.near_recall_mean) for r in ran]),
        ))
    return out


def summary_markdown(rows: Sequence[TrialRow], name: str) -> str:
    """The per-configuration table (means with 95% intervals over worlds and seeds).

    Trials run with `trial.score_perception` add two columns: tick IoU and near recall (per trial means over its
    perceived ticks, then the mean over trials).
    """
    configs = per_config(rows)
    scored = any(not math.isnan(c.perception_iou[0]) for c in configs)
    lines = [f"# Sweep {name}", "",
             "Per configuration, over its worlds and seeds; [95% interval] (Wilson for rates, normal for means). "
             "Perception ms: mean per control tick, a tick the early-exit policy skipped counting 0; perceived "
             "ticks: the share of ticks that ran perception."
             + (" Tick IoU: the decoded level against the true depth's occupancy; near recall: the share of true "
                "obstacle columns within trial.score_range_m the costmap was told of (simnav.trials.perception_score)."
                if scored else ""), "",
             "| config | trials | success | collisions / trial | collision rate | timeout+stuck rate | BARN score "
             "| SPL | time to goal (s) | perception ms | perceived ticks | GMAC / sim s |"
             + (" tick IoU | near recall |" if scored else ""),
             "|---|---|---|---|---|---|---|---|---|---|---|---|" + ("---|---|" if scored else "")]
    for c in configs:
        lo, hi = c.success_ci
        failed = f" ({c.failed} failed)" if c.failed else ""
        lines.append(f"| {c.config_id} | {c.trials}{failed} | {_fmt(c.success, lo, hi)} "
                     f"| {_fmt(*c.collisions)} | {c.collision_rate:.2f} | {c.timeout_rate:.2f} "
                     f"| {_fmt(*c.barn_score, digits=3)} | {_fmt(*c.spl)} "
                     f"| {_fmt(*c.time_to_goal_s, digits=1)} "
                     f"| {_fmt(*c.perception_ms, digits=1)} | {_fmt(*c.perceived_ticks)} "
                     f"| {_fmt(*c.gmacs_per_sim_s)} |"
                     + (f" {_fmt(*c.perception_iou)} | {_fmt(*c.near_recall)} |" if scored else ""))
    failures = [r for r in rows if r.outcome == "failed"]
    if failures:
        lines += ["", "Failed trials:", ""] + [f"- {r.config_id} / {r.world} / seed {r.seed}: {r.message}"
                                               for r in failures]
    return "\n".join(lines) + "\n"


def plot_compute_vs_safety(rows: Sequence[TrialRow], path: Path) -> None:
    """Success and collisions against perception compute, one point per configuration, Pareto front marked."""
    configs = per_config(rows)
    x = np.array([c.gmacs_per_sim_s[0] for c in configs])
    x_err = _error_bars(x, [c.gmacs_per_sim_s[1:] for c in configs])
    success = np.array([c.success for c in configs])
    collisions = np.array([c.collisions[0] for c in configs])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), dpi=110)
    for ax, y, bounds, label, better_high in (
            (axes[0], success, [c.success_ci for c in configs], "success rate", True),
            (axes[1], collisions, [c.collisions[1:] for c in configs], "collisions per trial", False)):
        ax.errorbar(x, y, xerr=x_err, yerr=_error_bars(y, bounds), fmt="o", color="tab:blue", ecolor="0.6",
                    elinewidth=1, capsize=2, label="mean, 95% interval")
        if better_high:
            ax.set_ylim(-0.05, 1.05)
        # Labels that would overlap get stacked instead of printed over each other, judged on the drawn axes: a
        # label is about 0.6 em a character wide, a row LABEL_ROW_PT high.
        box = ax.get_window_extent()
        data_per_pt_x = np.ptp(ax.get_xlim()) / box.width * fig.dpi / 72
        data_per_pt_y = np.ptp(ax.get_ylim()) / box.height * fig.dpi / 72
        widths = np.array([(LABEL_OFFSET_PT + 0.6 * LABEL_FONT_PT * len(c.config_id)) * data_per_pt_x
                           for c in configs])
        ranks = _label_ranks(x, y, widths, LABEL_ROW_PT * data_per_pt_y)
        for (xi, yi, c), rank in zip(zip(x, y, configs, strict=True), ranks, strict=True):
            ax.annotate(c.config_id, (xi, yi), fontsize=LABEL_FONT_PT,
                        xytext=(LABEL_OFFSET_PT, LABEL_OFFSET_PT + LABEL_ROW_PT * rank), textcoords="offset points")
        front = pareto_front(x, y if better_high else -y)
        order = front[np.argsort(x[front])]
        ax.plot(x[order], y[order], "-o", color="tab:red", lw=1, ms=4, label="Pareto front", zorder=3)
        ax.set_xlabel("perception GMAC per simulated second")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def _error_bars(values: np.ndarray, bounds: Sequence[Sequence[float]]) -> np.ndarray:
    """(2, N) distances from each value down to and up to its interval (0 where the interval is undefined)."""
    lo = np.array([b[0] for b in bounds], dtype=float)
    hi = np.array([b[1] for b in bounds], dtype=float)
    return np.nan_to_num(np.vstack([values - lo, hi - values]).clip(min=0.0))


#: Point labels: font size, offset from the point and the height of a row of stacked labels (pt).
LABEL_FONT_PT = 7
LABEL_OFFSET_PT = 4
LABEL_ROW_PT = 9


def _label_ranks(x: np.ndarray, y: np.ndarray, widths: np.ndarray, row_height: float) -> list[int]:
    """For each point, the row above it where its label overlaps no earlier point's label.

    Args:
        x: (N,) the points' x (data units); each label starts at its point and runs right.
        y: (N,) the points' y (data units).
        widths: (N,) each label's width (data units of x).
        row_height: the height of a label row (data units of y).
    """
    ranks: list[int] = []
    for i in range(len(x)):
        overlapping = [j for j in range(i) if x[j] < x[i] + widths[i] and x[i] < x[j] + widths[j]]
        rank = 0
        # Rows are whole multiples of row_height: two labels clash when their rows' bottoms are under a row apart.
        while any(abs(y[j] + ranks[j] * row_height - (y[i] + rank * row_height)) < 0.999 * row_height
                  for j in overlapping):
            rank += 1
        ranks.append(rank)
    return ranks


def pareto_front(cost: np.ndarray, benefit: np.ndarray) -> np.ndarray:
    """Indices of points no other point beats (lower or equal cost and higher or equal benefit, one strictly)."""
    keep = []
    for i in range(len(cost)):
        if np.isnan(cost[i]) or np.isnan(benefit[i]):
            continue
        dominated = np.any((cost <= cost[i]) & (benefit >= benefit[i]) & ((cost < cost[i]) | (benefit > benefit[i])))
        if not dominated:
            keep.append(i)
    return np.array(keep, dtype=int)


def write_summary(rows: Sequence[TrialRow], out_dir: Path, name: str) -> None:
    """Write summary.csv, summary.md and compute_vs_safety.png into `out_dir` (each atomically).

    summary.csv has a row per trial in the columns of TrialRow; a None figure is an empty cell.
    """
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS)
    writer.writeheader()
    for row in rows:
        writer.writerow(dataclasses.asdict(row))
    atomic_write_bytes(out_dir / "summary.csv", buffer.getvalue().encode())
    atomic_write_bytes(out_dir / "summary.md", summary_markdown(rows, name).encode())
    if rows:
        plot_compute_vs_safety(rows, out_dir / "compute_vs_safety.png")
