"""`simnav train`: StereoVoxelNet on a simnav dataset with exact resume, validation, logs and checkpoints.

Several datasets (`--data A --data B`, each fitting the model preset) train as one: their train splits are
joined in the order given and shuffled together, and their val splits are joined for validation.

Outputs in the run folder:
    training.yaml, model.yaml   the resolved TrainingConfig and model config
    run.json                    command, dataset fingerprint, device, threads
    train_log.csv               one row per logged step: loss and soft IoU per level, lr, samples/s
    val_log.csv                 one row per validation: loss, IoU and Chamfer distance per level, empty clouds
    curves.png                  training loss and validation IoU against steps
    checkpoints/last.pt         the latest training state (every `checkpoint_every_steps`, at each epoch end
                                and when the run stops), resumable with `--resume`
    checkpoints/best.pt         the training state with the lowest validation loss
    checkpoints/epoch-NNN.pt    the state after each epoch (optional)
    volume_cache/               with freeze_front_end: each train and val sample's cost volume and occupancy
                                (simnav.training.volume_cache), made once and reused by resumed runs; one
                                cache per dataset and split

Resume is exact: model, Adam, scheduler, sampler position (epoch, batch) and generator states are restored, so
N steps, a stop and M more steps give bit-identical weights to N + M steps in one go (same device and threads).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import functools
import json
import logging
import math
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch.utils.data import DataLoader, Dataset, Subset

from simnav.config import SgbmConfig, save_config, to_dict
from simnav.errors import ConfigError
from simnav.io import atomic_write_bytes
from simnav.perception.metrics import evaluate_pyramid
from simnav.perception.stereovoxelnet import (
    CheckpointError,
    NetworkOutput,
    StereoVoxelNet,
    StereoVoxelNetConfig,
    build_model,
    load_model_config,
)
from simnav.perception.stereovoxelnet.evidence_matcher import EvidenceMatcher
from simnav.training.config import TrainingConfig, config_from_dict
from simnav.training.data import (
    EpochBatchSampler,
    calib_camera,
    check_dataset_fits,
    datasets_fingerprint,
    epoch_seed,
    join_parts,
    make_loader,
    open_split,
    subset_indices,
)
from simnav.training.loss import (
    LossOutput,
    band_weights,
    near_weights,
    octree_iou_loss,
    plane_loss,
    plane_targets,
)
from simnav.training.modes import evaluating, set_training_mode
from simnav.training.plots import plot_training_curves
from simnav.training.state import (
    camera_dict,
    check_same_model,
    load_initial_weights,
    load_training_state,
    rng_state,
    save_training_state,
    set_rng_state,
    stored_model_config,
)
from simnav.training.volume_cache import CACHE_DIR, build_volume_cache, front_end_parameters
from simnav.voxels import NUM_LEVELS, OccupancyPyramid, VoxelGridSpec

log = logging.getLogger(__name__)

TRAIN_LOG = "train_log.csv"
VAL_LOG = "val_log.csv"
LEVELS = tuple(range(1, NUM_LEVELS + 1))
TRAIN_COLUMNS = ("step", "epoch", "batch", "loss", *(f"loss_l{lv}" for lv in LEVELS),
                 *(f"soft_iou_l{lv}" for lv in LEVELS), "lr", "samples_per_s", "wall_s", "plane_loss")
VAL_COLUMNS = ("step", "epoch", "kind", "samples", "loss", *(f"iou_l{lv}" for lv in LEVELS),
               *(f"cd_l{lv}" for lv in LEVELS), *(f"cd_undefined_l{lv}" for lv in LEVELS),
               "pred_empty_l4", "gt_empty_l4", "seconds")


# ---------------------------------------------------------------------------------------------------------------
# One step and one validation
# ---------------------------------------------------------------------------------------------------------------


def train_step(model: StereoVoxelNet, optimizer: torch.optim.Optimizer, batch: dict[str, Any],
               weights: Sequence[float], device: torch.device, grad_clip_norm: float = 0.0,
               plane_weight: float = 0.0, per_sample: bool = False,
               voxel_weights: Sequence[torch.Tensor] | None = None) -> LossOutput:
    """One optimizer update on one batch.

    Args:
        model: the network in train mode; a sparse decoder is gated by the batch's ground truth of levels
            1..3 (teacher forcing), a dense one decodes everything.
        optimizer: its optimizer.
        batch: collated dataset items: "left", "right" (B, 3, H, W) normalised, or "volume" (B, P, h, w) cached
            cost volumes (simnav.training.volume_cache); "voxel_grid" list of 4 (B, g, g, g) 0/1 grids, coarse
            to fine.
        weights: loss weight per level.
        device: where the model lives.
        grad_clip_norm: clip the global gradient norm to this (0 = no clipping).
        plane_weight: weight of the auxiliary cost-volume plane loss (needs "disparity" (B, H, W) px in the
            batch); 0 = the occupancy loss alone.
        per_sample: IoU per sample, as in `octree_iou_loss` (`loss_options` makes it from a TrainingConfig).
        voxel_weights: band weights per level, as in `octree_iou_loss`, or None.

    Returns:
        The loss of this batch (before the update); `total` includes the plane loss, `plane` holds it alone.
    """
    grids = [g.to(device, non_blocking=True) for g in batch["voxel_grid"]]
    masks = [g > 0.5 for g in grids[:NUM_LEVELS - 1]] if model.decoder_mode == "sparse" else None
    out = forward_batch(model, batch, device, masks, keep_cost_volume=plane_weight > 0)
    loss = octree_iou_loss(out.probabilities, grids, weights, per_sample, voxel_weights)
    if plane_weight > 0:
        if "disparity" not in batch:
            raise ValueError("the plane loss needs the batch's disparity maps (open the dataset with load_depth)")
        volume = out.cost_volume
        targets = plane_targets(batch["disparity"].to(device), model.planes, tuple(volume.shape[-2:]))
        aux = plane_loss(volume, targets)
        loss = dataclasses.replace(loss, total=loss.total + plane_weight * aux, plane=float(aux.detach()))
    optimizer.zero_grad(set_to_none=True)
    loss.total.backward()
    if grad_clip_norm > 0:
        torch.nn.utils.clip_grad_norm_(model.parameters(), grad_clip_norm)
    optimizer.step()
    return loss


def forward_batch(model: StereoVoxelNet, batch: dict[str, Any], device: torch.device,
                  masks: Sequence[torch.Tensor] | None = None, keep_cost_volume: bool = False) -> NetworkOutput:
    """The network on a batch of images, or the encoder and decoder on a batch of cached cost volumes."""
    if "volume" in batch:
        if keep_cost_volume:
            raise ValueError("a batch of cached cost volumes cannot train the plane loss (its front end is frozen)")
        return model.forward_from_volume(batch["volume"].to(device, non_blocking=True), NUM_LEVELS, masks)
    disparity = batch.get("sgbm_disparity")
    extra = {} if disparity is None else {"disparity": disparity.to(device, non_blocking=True)}
    return model(batch["left"].to(device, non_blocking=True), batch["right"].to(device, non_blocking=True),
                 NUM_LEVELS, masks, keep_cost_volume=keep_cost_volume, **extra)


def loss_options(cfg: TrainingConfig, grid: VoxelGridSpec) -> dict[str, Any]:
    """The `octree_iou_loss` keyword arguments of a TrainingConfig: per-sample reduction, band and near weights."""
    parts = []
    if cfg.band_weight != 1.0:
        parts.append(band_weights(grid, cfg.band_y_min_m, cfg.band_y_max_m, cfg.band_weight))
    if cfg.near_weight != 1.0:
        parts.append(near_weights(grid, cfg.near_z_max_m, cfg.near_weight))
    # Per level, the product of the rows' and the slabs' weights: (1, 1, g, 1) x (1, 1, 1, g) -> (1, 1, g, g).
    voxel_weights = functools.reduce(lambda a, b: tuple(map(torch.mul, a, b)), parts) if parts else None
    return {"per_sample": cfg.iou_reduction == "sample", "voxel_weights": voxel_weights}


@dataclass
class ValResult:
    """Validation of the network on some samples, in the deployed way (its own predictions gate the octree).

    Attributes:
        step, epoch: when it ran (optimizer steps done, epochs done).
        kind: "subset" (periodic) or "epoch" (end of epoch).
        samples: samples evaluated.
        loss: the weighted soft-IoU loss, averaged over batches.
        iou: mean per-sample smoothed IoU of the binarised prediction per level (paper convention).
        cd_m2: mean Chamfer distance per level (m^2) over samples where it is defined.
        cd_undefined: per level, samples where exactly one cloud was empty (CD undefined, left out of the mean).
        pred_empty, gt_empty: per level, samples with an empty predicted / ground-truth cloud.
        seconds: wall time.
    """

    step: int
    epoch: int
    kind: str
    samples: int
    loss: float
    iou: tuple[float, ...]
    cd_m2: tuple[float, ...]
    cd_undefined: tuple[int, ...]
    pred_empty: tuple[int, ...]
    gt_empty: tuple[int, ...]
    seconds: float

    def row(self) -> dict[str, Any]:
        """The val_log.csv row."""
        row: dict[str, Any] = {"step": self.step, "epoch": self.epoch, "kind": self.kind, "samples": self.samples,
                               "loss": f"{self.loss:.6f}", "pred_empty_l4": self.pred_empty[-1],
                               "gt_empty_l4": self.gt_empty[-1], "seconds": f"{self.seconds:.1f}"}
        for lv, iou, cd, und in zip(LEVELS, self.iou, self.cd_m2, self.cd_undefined, strict=True):
            row[f"iou_l{lv}"], row[f"cd_l{lv}"], row[f"cd_undefined_l{lv}"] = f"{iou:.5f}", f"{cd:.5f}", und
        return row

    def summary(self) -> dict[str, Any]:
        """JSON data for checkpoints and reports."""
        return dataclasses.asdict(self)


def validate(model: StereoVoxelNet, dataset: torch.utils.data.Dataset, indices: Sequence[int], cfg: TrainingConfig,
             device: torch.device, grid: VoxelGridSpec, step: int = 0, epoch: int = 0, kind: str = "subset",
             should_stop: Callable[[], bool] = lambda: False) -> ValResult | None:
    """Loss, IoU and Chamfer distance per level on `indices` of `dataset`, decoder in `cfg.val_decoder` mode.

    The model's train/eval mode and decoder mode are restored afterwards; nothing it computes touches the
    weights, BatchNorm statistics or any generator, so validating does not change the training run.

    Returns:
        The result, or None when `should_stop()` turned true in between (the run is being stopped).
    """
    t0 = time.perf_counter()
    mode = model.decoder_mode
    model.set_decoder_mode(cfg.val_decoder)
    loader = DataLoader(Subset(dataset, list(indices)), batch_size=cfg.val_batch_size, shuffle=False, num_workers=0)
    n_levels = NUM_LEVELS
    iou_sum = [0.0] * n_levels
    cd_sum = [0.0] * n_levels
    cd_count = [0] * n_levels
    undefined = [0] * n_levels
    pred_empty = [0] * n_levels
    gt_empty = [0] * n_levels
    loss_sum, batches, samples = 0.0, 0, 0
    options = loss_options(cfg, grid)
    try:
        with evaluating(model), torch.inference_mode():
            for batch in loader:
                if should_stop():
                    return None
                out = forward_batch(model, batch, device)
                grids = [g.to(device) for g in batch["voxel_grid"]]
                loss_sum += float(octree_iou_loss(out.probabilities, grids, cfg.level_weights, **options).total)
                batches += 1
                for b in range(len(batch["id"])):
                    pred = OccupancyPyramid(grid, tuple(p[b].float().cpu().numpy() for p in out.probabilities))
                    gt = OccupancyPyramid(grid, tuple(g[b].cpu().numpy() for g in grids))
                    for i, m in enumerate(evaluate_pyramid(pred, gt, cfg.threshold)):
                        iou_sum[i] += m.iou
                        pred_empty[i] += int(m.chamfer.pred_empty)
                        gt_empty[i] += int(m.chamfer.gt_empty)
                        if m.chamfer.defined:
                            cd_sum[i] += m.chamfer.value_m2
                            cd_count[i] += 1
                        else:
                            undefined[i] += 1
                    samples += 1
    finally:
        model.set_decoder_mode(mode)
    return ValResult(step, epoch, kind, samples, loss_sum / max(batches, 1),
                     tuple(s / max(samples, 1) for s in iou_sum),
                     tuple(s / c if c else math.nan for s, c in zip(cd_sum, cd_count, strict=True)),
                     tuple(undefined), tuple(pred_empty), tuple(gt_empty), time.perf_counter() - t0)


# ---------------------------------------------------------------------------------------------------------------
# Run bookkeeping
# ---------------------------------------------------------------------------------------------------------------


@dataclass
class TrainResult:
    """What a `train` call did.

    Attributes:
        out_dir: the run folder.
        step: optimizer steps done in total (including those before a resume).
        epoch: completed epochs.
        steps_this_call: steps this call ran.
        samples_per_s: training throughput of this call (samples / wall second, data loading included).
        best_val_loss: lowest validation loss so far (None without validation).
        last_val: the latest validation.
        interrupted: stopped by SIGINT / SIGTERM (the state was saved).
        last_checkpoint: checkpoints/last.pt.
        best_checkpoint: checkpoints/best.pt, if written.
    """

    out_dir: Path
    step: int
    epoch: int
    steps_this_call: int
    samples_per_s: float
    best_val_loss: float | None
    last_val: ValResult | None
    interrupted: bool
    last_checkpoint: Path
    best_checkpoint: Path | None = None


class _StopFlag:
    """Turns SIGINT / SIGTERM into a request to stop after the current step (a second signal stops at once).

    A signal arriving in the middle of `optimizer.step()` would otherwise leave half-updated weights; the loop
    checks the flag between steps and saves a consistent state. Handlers are installed only in the main thread
    and restored on exit.
    """

    def __init__(self) -> None:
        self.requested = False

    def __call__(self) -> bool:
        return self.requested

    def _handle(self, signum: int, frame: Any) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        log.warning("signal %d: stopping after the current step (send it again to stop at once)", signum)

    @contextlib.contextmanager
    def installed(self) -> Iterator[_StopFlag]:
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        previous = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield self
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)


class _CsvLog:
    """An append-only CSV file whose rows after a given step are dropped when a run resumes."""

    def __init__(self, path: Path, columns: Sequence[str], keep_until_step: int | None) -> None:
        self.path = path
        self.columns = list(columns)
        if keep_until_step is None or not path.is_file():
            atomic_write_bytes(path, (",".join(self.columns) + "\n").encode())
        else:
            with path.open(newline="") as fh:
                rows = [r for r in csv.DictReader(fh) if int(r["step"]) <= keep_until_step]
            text = csv_text(self.columns, rows)
            atomic_write_bytes(path, text.encode())

    def write(self, row: dict[str, Any]) -> None:
        with self.path.open("a", newline="") as fh:
            csv.DictWriter(fh, self.columns).writerow(row)


def csv_text(columns: list[str], rows: list[dict[str, Any]]) -> str:
    """A CSV file's text: the header, then one line per row (keys outside `columns` ignored)."""
    import io

    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, columns, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def resolve_device(choice: str) -> torch.device:
    """"auto" -> CUDA when available, else CPU; "cuda" without a GPU is a ConfigError."""
    if choice == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device: cuda requested but torch sees no CUDA device; use device=auto or cpu")
    return torch.device("cuda" if choice in ("auto", "cuda") and torch.cuda.is_available() else "cpu")


