"""Trial figures: the trajectory over the ground-truth map, and compute over time."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from simnav.io import atomic_write_bytes  # noqa: E402
from simnav.trials.records import StepRecord  # noqa: E402
from simnav.types import CollisionEvent, Pose2D  # noqa: E402


def save_figure(fig: plt.Figure, path: Path) -> None:
    """Write a matplotlib figure as PNG atomically and close it."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())


def plot_trajectory(path: Path, records: Sequence[StepRecord], obstacles: np.ndarray,
                    extent: tuple[float, float, float, float], start: Pose2D, goal_xy: tuple[float, float],
                    goal_tolerance_m: float, collisions: Sequence[CollisionEvent], title: str,
                    reference_path_xy: np.ndarray | None = None) -> None:
    """Top-down ground truth with the driven path, collisions, start and goal; saved as PNG."""
    fig, ax = plt.subplots(figsize=(7, 7), dpi=110)
    ax.imshow(obstacles, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=1.4, interpolation="nearest")
    if reference_path_xy is not None and len(reference_path_xy):
        ax.plot(reference_path_xy[:, 0], reference_path_xy[:, 1], "--", color="tab:gray", lw=1, label="reference")
    xy = np.array([[r.x_m, r.y_m] for r in records]) if records else np.zeros((0, 2))
    if len(xy):
        ax.plot(xy[:, 0], xy[:, 1], "-", color="tab:blue", lw=1.8, label="driven")
    times = np.array([r.time_s for r in records])
    for i, event in enumerate(collisions):
        k = int(np.searchsorted(times, event.time_s)) if len(times) else 0
        k = min(k, len(xy) - 1)
        if k >= 0 and len(xy):
            ax.plot(*xy[k], "x", color="red", ms=10, mew=2.5, label="collision" if i == 0 else None)
    ax.plot(start.x_m, start.y_m, "o", color="tab:green", ms=9, label="start")
    ax.add_patch(plt.Circle(goal_xy, goal_tolerance_m, color="tab:orange", fill=False, lw=1.5))
    ax.plot(*goal_xy, "*", color="tab:orange", ms=14, label="goal")
    ax.set_aspect("equal")
    ax.set_xlabel("world x (m)")
    ax.set_ylabel("world y (m)")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def plot_compute(path: Path, records: Sequence[StepRecord], title: str) -> None:
    """Perception ms, MACs and octree level over simulated time; saved as PNG."""
    t = [r.time_s for r in records]
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), dpi=110, sharex=True)
    axes[0].plot(t, [r.perception_ms for r in records], color="tab:blue", lw=1)
    axes[0].set_ylabel("perception (ms)")
    axes[1].plot(t, [r.macs / 1e9 for r in records], color="tab:purple", lw=1)
    axes[1].set_ylabel("MACs (G)")
    axes[2].step(t, [r.level for r in records], where="post", color="tab:green", lw=1.2)
    axes[2].set_ylabel("octree level")
    axes[2].set_yticks([1, 2, 3, 4])
    axes[2].set_xlabel("simulated time (s)")
    axes[0].set_title(title)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)
