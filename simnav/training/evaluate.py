"""`simnav eval`: the SGBM pipeline and StereoVoxelNet (dense and sparse decoder) on the same dataset frames.

The result is a table like the paper's Table III: IoU and Chamfer distance per octree level, executed MACs,
parameters and CPU milliseconds per frame, written as results.md and results.json. A last row, where the dataset
has a train split, is the constant prior (simnav.training.prior): the grid of where training samples are usually
occupied, the same for every frame; a method has to beat it to be using its images. Conventions (the public
code's test.py, docs/references.md): IoU per sample on binary grids with +1 smoothing, averaged over samples;
Chamfer distance in m^2 (squared nearest-neighbour distances, mean per cloud, both directions summed) over the
voxel centres, averaged
over the samples where it is defined; a sample with exactly one empty cloud has no CD and is counted instead.
Because that mean runs over other frames for each method (a method that predicts nothing where there is nothing
gains zeros; one that predicts nothing in a hard frame drops it), each level also gets a CD over the shared
frames: those where the ground truth and every image-based method's cloud are non-empty, the same for all.

Every method sees exactly the frames a robot would: the stored left/right PNGs (after the sensor model) and the
dataset's camera; the ground truth is the stored occupancy pyramid.

More rows: `perception` names further backends (`simnav eval --perception SPEC`, repeatable): a perception plug-in
(`package.module:callable`, `path/to/file.py[:callable]`, docs/perception-plugins.md) or the `oracle`. Each is
built by simnav.perception.factory from the given config with the dataset's camera and ROI put in (the frames are
the dataset's), and is scored on the same frames; it is not one of the methods that define the shared frames.
"""

from __future__ import annotations

import json
import logging
import math
import platform
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from simnav.config import SgbmConfig, SimnavConfig, replace, to_dict
from simnav.data.layout import DEPTH_SCALE_PER_M, SPLITS, DatasetError, read_png, read_pyramid_npz, sample_paths
from simnav.errors import ConfigError
from simnav.io import check_replaceable, replaced_output_dir
from simnav.perception.base import Perceiver
from simnav.perception.factory import check_backend, make_perceiver
from simnav.perception.metrics import evaluate_pyramid
from simnav.perception.network_backend import StereoVoxelNetPerceiver, shipped_checkpoint
from simnav.perception.sgbm import SgbmPerceiver
from simnav.perception.stereovoxelnet import load_checkpoint
from simnav.training.data import (
    calib_camera,
    calib_grid,
    check_dataset_fits,
    open_split,
    renderer_warning,
    subset_indices,
    trained_renderers,
)
from simnav.training.prior import OccupancyPrior
from simnav.training.sim_dataset import calib_renderer
from simnav.types import CameraModel, StereoFrame
from simnav.voxels import NUM_LEVELS, OccupancyPyramid, VoxelGridSpec

log = logging.getLogger(__name__)

LABELS = {"sgbm": "SGBM pipeline (OpenCV StereoSGBM)", "network_dense": "StereoVoxelNet, dense decoder",
          "network_sparse": "StereoVoxelNet, sparse decoder", "prior": "Constant prior (no images; reference)"}
#: The methods that look at the images; the shared-frames CD is taken where all of their clouds are non-empty.
IMAGE_METHODS = ("sgbm", "network_dense", "network_sparse")
#: The network decoders `simnav eval` can score.
DECODERS = ("dense", "sparse")
#: Training samples (spread evenly over the train split) the constant prior is fitted on.
PRIOR_SAMPLES = 300
#: What an evaluation writes; its folder holds these and nothing else (it is replaced whole).
EVAL_FILES = ("results.md", "results.json")