def lr_factor(cfg: TrainingConfig, total_steps: int) -> Callable[[int], float]:
    """The schedule as a function of the number of steps done: warm-up, then constant / step / cosine."""

    def factor(step: int) -> float:
        warm = min(1.0, (step + 1) / cfg.warmup_steps) if cfg.warmup_steps else 1.0
        if cfg.schedule == "step":
            return warm * cfg.lr_gamma ** sum(step >= m for m in cfg.lr_milestones)
        if cfg.schedule == "cosine":
            t = min(1.0, step / max(total_steps, 1))
            return warm * (cfg.lr_min_factor + (1 - cfg.lr_min_factor) * 0.5 * (1 + math.cos(math.pi * t)))
        return warm

    return factor


# ---------------------------------------------------------------------------------------------------------------
# The training run
# ---------------------------------------------------------------------------------------------------------------


def train(data_dir: Path | str | Sequence[Path | str], model_preset: str, out_dir: Path | str,
          cfg: TrainingConfig | None = None, resume: Path | str | None = None, command: str = "",
          model_overrides: Sequence[str] = (), init: Path | str | None = None) -> TrainResult:
    """Train (or resume training) StereoVoxelNet on a simnav dataset.

    Args:
        data_dir: dataset folder (simnav.data.layout), or several to train on all of their samples (in this
            order: the train splits joined, and the val splits); each calib.json must match the model preset.
        model_preset: configs/models/NAME.yaml name or a YAML path (e.g. "sim").
        out_dir: run folder (created); one holding a run is refused unless that run is resumed.
        cfg: training settings; None = the defaults, or the resumed checkpoint's settings.
        resume: a training checkpoint (checkpoints/last.pt or best.pt) to continue from.
        command: the command line, stored in checkpoints and run.json.
        model_overrides: `key=value` overrides of the model preset.
        init: weights to start a new run from (a weights-only or a training checkpoint); needed by
            `freeze_front_end`, whose front end they provide. Not with `resume`.

    Returns:
        TrainResult.

    Raises:
        DatasetError: not a dataset, incomplete (unless cfg.allow_incomplete), a bad sample (on_error=raise).
        ConfigError: the dataset does not fit the model preset, bad settings, or out_dir holds another run.
        CheckpointError: the checkpoint to resume is unreadable or was made for another model.
    """
    roots = [Path(data_dir)] if isinstance(data_dir, (str, Path)) else [Path(d) for d in data_dir]
    out = Path(out_dir)
    if not roots:
        raise ConfigError("no dataset given; name at least one dataset folder with --data DIR")
    if len({r.resolve() for r in roots}) < len(roots):
        raise ConfigError("a dataset is given twice; name each dataset folder once")
    # Everything is checked before the run folder is touched: a refused run writes nothing.
    model_cfg = load_model_config(model_preset, list(model_overrides))
    if model_cfg.decoder == "straight":
        raise ConfigError(f"model preset {model_preset}: the straight decoder has no octree levels to train with "
                          "the level-weighted loss; use a dense or sparse preset")
    payload: dict[str, Any] | None = None
    if model_cfg.architecture == "lifted" and cfg is not None:
        for name in ("freeze_front_end", "freeze_front_end_norm"):
            if getattr(cfg, name):
                raise ConfigError(f"{name}: the lifted architecture has no cost-volume front end to freeze; "
                                  f"set {name}=false")
    if resume is not None:
        payload = load_training_state(resume)
        stored = stored_model_config(payload, resume)
        check_same_model(stored, model_cfg, resume)
        if cfg is None:
            cfg = config_from_dict(payload["training_config"])
    cfg = cfg or TrainingConfig()
    if payload is not None:
        # The optimizer state holds one entry per trained tensor, so a run cannot switch between training the
        # whole network and the head alone; say so instead of failing on the optimizer's parameter groups.
        was_frozen = bool(payload.get("training_config", {}).get("freeze_front_end", False))
        if was_frozen != cfg.freeze_front_end:
            raise ConfigError(f"checkpoint {resume} was trained with freeze_front_end={str(was_frozen).lower()}; "
                              f"resume it with the same setting, or start a new run from its weights with "
                              f"--init {resume}")
    initial: dict[str, torch.Tensor] | None = None
    if init is not None:
        if resume is not None:
            raise ConfigError("--init starts a new run from weights and --resume continues a run; give one of them")
        initial = load_initial_weights(init, model_cfg)
    elif cfg.freeze_front_end and resume is None:
        raise ConfigError("freeze_front_end keeps the front end of the initial weights; give them with --init CKPT "
                          "(a checkpoint of this model preset)")
    if resume is None and (out / "checkpoints" / "last.pt").is_file():
        raise ConfigError(f"{out} already holds a training run; continue it with --resume "
                          f"{out / 'checkpoints' / 'last.pt'} or choose another --out folder")
    input_size = (model_cfg.input_width_px, model_cfg.input_height_px)
    # A network with SGBM evidence takes SGBM's disparity of each pair, with the settings trials run it with.
    evidence = EvidenceMatcher(model_cfg, SgbmConfig()) if model_cfg.sgbm_evidence else None
    train_parts, val_parts = [], []
    for root in roots:
        part = open_split(root, "train", cfg.on_error, cfg.allow_incomplete, input_size,
                          load_depth=cfg.plane_loss_weight > 0, evidence=evidence)
        if part is None:
            raise ConfigError(f"dataset {root}: the train split holds no samples")
        check_dataset_fits(root, part.calib, model_cfg, model_preset)
        train_parts.append(part)
        val_part = open_split(root, cfg.val_split, cfg.on_error, cfg.allow_incomplete, input_size, evidence=evidence)
        if val_part is not None:
            val_parts.append(val_part)
        elif len(roots) > 1:
            log.warning("dataset %s: the %s split holds no samples; it adds nothing to validation", root,
                        cfg.val_split)
    train_set = join_parts(train_parts)
    val_set = join_parts(val_parts) if val_parts else None
    if val_set is None:
        log.warning("no %s samples in any dataset; training without validation", cfg.val_split)
    EpochBatchSampler(len(train_set), cfg.batch_size, cfg.seed, 0)  # refuses a split smaller than one batch
    fingerprint = datasets_fingerprint(roots, [part.ids for part in train_parts])

    device = resolve_device(cfg.device)
    if device.type == "cpu":
        torch.set_num_threads(cfg.threads)
    deterministic_before = torch.are_deterministic_algorithms_enabled()
    # Process-wide, restored on return. warn_only: an op without a deterministic kernel (some CUDA ones) warns
    # instead of failing the run.
    torch.use_deterministic_algorithms(cfg.deterministic, warn_only=True)
    try:
        return _TrainingRun(cfg, model_cfg, model_preset, out, device, payload, resume, command, train_set,
                            val_set, fingerprint, initial, init).run()
    finally:
        torch.use_deterministic_algorithms(deterministic_before)


