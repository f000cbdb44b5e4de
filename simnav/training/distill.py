"""Feature distillation: a lighter 2D feature extractor taught to reproduce a trained lifted network's features.

`simnav distill-features` starts the student network (a lifted preset that differs from the teacher's config in
`separable_features` only) from the teacher's weights, then trains only the student's feature extractor, so that
on the dataset's images both of its maps equal the teacher's:

    loss = sum over the maps m in (half, quarter) of  mean((student_m - teacher_m)^2) / mean(teacher_m^2)

(each map's squared error relative to its own energy, so the 16-channel half map weighs as much as the quarter map;
0 is a perfect copy, 1 is as far off as all-zero features). Both eyes of every pair are images of the batch. The
rest of the network sees features close to those it was trained on, and an end-to-end fine-tune (`simnav train
--init OUT/student.pt`) then closes the gap. The distillation runs only the 2D extractor, so a step costs a few
per cent of a training step of the whole network.

A run writes OUT/distill-state.pt (student weights, optimizer, step) every `save_every` steps and at the end,
OUT/distill_log.csv, and OUT/student.pt (a weights-only checkpoint of the whole student network). Batches are a
seeded permutation of the train split per epoch (simnav.training.data.EpochBatchSampler), so a run continued with
`--resume` serves the batches it would have served.
"""

from __future__ import annotations

import dataclasses
import io
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from simnav.config import to_dict
from simnav.errors import ConfigError
from simnav.io import atomic_write_bytes
from simnav.perception.stereovoxelnet import CheckpointError, build_model, load_model_config, save_checkpoint
from simnav.perception.stereovoxelnet.checkpoint import load_checkpoint, read_payload, require_keys
from simnav.perception.stereovoxelnet.lifted import LiftedStereoNet
from simnav.training.data import EpochBatchSampler, check_dataset_fits, join_parts, open_split
from simnav.training.state import RUNTIME_FIELDS
from simnav.training.trainer import csv_text

log = logging.getLogger(__name__)

FORMAT = "simnav-distill/1"
STATE_FILE = "distill-state.pt"
STUDENT_FILE = "student.pt"
LOG_FILE = "distill_log.csv"
#: Model config fields in which the student may differ from its teacher.
STUDENT_FIELDS = ("separable_features",)
#: Layers of the feature extractor that `separable_features` leaves as they are (state-dict key prefixes).
SHARED_FEATURE_LAYERS = ("features.stem.0.", "features.half_out.", "features.down.", "features.quarter_out.",
                         "features.half_context.")


@dataclass(frozen=True)
class DistillSettings:
    """How long and how fast the student learns.

    Attributes:
        steps: optimizer steps in total.
        batch_pairs: stereo pairs per step (twice as many images).
        lr: Adam learning rate (cosine decay to a tenth over the run, after `warmup_steps` of linear warm-up).
        warmup_steps: linear warm-up steps.
        save_every: steps between state files.
        seed: batch order seed.
    """

    steps: int = 2000
    batch_pairs: int = 4
    lr: float = 2e-3
    warmup_steps: int = 50
    save_every: int = 200
    seed: int = 0


@dataclass
class DistillResult:
    """What a call did: the steps done in all, the last 50-step mean loss, samples/s of this call, the student."""

    step: int
    loss: float
    images_per_s: float
    student_path: Path


def relative_feature_error(student: tuple[torch.Tensor, ...], teacher: tuple[torch.Tensor, ...]) -> torch.Tensor:
    """Sum over the maps of mean((s - t)^2) / mean(t^2); maps (B, C, h, w) in the same order (the module docstring)."""
    return sum(((s - t) ** 2).mean() / (t ** 2).mean().clamp_min(1e-12) for s, t in zip(student, teacher, strict=True))


def _lr(settings: DistillSettings, step: int) -> float:
    if step < settings.warmup_steps:
        return settings.lr * (step + 1) / settings.warmup_steps
    progress = (step - settings.warmup_steps) / max(1, settings.steps - settings.warmup_steps)
    return settings.lr * (0.1 + 0.9 * 0.5 * (1.0 + math.cos(progress * math.pi)))


def _student(teacher_path: Path, preset: str) -> tuple[LiftedStereoNet, LiftedStereoNet, Any]:
    """(teacher in eval mode, student with the teacher's weights outside the features, camera)."""
    teacher = load_checkpoint(teacher_path)
    if teacher.config.architecture != "lifted":
        raise ConfigError(f"teacher {teacher_path} is a {teacher.config.architecture} network; distillation "
                          f"teaches a lifted network's features (give a lifted checkpoint)")
    student_cfg = load_model_config(preset)
    a, b = to_dict(teacher.config), to_dict(student_cfg)
    diff = [f"{k} {a[k]!r} vs {b[k]!r}" for k in a
            if k not in (*STUDENT_FIELDS, *RUNTIME_FIELDS) and a[k] != b[k]]
    if diff:
        raise ConfigError(f"--model {preset} differs from the teacher's config in more than "
                          f"{', '.join(STUDENT_FIELDS)} ({'; '.join(diff)} [teacher vs student]); give the preset "
                          f"of the teacher with only the feature extractor changed")
    # The student keeps the teacher's decision threshold (folded into its heads) and runs its decoder mode.
    student_cfg = dataclasses.replace(student_cfg, threshold=teacher.config.threshold)
    student = build_model(student_cfg, seed=0)
    # Everything but the changed convs starts as the teacher's: the stem's first conv, the downsampling, the output
    # and context 1x1 convs (and every layer outside the features). All of the extractor then learns; the rest
    # stays the teacher's.
    weights = {k: v for k, v in teacher.model.state_dict().items()
               if not k.startswith("features.") or k.startswith(SHARED_FEATURE_LAYERS)}
    missing, unexpected = student.load_state_dict(weights, strict=False)
    if unexpected or any(not k.startswith("features.") for k in missing):
        raise CheckpointError(f"teacher {teacher_path} weights do not fit the student outside its features")
    return teacher.model.eval(), student, teacher.camera