def load_frame(root: Path, sid: str, camera: CameraModel, n_voxels: int,
               grid: VoxelGridSpec) -> tuple[StereoFrame, OccupancyPyramid]:
    """One stored sample as the StereoFrame a perceiver takes and its ground-truth pyramid.

    Raises:
        DatasetError: naming the missing or corrupted file.
    """
    paths = {k: root / v for k, v in sample_paths(sid).items()}
    left, right = read_png(paths["left"], "rgb"), read_png(paths["right"], "rgb")
    if left.shape != (camera.height_px, camera.width_px, 3) or right.shape != left.shape:
        raise DatasetError(f"{paths['left']}: size {left.shape[:2]} / {right.shape[:2]} differs from the calib's "
                           f"{camera.height_px}x{camera.width_px}")
    depth_m = read_png(paths["depth"], "u16").astype(np.float32) / DEPTH_SCALE_PER_M
    depth_m[depth_m <= 0] = camera.far_m  # the PNG stores 0 where nothing was hit; a StereoFrame holds far_m
    gt = read_pyramid_npz(paths["occupancy"], n_voxels)
    frame = StereoFrame(left, right, depth_m, np.full(depth_m.shape, -1, np.int32), camera, np.eye(4), np.eye(4))
    return frame, OccupancyPyramid(grid, tuple(g.astype(np.float32) for g in gt))


@dataclass
class MethodTally:
    """Running sums of one method's metrics."""

    iou: list[list[float]] = field(default_factory=lambda: [[] for _ in range(NUM_LEVELS)])
    cd: list[list[float]] = field(default_factory=lambda: [[] for _ in range(NUM_LEVELS)])
    # Per frame and level: the CD where both clouds are non-empty, else None (for the shared-frames mean).
    frame_cd: list[list[float | None]] = field(default_factory=lambda: [[] for _ in range(NUM_LEVELS)])
    pred_empty: list[int] = field(default_factory=lambda: [0] * NUM_LEVELS)
    gt_empty: list[int] = field(default_factory=lambda: [0] * NUM_LEVELS)
    both_empty: list[int] = field(default_factory=lambda: [0] * NUM_LEVELS)
    cd_undefined: list[int] = field(default_factory=lambda: [0] * NUM_LEVELS)
    ms: list[float] = field(default_factory=list)
    macs: list[int] = field(default_factory=list)

    def add(self, pred: OccupancyPyramid, gt: OccupancyPyramid, threshold: float, ms: float, macs: int) -> None:
        """Score one frame's prediction against its ground truth; `ms` and `macs` are what it cost."""
        for i, m in enumerate(evaluate_pyramid(pred, gt, threshold)):
            self.iou[i].append(m.iou)
            self.pred_empty[i] += int(m.chamfer.pred_empty)
            self.gt_empty[i] += int(m.chamfer.gt_empty)
            self.both_empty[i] += int(m.chamfer.pred_empty and m.chamfer.gt_empty)
            if m.chamfer.defined:
                self.cd[i].append(m.chamfer.value_m2)
            else:
                self.cd_undefined[i] += 1
            both_clouds = not (m.chamfer.pred_empty or m.chamfer.gt_empty)
            self.frame_cd[i].append(m.chamfer.value_m2 if both_clouds else None)
        self.ms.append(ms)
        self.macs.append(macs)

    def summary(self) -> dict[str, Any]:
        """JSON data: per level the mean IoU, the mean CD and the empty-cloud counts; time and MACs per frame."""
        levels = []
        for i in range(NUM_LEVELS):
            levels.append({"level": i + 1, "iou": _mean(self.iou[i]), "cd_m2": _mean(self.cd[i]),
                           "cd_samples": len(self.cd[i]), "cd_undefined": self.cd_undefined[i],
                           "pred_empty": self.pred_empty[i], "gt_empty": self.gt_empty[i],
                           "both_empty": self.both_empty[i]})
        ms = self.ms
        return {"levels": levels, "frames": len(ms),
                "ms_per_frame": {"mean": _mean(ms), "median": statistics.median(ms) if ms else None,
                                 "p90": float(np.percentile(ms, 90)) if ms else None},
                "macs_per_frame": _mean([float(v) for v in self.macs]) if any(self.macs) else None}