class _TrainingRun:
    """The body of `train` once every input has been checked: the model, its optimizer and the loop's state.

    The order of construction is the order the random generators are drawn from (the model's initial weights,
    then the default generator or the resumed generator states), which exact resume depends on.

    Attributes:
        step: optimizer steps done in total (including those before a resume).
        epoch: completed epochs.
        batch_in_epoch: batches of the current epoch done.
        samples_seen: training samples seen in total.
        best: lowest validation loss of the kind that picks best.pt, or None.
        last_val: the latest validation.
        history: the latest and the best validation summaries, stored in checkpoints.
    """

    def __init__(self, cfg: TrainingConfig, model_cfg: StereoVoxelNetConfig, model_preset: str, out: Path,
                 device: torch.device, payload: dict[str, Any] | None, resume: Path | str | None, command: str,
                 train_set: Dataset, val_set: Dataset | None, fingerprint: dict[str, Any],
                 initial: dict[str, torch.Tensor] | None, init: Path | str | None) -> None:
        """Build the model and optimizer, restore a resumed state, and write the run's settings files."""
        self.cfg, self.model_cfg, self.model_preset, self.out = cfg, model_cfg, model_preset, out
        self.device, self.command, self.fingerprint = device, command, fingerprint
        self.camera = calib_camera(train_set.calib)
        self.model = self._build_model(initial, init)
        self.optimizer = torch.optim.Adam([p for p in self.model.parameters() if p.requires_grad], lr=cfg.lr,
                                          betas=(cfg.beta1, cfg.beta2), weight_decay=cfg.weight_decay)
        self.batches_per_epoch = len(train_set) // cfg.batch_size
        planned = cfg.epochs * self.batches_per_epoch
        self.total_steps = min(planned, cfg.max_steps) if cfg.max_steps else planned
        self.scheduler = torch.optim.lr_scheduler.LambdaLR(self.optimizer, lr_factor(cfg, self.total_steps))
        self.step, self.epoch, self.batch_in_epoch, self.samples_seen, self.wall_before = 0, 0, 0, 0, 0.0
        self.best: float | None = None
        self.history: dict[str, Any] = {}
        self.last_val: ValResult | None = None
        self._restore(payload, resume)
        if cfg.freeze_front_end:
            # After the resumed weights are in: the cache is keyed by the front end's weights.
            cache_dir = out / CACHE_DIR
            train_set = build_volume_cache(self.model, train_set, cache_dir, "train", device, cfg.val_batch_size,
                                           cfg.num_workers, cfg.progress)
            if val_set is not None:
                val_set = build_volume_cache(self.model, val_set, cache_dir, "val", device, cfg.val_batch_size,
                                             cfg.num_workers, cfg.progress)
        self.train_set, self.val_set = train_set, val_set
        self.ckpt_dir = out / "checkpoints"
        self.last_path, self.best_path = self.ckpt_dir / "last.pt", self.ckpt_dir / "best.pt"
        self._write_run_files(resume, init, resumed=payload is not None)
        self.grid = model_cfg.grid()
        self.val_subset = subset_indices(len(val_set), cfg.val_subset) if val_set is not None else []
        self.val_full = subset_indices(len(val_set), cfg.val_max_samples) if val_set is not None else []
        # The periodic subset picks best.pt when there is one, else the end-of-epoch validation.
        self.best_kind = "subset" if cfg.val_every_steps else "epoch"
        self.loss_options = loss_options(cfg, self.grid)
        self.stop = _StopFlag()
        self.steps_this_call = 0
        self.t_start = time.perf_counter()

    # ------------------------------------------------------------------ set-up

    def _build_model(self, initial: dict[str, torch.Tensor] | None, init: Path | str | None) -> StereoVoxelNet:
        """The network from the preset's seed or the initial weights, in training mode on the device."""
        cfg = self.cfg
        model = build_model(self.model_cfg, seed=cfg.seed)
        if initial is not None:
            try:
                model.load_state_dict(initial)
            except RuntimeError as exc:
                raise CheckpointError(f"initial weights {init} do not fit the network: "
                                      f"{str(exc).splitlines()[0]}") from None
        model.set_decoder_mode(cfg.decoder)
        model.decoder.union_with_predictions = cfg.train_masks == "union"
        model.to(self.device)
        set_training_mode(model, cfg.freeze_front_end_norm)
        if cfg.freeze_front_end:
            for p in front_end_parameters(model):
                p.requires_grad_(False)
        return model

    def _restore(self, payload: dict[str, Any] | None, resume: Path | str | None) -> None:
        """Seed a new run, or load a resumed run's weights, optimizer, schedule, position and generators."""
        if payload is None:
            # simnav draws from explicit generators; seeding the default one covers any library code that does not.
            torch.manual_seed(self.cfg.seed)
            return
        try:
            self.model.load_state_dict(payload["state_dict"])
            self.optimizer.load_state_dict(payload["optimizer"])
            self.scheduler.load_state_dict(payload["scheduler"])
        except (RuntimeError, ValueError, KeyError) as exc:
            raise CheckpointError(f"checkpoint {resume}: state does not fit this run: "
                                  f"{str(exc).splitlines()[0]}") from None
        self.step, self.epoch = int(payload["step"]), int(payload["epoch"])
        self.batch_in_epoch = int(payload["batch_in_epoch"])
        self.samples_seen, self.wall_before = int(payload["samples_seen"]), float(payload.get("wall_s", 0.0))
        self.best = payload.get("best_val_loss")
        self.history = dict(payload.get("history", {}))
        set_rng_state(payload["rng"])
        if payload.get("dataset", {}).get("ids_sha256") != self.fingerprint["ids_sha256"]:
            log.warning("resuming on other training samples than the checkpoint's (%d now, %d then): the "
                        "continuation is not the same as an uninterrupted run",
                        self.fingerprint["num_samples"], payload.get("dataset", {}).get("num_samples", 0))
        if self.batch_in_epoch >= self.batches_per_epoch:
            self.epoch, self.batch_in_epoch = self.epoch + 1, 0

    def _write_run_files(self, resume: Path | str | None, init: Path | str | None, resumed: bool) -> None:
        """training.yaml, model.yaml, run.json, and the logs (a resumed run drops rows past its step)."""
        out = self.out
        self.ckpt_dir.mkdir(parents=True, exist_ok=True)
        save_config(self.cfg, out / "training.yaml")
        save_config(self.model_cfg, out / "model.yaml")
        run_info = {"command": self.command, "preset": self.model_preset, "dataset": self.fingerprint,
                    "device": str(self.device), "threads": torch.get_num_threads(),
                    "train_samples": len(self.train_set),
                    "val_samples": len(self.val_set) if self.val_set is not None else 0,
                    "batches_per_epoch": self.batches_per_epoch, "resumed_from": str(resume) if resume else None,
                    "resumed_at_step": self.step if resume else None,
                    "initial_weights": str(Path(init).resolve()) if init else None}
        atomic_write_bytes(out / "run.json", (json.dumps(run_info, indent=2) + "\n").encode())
        keep = self.step if resumed else None
        self.train_log = _CsvLog(out / TRAIN_LOG, TRAIN_COLUMNS, keep)
        self.val_log = _CsvLog(out / VAL_LOG, VAL_COLUMNS, keep)

    # ------------------------------------------------------------------ checkpoints, validation, curves

    def state(self, where: str) -> dict[str, Any]:
        """The training state a checkpoint holds; `where` says what saved it."""
        return {"model_config": to_dict(self.model_cfg), "camera": camera_dict(self.camera),
                "state_dict": self.model.state_dict(), "optimizer": self.optimizer.state_dict(),
                "scheduler": self.scheduler.state_dict(), "epoch": self.epoch, "batch_in_epoch": self.batch_in_epoch,
                "step": self.step, "samples_seen": self.samples_seen, "best_val_loss": self.best,
                "wall_s": self.wall_before + (time.perf_counter() - self.t_start), "rng": rng_state(),
                "training_config": to_dict(self.cfg), "dataset": self.fingerprint, "command": self.command,
                "preset": self.model_preset, "history": self.history, "saved_at": where}

    def validate(self, kind: str, indices: list[int]) -> None:
        """Validate on `indices` of the val set, log it, and keep best.pt when it is the best of `best_kind`."""
        if self.val_set is None or not indices:
            return
        result = validate(self.model, self.val_set, indices, self.cfg, self.device, self.grid, self.step, self.epoch,
                          kind, self.stop)
        if result is None:
            return
        self.last_val = result
        self.val_log.write(result.row())
        self.history["last_val"] = result.summary()
        log.info("validation (%s, %d samples) at step %d: loss %.4f, IoU %s, CD %s", kind, result.samples,
                 self.step, result.loss, [round(v, 3) for v in result.iou], [round(v, 3) for v in result.cd_m2])
        if kind == self.best_kind and (self.best is None or result.loss < self.best):
            self.best = result.loss
            self.history["best_val"] = result.summary()
            save_training_state(self.best_path, self.state(f"best {kind} validation"))

    def redraw(self) -> None:
        """Redraw curves.png; a plot must never stop a training run."""
        try:
            plot_training_curves(self.out)
        except (OSError, ValueError) as exc:
            log.warning("could not draw curves.png: %s", exc)

    # ------------------------------------------------------------------ the loop

    def _done(self) -> bool:
        """Whether the planned steps are done (max_steps reached) or a stop was requested."""
        return bool(self.stop() or (self.cfg.max_steps and self.step >= self.cfg.max_steps))

    def _log_step(self, loss: LossOutput, loss_value: float, lr: float, sps: float, now: float, bar: Any) -> None:
        """One train_log.csv row (every `log_every_steps`) and the progress bar's figures."""
        if self.step % self.cfg.log_every_steps:
            return
        row = {"step": self.step, "epoch": self.epoch, "batch": self.batch_in_epoch, "loss": f"{loss_value:.6f}",
               "lr": f"{lr:.6g}", "samples_per_s": f"{sps:.3f}",
               "wall_s": f"{self.wall_before + now - self.t_start:.1f}",
               "plane_loss": "" if loss.plane is None else f"{loss.plane:.6f}"}
        for lv, part, iou in zip(LEVELS, loss.level_loss, loss.level_iou, strict=False):
            row[f"loss_l{lv}"], row[f"soft_iou_l{lv}"] = f"{part:.6f}", f"{iou:.6f}"
        self.train_log.write(row)
        bar.set_postfix(loss=f"{loss_value:.4f}", sps=f"{sps:.2f}", epoch=self.epoch)

    def _after_step(self) -> None:
        """What falls due at this step: a subset validation, a checkpoint, the curves."""
        cfg = self.cfg
        if cfg.val_every_steps and self.step % cfg.val_every_steps == 0:
            self.validate("subset", self.val_subset)
        if cfg.checkpoint_every_steps and self.step % cfg.checkpoint_every_steps == 0:
            save_training_state(self.last_path, self.state(f"step {self.step}"))
        if cfg.plot_every_steps and self.step % cfg.plot_every_steps == 0:
            self.redraw()

    def _run_epoch(self, bar: Any) -> None:
        """The rest of the current epoch, or until done; then the epoch's end (validation, epoch checkpoint)."""
        cfg = self.cfg
        sampler = EpochBatchSampler(len(self.train_set), cfg.batch_size, cfg.seed, self.epoch, self.batch_in_epoch)
        loader = make_loader(self.train_set, sampler, cfg.num_workers, epoch_seed(cfg.seed, self.epoch),
                             pin_memory=self.device.type == "cuda")
        t_prev = time.perf_counter()
        for batch in loader:
            loss = train_step(self.model, self.optimizer, batch, cfg.level_weights, self.device, cfg.grad_clip_norm,
                              cfg.plane_loss_weight, **self.loss_options)
            loss_value = float(loss.total.detach())
            lr = self.optimizer.param_groups[0]["lr"]
            self.scheduler.step()
            self.step, self.batch_in_epoch = self.step + 1, self.batch_in_epoch + 1
            self.samples_seen += len(batch["id"])
            self.steps_this_call += 1
            now = time.perf_counter()
            sps = len(batch["id"]) / max(now - t_prev, 1e-9)
            t_prev = now
            self._log_step(loss, loss_value, lr, sps, now, bar)
            bar.update()
            self._after_step()
            if self._done():
                break
        if self.batch_in_epoch >= self.batches_per_epoch:
            self.epoch, self.batch_in_epoch = self.epoch + 1, 0
            log.info("epoch %d done at step %d", self.epoch, self.step)
            self.validate("epoch", self.val_full)
            if cfg.keep_epoch_checkpoints:
                save_training_state(self.ckpt_dir / f"epoch-{self.epoch:03d}.pt", self.state(f"epoch {self.epoch}"))

    def run(self) -> TrainResult:
        """Train until the epochs or max_steps are done or a signal stops it; save last.pt either way."""
        from tqdm import tqdm

        cfg = self.cfg
        self.t_start = time.perf_counter()
        bar = tqdm(total=self.total_steps, initial=min(self.step, self.total_steps), unit="step",
                   disable=not cfg.progress, desc="train", dynamic_ncols=True)
        with self.stop.installed(), bar:
            while self.epoch < cfg.epochs and not self._done():
                self._run_epoch(bar)
            interrupted = self.stop()
            save_training_state(self.last_path, self.state("interrupted" if interrupted else "end"))
            self.redraw()
        wall = time.perf_counter() - self.t_start
        samples_per_s = self.steps_this_call * cfg.batch_size / wall if wall > 0 else 0.0
        return TrainResult(self.out, self.step, self.epoch, self.steps_this_call, samples_per_s, self.best,
                           self.last_val, interrupted, self.last_path,
                           self.best_path if self.best_path.is_file() else None)
