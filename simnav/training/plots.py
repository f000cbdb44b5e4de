"""curves.png of a training run: training loss (smoothed) and validation loss and IoU per level against steps."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from simnav.io import atomic_write_bytes


def _read(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        return []
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def running_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over up to `window` values (same length as `values`)."""
    if len(values) == 0:
        return values
    c = np.cumsum(np.insert(values.astype(np.float64), 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(idx - window, 0)
    return (c[idx] - c[lo]) / (idx - lo)


def plot_training_curves(run_dir: Path | str, name: str = "curves.png") -> Path:
    """Draw `run_dir/curves.png` from train_log.csv and val_log.csv (atomically).

    Left: training loss per step (faint) and its running mean over 50 steps, validation loss (markers).
    Right: validation IoU per level (subset validations as lines, end-of-epoch validations as markers).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    train = _read(run_dir / "train_log.csv")
    val = _read(run_dir / "val_log.csv")
    fig, (ax_loss, ax_iou) = plt.subplots(1, 2, figsize=(11, 4))
    if train:
        steps = np.array([int(r["step"]) for r in train])
        loss = np.array([float(r["loss"]) for r in train])
        ax_loss.plot(steps, loss, color="tab:blue", alpha=0.25, lw=0.8, label="train (per step)")
        ax_loss.plot(steps, running_mean(loss, 50), color="tab:blue", lw=1.8, label="train (mean of 50)")
    for kind, marker in (("subset", "o"), ("epoch", "s")):
        rows = [r for r in val if r["kind"] == kind]
        if not rows:
            continue
        steps = np.array([int(r["step"]) for r in rows])
        ax_loss.plot(steps, [float(r["loss"]) for r in rows], marker=marker, color="tab:red", lw=1 if
                     kind == "subset" else 0, label=f"val loss ({kind})")
        for lv, color in zip(range(1, 5), ("tab:green", "tab:orange", "tab:purple", "tab:brown"), strict=True):
            ax_iou.plot(steps, [float(r[f"iou_l{lv}"]) for r in rows], marker=marker, color=color,
                        lw=1 if kind == "subset" else 0, label=f"level {lv} ({kind})")
    ax_loss.set_xlabel("step")
    ax_loss.set_ylabel("weighted 1 - soft IoU")
    ax_loss.set_title("loss")
    ax_iou.set_xlabel("step")
    ax_iou.set_ylabel("IoU (binarised, per sample)")
    ax_iou.set_title("validation IoU per level")
    for ax in (ax_loss, ax_iou):
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    out = run_dir / name
    atomic_write_bytes(out, buffer.getvalue())
    return out
