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


def _level_weights(run_dir: Path) -> tuple[float, ...]:
    """The run's occupancy loss weights per level (training.yaml), or the paper's."""
    from simnav.config import read_yaml_mapping
    from simnav.training.config import PAPER_LEVEL_WEIGHTS

    path = run_dir / "training.yaml"
    weights = read_yaml_mapping(path).get("level_weights") if path.is_file() else None
    return tuple(float(w) for w in weights) if weights else PAPER_LEVEL_WEIGHTS


def occupancy_loss(rows: list[dict[str, str]], weights: tuple[float, ...]) -> np.ndarray:
    """Per row, the weighted occupancy loss sum_l w_l (1 - IoU_l), the part comparable with the validation loss."""
    return np.array([sum(w * float(r[f"loss_l{lv}"]) for lv, w in enumerate(weights, start=1)
                         if r.get(f"loss_l{lv}")) for r in rows])


def plot_training_curves(run_dir: Path | str, name: str = "curves.png") -> Path:
    """Draw `run_dir/curves.png` from train_log.csv and val_log.csv (atomically).

    Left: training occupancy loss per step (faint) and its running mean over 50 steps, validation loss
    (markers), and the auxiliary plane loss of the run on a right-hand axis when it used one.
    Right: validation IoU per level (subset validations as lines, end-of-epoch validations as markers).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    train = _read(run_dir / "train_log.csv")
    val = _read(run_dir / "val_log.csv")
    fig, (ax_loss, ax_iou) = plt.subplots(1, 2, figsize=(11, 4))
    ax_plane = None
    if train:
        steps = np.array([int(r["step"]) for r in train])
        loss = occupancy_loss(train, _level_weights(run_dir))
        ax_loss.plot(steps, loss, color="tab:blue", alpha=0.25, lw=0.8, label="train (per step)")
        ax_loss.plot(steps, running_mean(loss, 50), color="tab:blue", lw=1.8, label="train (mean of 50)")
        planes = [(int(r["step"]), float(r["plane_loss"])) for r in train if r.get("plane_loss")]
        if planes:
            ax_plane = ax_loss.twinx()
            ps, pv = np.array(planes).T
            ax_plane.plot(ps, running_mean(pv, 50), color="tab:gray", lw=1.2, label="plane loss (mean of 50)")
            ax_plane.set_ylabel("cost-volume plane loss (nats)")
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
    ax_loss.set_ylabel("occupancy loss: weighted 1 - soft IoU")
    ax_loss.set_title("loss")
    ax_iou.set_xlabel("step")
    ax_iou.set_ylabel("IoU (binarised, per sample)")
    ax_iou.set_title("validation IoU per level")
    # One legend per panel; the loss panel's includes the plane-loss line of its twin axis.
    for ax, twin in ((ax_loss, ax_plane), (ax_iou, None)):
        ax.grid(alpha=0.3)
        handles, labels = ax.get_legend_handles_labels()
        if twin is not None:
            twin_handles, twin_labels = twin.get_legend_handles_labels()
            handles, labels = handles + twin_handles, labels + twin_labels
        if handles:
            ax.legend(handles, labels, fontsize=7)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    out = run_dir / name
    atomic_write_bytes(out, buffer.getvalue())
    return out