def _mean(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if len(values) else None


def shared_frames_cd(tallies: dict[str, MethodTally], shared_by: Sequence[str]) -> tuple[list[int], dict[str, list]]:
    """Each method's mean CD per level over the shared frames.

    The shared frames of a level are those where the ground truth and every `shared_by` method's cloud are
    non-empty, so every method's mean runs over the same frames.

    Returns:
        (frames per level, {method: [mean CD (m^2) or None per level]}); a method outside `shared_by` gets a
        value only where its own cloud is non-empty on every shared frame.
    """
    counts, means = [], {name: [] for name in tallies}
    for i in range(NUM_LEVELS):
        n = len(tallies[shared_by[0]].frame_cd[i])
        frames = [f for f in range(n) if all(tallies[m].frame_cd[i][f] is not None for m in shared_by)]
        counts.append(len(frames))
        for name, tally in tallies.items():
            values = [tally.frame_cd[i][f] for f in frames]
            means[name].append(_mean(values) if frames and all(v is not None for v in values) else None)
    return counts, means


@dataclass(frozen=True)
class EvalReport:
    """What `evaluate` wrote and found."""

    out_dir: Path
    results: dict[str, Any]


def network_perceiver(checkpoint: Path, camera: CameraModel, mode: str, root: Path, calib: dict[str, Any],
                      grid: VoxelGridSpec, sgbm: SgbmConfig | None = None, feature_precision: str = "float32"
                      ) -> tuple[StereoVoxelNetPerceiver, int]:
    """The checkpoint's network with the `mode` ("dense" / "sparse") decoder, and its parameter count.

    `sgbm`: the SGBM settings a network with `sgbm_evidence` runs with (those of the table's SGBM row);
    `feature_precision`: `perception.feature_precision`.

    Raises:
        CheckpointError / DatasetError: a checkpoint made for another camera, or one that does not fit the dataset.
    """
    ckpt = load_checkpoint(checkpoint, expected_camera=camera)
    check_dataset_fits(root, calib, ckpt.config, f"of checkpoint {checkpoint}")
    params = sum(p.numel() for p in ckpt.model.parameters())
    ckpt.model.set_decoder_mode(mode)
    return StereoVoxelNetPerceiver(ckpt.model, grid, sgbm, feature_precision), params


def evaluate(data_dir: Path | str, out_dir: Path | str, split: str = "test", checkpoint: Path | str | None = None,
             num: int | None = None, skip_bad: bool = False, sgbm: SgbmConfig | None = None, threads: int = 2,
             threshold: float = 0.5, allow_incomplete: bool = False, progress: bool = False,
             perception: Sequence[str] = (), cfg: SimnavConfig | None = None,
             decoders: Sequence[str] = DECODERS) -> EvalReport:
    """Run SGBM, the network (dense and sparse) and any `perception` backends on the same frames; write the table.

    Args:
        data_dir: a simnav dataset folder.
        out_dir: where results.md and results.json go: a new folder or one an earlier evaluation wrote, replaced
            whole once both are written (an interrupted run leaves the earlier results or nothing).
        split: "train", "val", "test" or "all".
        checkpoint: weights-only network checkpoint; None = the shipped one of the default `perception.model`.
        num: evaluate this many frames spread evenly over the split (None = all).
        skip_bad: a missing or corrupted sample is skipped and listed (else: DatasetError naming the file).
        sgbm: SGBM settings (default: simnav's SgbmConfig).
        threads: torch intra-op threads for the network (CPU ms are measured with these).
        threshold: occupancy probability counted as occupied.
        allow_incomplete: read a dataset that is still being generated.
        progress: tqdm bar on stderr.
        perception: more backends for the table: plug-in specs or `oracle` (see the module docstring).
        cfg: the config those backends are built from (default: simnav's defaults); its camera and ROI are
            replaced by the dataset's.
        decoders: the network decoders to score, "dense" and/or "sparse" (the sparse one is what trials run;
            the dense one costs several times more on fine levels). The shared-frames CD is over SGBM and these.

    Raises:
        DatasetError: not a dataset, empty split, a bad sample (unless skip_bad).
        ConfigError / CheckpointError: no checkpoint, or one made for another camera, ROI or input size; an
            `out_dir` holding other files; a `perception` backend that is unknown, already in the table, or
            cannot be built.
        PluginError: a plug-in's infer failed.
    """
    check_replaceable(out_dir, EVAL_FILES, "evaluation")
    root = Path(data_dir)
    if split not in (*SPLITS, "all"):
        raise ConfigError(f"--split {split!r}: choose one of {', '.join(SPLITS)} or all")
    dataset = open_split(root, split, "raise", allow_incomplete)
    if dataset is None:
        raise DatasetError(f"dataset {root}: the {split} split holds no samples")
    calib = dataset.calib
    camera, grid = calib_camera(calib), calib_grid(calib)
    path = Path(checkpoint) if checkpoint is not None else shipped_checkpoint()
    if not path.is_file():
        raise ConfigError(f"checkpoint {path} not found; train one with `simnav train` and export it, or pass "
                          "--checkpoint PATH")
    for backend in perception:
        check_backend(backend)
        if backend in ("sgbm", "stereovoxelnet"):
            raise ConfigError(f"--perception {backend}: already a row of the table; pass plug-ins or oracle")
    if not decoders or set(decoders) - set(DECODERS):
        raise ConfigError(f"--decoders {' '.join(decoders)}: choose one or both of {', '.join(DECODERS)}")
    torch.set_num_threads(threads)
    perceivers: dict[str, Perceiver] = {"sgbm": SgbmPerceiver(grid, sgbm or SgbmConfig())}
    networks: dict[str, StereoVoxelNetPerceiver] = {}
    params = 0
    precision = cfg.perception.feature_precision if cfg is not None else "float32"
    for mode in DECODERS:
        if mode in decoders:
            networks[f"network_{mode}"], params = network_perceiver(path, camera, mode, root, calib, grid, sgbm,
                                                                    precision)
    perceivers.update(networks)
    ckpt_extra = load_checkpoint(path).extra
    renderer_mismatch = renderer_warning(ckpt_extra, calib, path, root)
    if renderer_mismatch:
        log.warning("%s", renderer_mismatch)
    labels = dict(LABELS)
    extra = extra_perceivers(perception, cfg if cfg is not None else SimnavConfig(), calib, camera, grid, threads)
    for key, (label, perceiver) in extra.items():
        perceivers[key], labels[key] = perceiver, label
    prior = fit_prior(root, grid, allow_incomplete, skip_bad)
    if prior is not None:
        perceivers["prior"] = prior
    ids = [dataset.ids[i] for i in subset_indices(len(dataset), num or 0)]
    tallies = {m: MethodTally() for m in perceivers}
    skipped: list[dict[str, str]] = []
    warmed = False
    from tqdm import tqdm

    for sid in tqdm(ids, desc="eval", unit="frame", disable=not progress):
        try:
            frame, gt = load_frame(root, sid, camera, dataset.n_voxels, grid)
        except DatasetError as exc:
            if not skip_bad:
                raise DatasetError(f"{exc} (pass --skip-bad to skip bad samples)") from None
            log.warning("skipping sample %s: %s", sid, exc)
            skipped.append({"id": sid, "error": str(exc)})
            continue
        if not warmed:
            # The first call of each network pays for lazy allocations and kernel selection: not a frame's cost.
            for name in (*networks, *extra):
                perceivers[name].infer(frame, NUM_LEVELS)
            warmed = True
        for name, perceiver in perceivers.items():
            t0 = time.perf_counter()
            pred, record = perceiver.infer(frame, NUM_LEVELS)
            ms = (time.perf_counter() - t0) * 1e3
            tallies[name].add(pred, gt, threshold, ms, record.macs)
    evaluated = len(ids) - len(skipped)
    if evaluated == 0:
        raise DatasetError(f"dataset {root}: no frame of the {split} split could be read; first error: "
                           f"{skipped[0]['error'] if skipped else 'none'}")
    architecture = next(iter(networks.values())).model.config.architecture
    labels = {name: (label.replace("StereoVoxelNet", f"StereoVoxelNet ({architecture})")
                     if name.startswith("network") else label) for name, label in labels.items()}
    methods = {name: {"label": labels[name], **tallies[name].summary(),
                      "parameters": params if name.startswith("network") else None} for name in perceivers}
    shared_counts, shared_cd = shared_frames_cd(tallies, [m for m in IMAGE_METHODS if m in perceivers])
    for name, values in shared_cd.items():
        for level, value in zip(methods[name]["levels"], values, strict=True):
            level["cd_shared_m2"] = value
    if prior is not None:
        methods["prior"]["fit"] = {"train_samples": prior.samples, "fractions": list(prior.fractions),
                                   "train_iou": list(prior.fit_iou)}
    results = {
        "dataset": str(root.resolve()), "split": split, "frames": evaluated, "requested_frames": len(ids),
        "skipped": skipped, "checkpoint": str(path.resolve()),
        "checkpoint_training": {k: ckpt_extra.get(k) for k in ("step", "epoch", "samples_seen", "command")
                                if k in ckpt_extra},
        "renderer": {"dataset": dict(zip(("renderer", "parity"), calib_renderer(calib), strict=True)),
                     "checkpoint_training": [dict(zip(("renderer", "parity"), rp, strict=True))
                                             for rp in trained_renderers(ckpt_extra)],
                     "warning": renderer_mismatch},
        "cd_shared_frames": shared_counts, "threshold": threshold, "threads": threads,
        "feature_precision": precision,
        "sgbm": to_dict(sgbm or SgbmConfig()),
        "perception": {key: {"backend": backend, "options": to_dict(cfg.perception.options) if cfg else {}}
                       for key, backend in zip(extra, perception, strict=True)},
        "machine": {"processor": platform.processor() or platform.machine(), "cpus": torch.get_num_threads(),
                    "torch": torch.__version__, "platform": platform.platform()},
        "conventions": {"iou": "per-sample smoothed IoU (|P and G| + 1) / (|P or G| + 1) of binary grids, mean "
                               "over frames",
                        "cd_m2": "squared NN distances between voxel centres, mean per cloud, both directions "
                                 "summed (m^2); mean over the frames where it is defined (no cloud empty, or both "
                                 "empty = 0)",
                        "cd_shared_m2": "the same CD, mean over the shared frames of each level: ground truth "
                                        "and the clouds of SGBM and both network decoders all non-empty",
                        "macs": "executed conv/linear MACs per frame (simnav.perception.stereovoxelnet.macs); "
                                "SGBM is not counted (N/A as in the paper); a plug-in's are its own count",
                        "ms_per_frame": f"wall time of Perceiver.infer on the CPU with {threads} torch threads, "
                                        "preprocessing included, first network and plug-in call excluded"},
        "methods": methods,
    }
    out = Path(out_dir)
    with replaced_output_dir(out) as staging:
        (staging / "results.json").write_text(json.dumps(results, indent=2, allow_nan=False,
                                                         default=_json_default) + "\n")
        (staging / "results.md").write_text(format_results(results))
    return EvalReport(out, results)


def extra_perceivers(backends: Sequence[str], cfg: SimnavConfig, calib: dict[str, Any], camera: CameraModel,
                     grid: VoxelGridSpec, threads: int) -> dict[str, tuple[str, Perceiver]]:
    """The `--perception` backends, built on the dataset's camera and ROI: {method key: (label, perceiver)}.

    The key is the perceiver's name (made unique, e.g. `stereo_bm`, `stereo_bm_2`), the label names the spec.
    """
    on_dataset = replace(cfg, camera={**{k: getattr(camera, k) for k in ("width_px", "height_px", "fx_px", "fy_px",
                                                                         "cx_px", "cy_px", "baseline_m", "near_m",
                                                                         "far_m")},
                                      "renderer": calib.get("renderer", cfg.camera.renderer)},
                         occupancy={"n_voxels": grid.n_voxels, "voxel_size_m": grid.voxel_size_m,
                                    "x_min_m": grid.x_min_m, "y_min_m": grid.y_min_m, "z_min_m": grid.z_min_m},
                         perception={"threads": threads})
    built: dict[str, tuple[str, Perceiver]] = {}
    for backend in backends:
        perceiver = make_perceiver(replace(on_dataset, perception={"backend": backend}))
        key, n = perceiver.name, 1
        while key in (*LABELS, *built):
            n += 1
            key = f"{perceiver.name}_{n}"
        label = ("Oracle (the stored true depth; reference)" if backend == "oracle"
                 else f"{perceiver.name} (plug-in {backend})")
        built[key] = (label, perceiver)
    return built


def fit_prior(root: Path, grid: VoxelGridSpec, allow_incomplete: bool, skip_bad: bool) -> OccupancyPrior | None:
    """The constant prior of up to PRIOR_SAMPLES train samples; None when the dataset has no train split."""
    train = open_split(root, "train", "raise", allow_incomplete)
    if train is None:
        return None
    pyramids = []
    for i in subset_indices(len(train), PRIOR_SAMPLES):
        try:
            pyramids.append(read_pyramid_npz(root / sample_paths(train.ids[i])["occupancy"], train.n_voxels))
        except DatasetError as exc:
            if not skip_bad:
                raise DatasetError(f"{exc} (pass --skip-bad to skip bad samples)") from None
            log.warning("constant prior: skipping train sample %s: %s", train.ids[i], exc)
    return OccupancyPrior(grid, pyramids) if pyramids else None


def _json_default(value: Any) -> Any:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _fmt(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def format_results(results: dict[str, Any]) -> str:
    """results.md: the Table-III-like comparison, one row per method and level, then the empty-cloud counts."""
    n = results["frames"]
    lines = [f"# Occupancy from stereo: SGBM vs StereoVoxelNet ({results['split']} split, {n} frames)", "",
             f"Dataset `{results['dataset']}`; checkpoint `{results['checkpoint']}`"
             + ("" if results.get("feature_precision", "float32") == "float32"
                else f"; feature convs in {results['feature_precision']}") + ".", "",
             "| Method | Level | Grid | CD (m^2) ↓ | CD, shared frames (m^2) ↓ | IoU ↑ | MACs ↓ | Parameters ↓ | "
             "CPU ms/frame ↓ |",
             "|---|---|---|---|---|---|---|---|---|"]
    for m in results["methods"].values():
        macs = "N/A" if m["macs_per_frame"] is None else f"{m['macs_per_frame'] / 1e9:.2f} G"
        params = "N/A" if m["parameters"] is None else f"{m['parameters'] / 1e6:.2f} M"
        ms = m["ms_per_frame"]
        for lv in m["levels"]:
            g = 8 * 2 ** (lv["level"] - 1)
            first = lv["level"] == 1
            lines.append(f"| {m['label'] if first else ''} | {lv['level']} | {g}^3 | {_fmt(lv['cd_m2'])} | "
                         f"{_fmt(lv['cd_shared_m2'])} | {_fmt(lv['iou'])} | {macs if first else ''} | "
                         f"{params if first else ''} | "
                         f"{(_fmt(ms['median'], 1) + ' (median)') if first else ''} |")
    lines += ["", "Empty point clouds per level (frames): a Chamfer distance is undefined when exactly one cloud is "
              "empty; those frames are left out of the CD mean and counted here.", "",
              "| Method | Level | empty prediction | empty ground truth | both empty | CD undefined | CD frames |",
              "|---|---|---|---|---|---|---|"]
    for m in results["methods"].values():
        for lv in m["levels"]:
            lines.append(f"| {m['label'] if lv['level'] == 1 else ''} | {lv['level']} | {lv['pred_empty']} | "
                         f"{lv['gt_empty']} | {lv['both_empty']} | {lv['cd_undefined']} | {lv['cd_samples']} |")
    c = results["conventions"]
    shared = ", ".join(f"{8 * 2 ** i}^3: {n}" for i, n in enumerate(results["cd_shared_frames"]))
    lines += ["", "Conventions:", f"- IoU: {c['iou']}.", f"- CD: {c['cd_m2']}.",
              f"- CD, shared frames: {c['cd_shared_m2']} (frames per level: {shared}); n/a for the prior where "
              "its cloud is empty on one of them.", f"- MACs: {c['macs']}.",
              f"- CPU ms: {c['ms_per_frame']}; mean and p90 in results.json. Machine: "
              f"{results['machine']['processor']}, torch {results['machine']['torch']}."]
    if results["skipped"]:
        lines += ["", f"Skipped {len(results['skipped'])} bad sample(s):"]
        lines += [f"- {s['id']}: {s['error']}" for s in results["skipped"]]
    return "\n".join(lines) + "\n"
