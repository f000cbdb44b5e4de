"""TrainingConfig: the optimisation, data loading, validation and checkpointing settings of `simnav train`.

It is its own top-level config (not a section of SimnavConfig, which describes closed-loop runs): presets live in
`configs/training/NAME.yaml` and load through the same strict loader (`--config YAML`, `--set key=value`).
The network itself comes from a model preset (configs/models/), chosen with `simnav train --model`.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass
from pathlib import Path

from simnav.config import deep_merge, load_config, parse_override, read_yaml_mapping, replace, spec
from simnav.resources import preset_path

#: Loss weight per octree level, coarse (8^3) to fine (64^3): the paper's weighted IoU loss (docs/references.md).
PAPER_LEVEL_WEIGHTS = (0.30, 0.27, 0.23, 0.20)


@dataclass(frozen=True)
class TrainingConfig:
    """How to train StereoVoxelNet on a simnav (or DrivingStereo-like) dataset.

    The defaults follow the public training script: Adam with lr 1e-3 and a constant rate, the weighted soft-IoU
    loss over the four levels, the sparse decoder trained with ground-truth masks (teacher forcing).
    Steps count optimizer updates; a step sees `batch_size` samples.
    """

    seed: int = spec(1, ge=0, doc="seed of the initial weights, the shuffling and the loader workers")
    epochs: int = spec(10, ge=1, le=100000, doc="passes over the train split")
    max_steps: int = spec(0, ge=0, doc="stop after this many optimizer steps in total (0 = no limit)")
    batch_size: int = spec(4, ge=1, le=1024, doc="samples per optimizer step")
    lr: float = spec(1e-3, gt=0.0, le=1.0, doc="Adam learning rate")
    beta1: float = spec(0.9, ge=0.0, lt=1.0, doc="Adam beta1")
    beta2: float = spec(0.999, ge=0.0, lt=1.0, doc="Adam beta2")
    weight_decay: float = spec(0.0, ge=0.0, le=1.0, doc="Adam L2 weight decay")
    schedule: str = spec("constant", choices=("constant", "step", "cosine"),
                         doc="lr schedule over steps: constant (upstream), step (x lr_gamma at lr_milestones), "
                             "cosine (to lr_min_factor*lr at the last step)")
    lr_milestones: tuple[int, ...] = spec((), doc="schedule=step: steps at which the lr is multiplied by lr_gamma")
    lr_gamma: float = spec(0.5, gt=0.0, le=1.0, doc="schedule=step: lr factor at each milestone")
    lr_min_factor: float = spec(0.05, ge=0.0, le=1.0, doc="schedule=cosine: final lr / lr")
    warmup_steps: int = spec(0, ge=0, doc="linear lr warm-up over this many first steps")
    grad_clip_norm: float = spec(0.0, ge=0.0, doc="clip the gradient norm to this (0 = off)")
    level_weights: tuple[float, float, float, float] = spec(PAPER_LEVEL_WEIGHTS,
                                                            doc="loss weight per level, coarse to fine")
    iou_reduction: str = spec("batch", choices=("batch", "sample"),
                              doc="soft IoU per level summed over the whole batch (batch, the paper's) or computed "
                                  "per sample and averaged (sample: a frame with few obstacles counts fully)")
    band_weight: float = spec(1.0, ge=1.0, le=100.0,
                              doc="loss weight of the voxel rows in the costmap's height band (band_y_min_m .. "
                                  "band_y_max_m), 1 for the rest")
    band_y_min_m: float = spec(-0.15, doc="top of the height band in camera y (m, y down): the default costmap "
                                          "band 0.05-0.45 m above the ground under the default 0.30 m camera")
    band_y_max_m: float = spec(0.25, doc="bottom of the height band in camera y (m)")
    near_weight: float = spec(1.0, ge=1.0, le=100.0,
                              doc="loss weight of the voxel slabs nearer than near_z_max_m (times band_weight in the "
                                  "band), 1 for the rest: where an imagined obstacle closes a doorway")
    near_z_max_m: float = spec(2.0, gt=0.0, doc="far end of the near range in camera z (m)")
    plane_loss_weight: float = spec(0.0, ge=0.0, le=100.0,
                                    doc="weight of the auxiliary cost-volume loss (cross-entropy of the planes "
                                        "against the stored disparity; the lifted architecture: of its "
                                        "quarter-resolution matching volume; 0 = off, the paper's recipe)")
    decoder: str = spec("sparse", choices=("sparse", "dense"),
                        doc="decoder mode while training: sparse = gated by the ground truth of the level above "
                            "(teacher forcing, as the paper trains); dense = every voxel of every level")
    train_masks: str = spec("ground_truth", choices=("ground_truth", "union"),
                            doc="sparse decoder gating while training: ground_truth (the paper) or union (ground "
                                "truth or the model's own prediction >= threshold, so falsely occupied voxels' "
                                "children are trained to be empty too)")
    freeze_front_end: bool = spec(False, doc="keep the feature extractor, channel reduction and cost volume of the "
                                             "initial weights (--init) and train the encoder and decoder alone, on "
                                             "cost volumes computed once per sample (17-27x the samples/s on a CPU)")
    freeze_front_end_norm: bool = spec(False, doc="keep the front end's BatchNorm layers in eval mode while the whole "
                                                  "network trains: their running statistics stay those of the "
                                                  "initial weights (fine-tuning a trained network on small batches)")
    threshold: float = spec(0.5, gt=0.0, lt=1.0, doc="occupancy probability counted as occupied in validation")
    val_split: str = spec("val", choices=("train", "val", "test"), doc="split used for validation")
    val_decoder: str = spec("sparse", choices=("sparse", "dense"),
                            doc="decoder mode of validation (sparse: gated by its own predictions, as deployed)")
    val_every_steps: int = spec(500, ge=0, doc="validate on a subset every this many steps (0 = only per epoch)")
    val_subset: int = spec(48, ge=1, doc="samples of the periodic validation (evenly spaced over the split)")
    val_max_samples: int = spec(0, ge=0, doc="samples of the end-of-epoch validation (0 = the whole split)")
    val_batch_size: int = spec(4, ge=1, le=1024, doc="samples per validation forward pass")
    checkpoint_every_steps: int = spec(200, ge=0, doc="write checkpoints/last.pt every this many steps (0 = off)")
    keep_epoch_checkpoints: bool = spec(True, doc="also keep checkpoints/epoch-NNN.pt at the end of each epoch")
    log_every_steps: int = spec(1, ge=1, doc="one train_log.csv row (and progress update) every this many steps")
    plot_every_steps: int = spec(200, ge=0, doc="redraw curves.png every this many steps (0 = per epoch only)")
    threads: int = spec(2, ge=1, le=256, doc="torch intra-op threads on the CPU")
    num_workers: int = spec(1, ge=0, le=64, doc="DataLoader worker processes (0 = load in the training process)")
    deterministic: bool = spec(True, doc="torch deterministic kernels: bit-identical reruns and exact resume (the "
                                         "sparse decoder's gather backward otherwise sums in thread order)")
    device: str = spec("auto", choices=("auto", "cpu", "cuda"), doc="auto = CUDA when available, else CPU")
    on_error: str = spec("raise", choices=("raise", "skip"),
                         doc="a missing or corrupted sample: raise (stop, naming the file) or skip it (logged)")
    allow_incomplete: bool = spec(False, doc="train on a dataset that is still being generated (its manifest)")
    progress: bool = spec(True, doc="show a tqdm progress bar on stderr")

    def __post_init__(self) -> None:
        if any(w < 0 for w in self.level_weights) or sum(self.level_weights) <= 0:
            raise ValueError(f"level_weights must be >= 0 with a positive sum, got {list(self.level_weights)}")
        if list(self.lr_milestones) != sorted(self.lr_milestones) or any(m <= 0 for m in self.lr_milestones):
            raise ValueError(f"lr_milestones must be increasing positive steps, got {list(self.lr_milestones)}")
        if self.band_y_max_m <= self.band_y_min_m:
            raise ValueError(f"band_y_max_m ({self.band_y_max_m}) must exceed band_y_min_m ({self.band_y_min_m})")
        if self.freeze_front_end and self.plane_loss_weight > 0:
            raise ValueError("plane_loss_weight trains the front end, which freeze_front_end keeps fixed; set "
                             "plane_loss_weight=0 or freeze_front_end=false")


def training_config_path(name_or_path: str | Path) -> Path:
    """Resolve a preset name (`sim`) to `configs/training/sim.yaml`; a YAML path is returned as is."""
    return preset_path("training", name_or_path)


def load_training_config(files: typing.Sequence[str | Path] = (), overrides: typing.Sequence[str] = (),
                         base: TrainingConfig | None = None) -> TrainingConfig:
    """Resolve a TrainingConfig: `base` (or the defaults), then YAML presets in order, then `key=value` overrides.

    Args:
        files: preset names (configs/training/NAME.yaml) or YAML paths; later ones win.
        overrides: `key=value` strings, applied last.
        base: a resolved config to start from (e.g. the one stored in a checkpoint that is resumed).

    Raises:
        ConfigError: naming the first unknown key, wrong type or out-of-range value.
    """
    paths = [training_config_path(f) for f in files]
    if base is None:
        return load_config(TrainingConfig, paths, list(overrides))
    changes: dict[str, typing.Any] = {}
    for path in paths:
        changes = deep_merge(changes, read_yaml_mapping(path))
    for text in overrides:
        changes = deep_merge(changes, parse_override(text))
    return replace(base, **changes) if changes else base


def config_from_dict(data: dict[str, typing.Any]) -> TrainingConfig:
    """A TrainingConfig from its stored plain-dict form (checkpoints), validated like a YAML preset."""
    return replace(TrainingConfig(), **data)


__all__ = ["PAPER_LEVEL_WEIGHTS", "TrainingConfig", "config_from_dict", "load_training_config",
           "training_config_path"]