def distill_features(data: list[Path | str], preset: str, teacher_path: Path | str, out_dir: Path | str,
                     settings: DistillSettings, resume: bool = False, threads: int = 2) -> DistillResult:
    """Teach `preset`'s feature extractor the teacher's features on the train splits of `data`.

    Args:
        data: dataset folders (simnav gen-data) of the teacher's camera and ROI.
        preset: the student's model preset.
        teacher_path: a weights-only checkpoint of a lifted network.
        out_dir: run folder (see the module docstring).
        settings: steps, batch, learning rate.
        resume: continue from OUT/distill-state.pt.
        threads: torch threads.

    Raises:
        ConfigError / CheckpointError / DatasetError: one line naming the problem and the way out.
    """
    torch.set_num_threads(threads)
    out = Path(out_dir)
    state_path = out / STATE_FILE
    if resume and not state_path.is_file():
        raise ConfigError(f"--resume: {state_path} not found; start the run without --resume")
    if not resume and state_path.is_file():
        raise ConfigError(f"{out} already holds a distillation run; continue it with --resume or choose another --out")
    teacher, student, camera = _student(Path(teacher_path), preset)
    size = (student.config.input_width_px, student.config.input_height_px)
    parts = []
    for root in data:
        part = open_split(root, "train", "raise", False, size)
        if part is None:
            raise ConfigError(f"dataset {root}: the train split holds no samples")
        check_dataset_fits(Path(root), part.calib, student.config, preset)
        parts.append(part)
    dataset = join_parts(parts)
    params = list(student.features.parameters())
    optimizer = torch.optim.Adam(params, lr=settings.lr)
    step, rows = 0, []
    if resume:
        payload = read_payload(state_path, "distillation state")
        if not isinstance(payload, dict) or payload.get("format") != FORMAT:
            raise CheckpointError(f"{state_path} is not a {FORMAT} distillation state")
        require_keys(payload, ("features", "optimizer", "step", "settings", "log"), state_path, "distillation state")
        if payload["settings"] != dataclasses.asdict(settings):
            raise ConfigError(f"{state_path} was made with other settings ({payload['settings']}); resume with "
                              f"those, or start a new run in another --out")
        student.features.load_state_dict(payload["features"])
        optimizer.load_state_dict(payload["optimizer"])
        step, rows = int(payload["step"]), list(payload["log"])
    out.mkdir(parents=True, exist_ok=True)
    teacher_features = teacher.features
    student.features.train()
    t_call, images_done = time.perf_counter(), 0
    per_epoch = EpochBatchSampler(len(dataset), settings.batch_pairs, settings.seed, 0).batches_per_epoch
    order: list[int] = []
    while step < settings.steps:
        epoch, batch = divmod(step, per_epoch)
        if batch == 0 or not order:  # each epoch's permutation, drawn once
            order = EpochBatchSampler(len(dataset), settings.batch_pairs, settings.seed, epoch).order()
        start = batch * settings.batch_pairs
        items = [dataset[i] for i in order[start:start + settings.batch_pairs]]
        images = torch.stack([item[eye] for item in items for eye in ("left", "right")])
        if student.config.channels_last:
            images = images.contiguous(memory_format=torch.channels_last)
        t0 = time.perf_counter()
        with torch.no_grad():
            target = teacher_features(images)
        for group in optimizer.param_groups:
            group["lr"] = _lr(settings, step)
        loss = relative_feature_error(student.features(images), target)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        step += 1
        images_done += len(images)
        rows.append({"step": step, "loss": round(float(loss.detach()), 5),
                     "lr": round(optimizer.param_groups[0]["lr"], 7), "step_s": round(time.perf_counter() - t0, 4)})
        if step % settings.save_every == 0 or step == settings.steps:
            _save_state(state_path, student, optimizer, step, settings, rows)
            atomic_write_bytes(out / LOG_FILE, csv_text(list(rows[0]), rows).encode())
            log.info("distill step %d: loss %.4f", step, sum(r["loss"] for r in rows[-50:]) / len(rows[-50:]))
    student.eval()
    student_path = save_checkpoint(out / STUDENT_FILE, student, student.config, camera,
                                   {"distilled_from": str(teacher_path), "distill_steps": step,
                                    "preset": preset})
    recent = rows[-50:]
    return DistillResult(step, sum(r["loss"] for r in recent) / max(1, len(recent)),
                         images_done / max(1e-9, time.perf_counter() - t_call), student_path)


def _save_state(path: Path, student: LiftedStereoNet, optimizer: torch.optim.Optimizer, step: int,
                settings: DistillSettings, rows: list[dict[str, Any]]) -> None:
    buffer = io.BytesIO()
    torch.save({"format": FORMAT, "features": student.features.state_dict(), "optimizer": optimizer.state_dict(),
                "step": step, "settings": dataclasses.asdict(settings), "log": rows}, buffer)
    atomic_write_bytes(path, buffer.getvalue())
