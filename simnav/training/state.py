"""Training checkpoints: everything a killed run needs to continue exactly, and the weights-only export.

A training checkpoint (format "simnav-train/1") is a plain dict that `torch.load(weights_only=True)` accepts:

    model_config, camera         the network's shapes and the rig it is trained for (plain dicts)
    state_dict                   model weights and BatchNorm statistics
    optimizer, scheduler         Adam and LambdaLR state_dicts
    epoch, batch_in_epoch, step  where the sampler stands: the next batch is batch `batch_in_epoch` of `epoch`
    samples_seen, best_val_loss, wall_s
    rng                          torch (and CUDA), numpy and python generator states
    training_config, dataset     the resolved TrainingConfig and the dataset fingerprint (simnav.training.data)
    command, preset, history     how the run was started, its model preset, the last validation results

Files are written through a temporary file and a rename, so a kill while saving leaves the previous checkpoint.
"""

from __future__ import annotations

import io
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from simnav.config import replace, to_dict
from simnav.errors import ConfigError
from simnav.io import atomic_write_bytes
from simnav.perception.stereovoxelnet import CheckpointError, StereoVoxelNetConfig, build_model, save_checkpoint
from simnav.perception.stereovoxelnet.checkpoint import load_checkpoint, read_payload, require_keys
from simnav.training.narrowing import narrow_quarter_weights
from simnav.types import CameraModel

FORMAT = "simnav-train/1"


def rng_state() -> dict[str, Any]:
    """The process-global generator states (torch, CUDA, numpy, python) as checkpoint-safe data.

    simnav itself draws from explicit generators only; the global states are saved so that third-party code
    (and torch's own defaults) continue identically after a resume.
    """
    np_state = np.random.get_state()  # noqa: NPY002 - saving, not drawing
    state: dict[str, Any] = {
        "torch": torch.get_rng_state(),
        "numpy": {"key": torch.from_numpy(np_state[1].astype(np.int64)), "pos": int(np_state[2]),
                  "has_gauss": int(np_state[3]), "cached_gaussian": float(np_state[4])},
        "python": [random.getstate()[0], list(random.getstate()[1]), random.getstate()[2]],
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    """Restore what `rng_state` saved."""
    torch.set_rng_state(state["torch"])
    n = state["numpy"]
    np.random.set_state(("MT19937", n["key"].numpy().astype(np.uint32), n["pos"], n["has_gauss"],  # noqa: NPY002
                         n["cached_gaussian"]))
    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def camera_dict(camera: CameraModel) -> dict[str, float | int]:
    """A CameraModel as plain numbers."""
    return {k: (int(v) if isinstance(v, int) else float(v)) for k, v in camera.as_dict().items()}


def save_training_state(path: Path | str, payload: dict[str, Any]) -> Path:
    """Write a training checkpoint atomically; `payload` holds the keys listed in the module docstring.

    Tensors are moved to the CPU first so a CUDA run's checkpoint loads anywhere.
    """
    path = Path(path)
    data = {"format": FORMAT, **_to_cpu(payload)}
    buffer = io.BytesIO()
    torch.save(data, buffer)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def _to_cpu(value: Any) -> Any:
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().clone()
    if isinstance(value, dict):
        return {k: _to_cpu(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_to_cpu(v) for v in value)
    return value


#: What the trainer and the export read from a training checkpoint.
TRAINING_KEYS = ("model_config", "camera", "state_dict", "optimizer", "scheduler", "epoch", "batch_in_epoch", "step",
                 "samples_seen", "rng", "training_config")


def load_training_state(path: Path | str) -> dict[str, Any]:
    """Read a training checkpoint with the safe unpickler.

    Raises:
        CheckpointError: missing, unreadable, or not a training checkpoint (one line).
    """
    path = Path(path)
    payload = read_payload(path, "training checkpoint")
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        hint = " (a weights-only checkpoint cannot be resumed)" if found == "simnav-stereovoxelnet/1" else ""
        raise CheckpointError(f"{path} is not a {FORMAT} training checkpoint (format {found!r}){hint}")
    require_keys(payload, TRAINING_KEYS, path, "training checkpoint")
    return payload


def stored_model_config(payload: dict[str, Any], path: Path | str) -> StereoVoxelNetConfig:
    """The model config saved in a training checkpoint.

    Raises:
        CheckpointError: the stored config is invalid.
    """
    try:
        return replace(StereoVoxelNetConfig(), **payload["model_config"])
    except (ConfigError, KeyError, TypeError) as exc:
        raise CheckpointError(f"training checkpoint {path} has an invalid model config: {exc}") from None


@dataclass(frozen=True)
class ExportReport:
    """What `export_weights` wrote."""

    path: Path
    size_bytes: int
    step: int
    epoch: int


def export_weights(training_checkpoint: Path | str, path: Path | str,
                   extra: dict[str, Any] | None = None, decision_threshold: float | None = None) -> ExportReport:
    """Write the weights-only checkpoint that perception loads (simnav.perception.stereovoxelnet.save_checkpoint).

    No optimizer or RNG state: fp32 weights of the sim preset are about 15 MB. The training metadata
    (dataset fingerprint, steps, epochs, command, model preset, last validation) goes into `extra`.

    Args:
        training_checkpoint: a "simnav-train/1" file (checkpoints/best.pt or last.pt of a run).
        path: output file, written atomically.
        extra: more metadata to store (JSON-like values).
        decision_threshold: fold this occupancy threshold into the network's heads
            (`LiftedStereoNet.move_decision_threshold`), so the exported network's 0.5 means what the trained
            one's `decision_threshold` meant; recorded in the metadata. Lifted architecture only.

    Raises:
        CheckpointError: the training checkpoint is unreadable or its weights do not fit its config, or a
            decision threshold is asked of an architecture without biased occupancy heads.
    """
    payload = load_training_state(training_checkpoint)
    config = stored_model_config(payload, training_checkpoint)
    model = build_model(config, seed=None)
    try:
        model.load_state_dict(payload["state_dict"])
    except RuntimeError as exc:
        raise CheckpointError(f"{training_checkpoint}: weights do not fit the network: "
                              f"{str(exc).splitlines()[0]}") from None
    calibration = {}
    if decision_threshold is not None:
        if not hasattr(model, "move_decision_threshold"):
            raise CheckpointError(f"--decision-threshold needs the lifted architecture; {training_checkpoint} holds "
                                  f"the {config.architecture} one, whose threshold is the model preset's `threshold`")
        calibration = {"decision_threshold": {"trained_threshold": float(decision_threshold),
                                              "logit_shift": model.move_decision_threshold(decision_threshold)}}
    camera = CameraModel(**payload["camera"])
    metadata = {
        "source": str(Path(training_checkpoint).resolve()),
        "step": int(payload["step"]),
        "epoch": int(payload["epoch"]),
        "samples_seen": int(payload["samples_seen"]),
        "dataset": dict(payload.get("dataset", {})),
        "command": str(payload.get("command", "")),
        "preset": str(payload.get("preset", "")),
        "training_config": dict(payload.get("training_config", {})),
        "best_val_loss": payload.get("best_val_loss"),
        "validation": payload.get("history", {}).get("last_val", {}),
        **calibration,
        **dict(extra or {}),
    }
    out = save_checkpoint(path, model, config, camera, metadata)
    return ExportReport(out, out.stat().st_size, metadata["step"], metadata["epoch"])


# Model config fields that only choose how the weights run; a resumed or initial checkpoint may differ in them.
RUNTIME_FIELDS = ("decoder", "threshold", "channels_last")
#: Model config fields that, turned on, add a branch whose output starts at zero, and that branch's weights: the
#: weights of a model without it start a run with it (`--init`) as the same function, the branch at zero.
GROWTH_FIELDS = {"half_context": "features.half_context.", "level3_half_lift": "fine_lift3.",
                 "sgbm_evidence": "sgbm_evidence", "sgbm_free_space": "sgbm_free"}
#: Model config fields that move where the lifted network samples (or on which image SGBM's evidence is matched),
#: not the shapes of its weights: weights made with one value start a run with another (`--init`; the run
#: fine-tunes them to it), but a run resumes only as it began.
RESAMPLING_FIELDS = ("lift_min_span_px", "sgbm_downsample", "sgbm_row_downsample")
#: Model config fields whose smaller value a run can start from weights made with a larger one (`--init`): the
#: layers they size keep a subset of their channels (simnav.training.narrowing).
NARROWING_FIELDS = ("quarter_channels",)


def check_same_model(stored: StereoVoxelNetConfig, preset: StereoVoxelNetConfig, path: Path | str,
                     use: str = "resume with", grow: bool = False) -> None:
    """Refuse weights made for another model config than the run's preset (runtime fields aside).

    Args:
        stored: the model config the weights were made with.
        preset: the run's model config.
        path: the checkpoint, for the message.
        use: what the message tells the user to do with the preset it was made with.
        grow: also accept weights without a branch of `GROWTH_FIELDS` that the preset turns on, other values
            of `RESAMPLING_FIELDS`, and larger values of `NARROWING_FIELDS` (for `--init`).

    Raises:
        CheckpointError: one line naming the differing fields.
    """
    a, b = to_dict(stored), to_dict(preset)
    diff = [f"{k} {a[k]!r} vs {b[k]!r}" for k in a if k not in RUNTIME_FIELDS and a[k] != b[k]
            and not (grow and ((k in GROWTH_FIELDS and not a[k]) or k in RESAMPLING_FIELDS
                               or (k in NARROWING_FIELDS and a[k] > b[k])))]
    if diff:
        raise CheckpointError(f"checkpoint {path} was trained with another model config ({'; '.join(diff)} "
                              f"[checkpoint vs preset]); {use} the preset it was made with")


def grow_weights(weights: dict[str, torch.Tensor], stored: StereoVoxelNetConfig, preset: StereoVoxelNetConfig
                 ) -> dict[str, torch.Tensor]:
    """`weights` of a `stored` model, completed with the zero-started branches that `preset` adds.

    The branches' weights come from a freshly built `preset` network (zero where the branch adds to a feature),
    so the grown network computes what the stored one did.
    """
    added = [prefix for field, prefix in GROWTH_FIELDS.items() if getattr(preset, field) and not getattr(stored, field)]
    if not added:
        return weights
    fresh = build_model(preset, seed=0).state_dict()
    grown = dict(weights)
    grown.update({k: v for k, v in fresh.items() if k.startswith(tuple(added)) and k not in weights})
    return grown


def load_initial_weights(path: Path | str, model_config: StereoVoxelNetConfig) -> dict[str, torch.Tensor]:
    """The weights a new run starts from (`simnav train --init`): a weights-only checkpoint or a training one.

    Only the weights are taken; the new run has its own optimizer, schedule and step count. Weights of a model
    without a branch of `GROWTH_FIELDS` that the preset turns on start it with that branch at zero. An export
    with a decision threshold folded in (`export_weights`) starts the run from its raw logits, as it was trained.

    Raises:
        CheckpointError: unreadable, neither kind of checkpoint, or made for another model config (one line).
    """
    path = Path(path)
    payload = read_payload(path, "initial weights")
    if isinstance(payload, dict) and payload.get("format") == FORMAT:
        require_keys(payload, ("model_config", "state_dict"), path, "initial weights")
        stored = stored_model_config(payload, path)
        check_same_model(stored, model_config, path, "start from it with", grow=True)
        return _adapted_weights(dict(payload["state_dict"]), stored, model_config)
    loaded = load_checkpoint(path, expected_config=model_config)
    check_same_model(loaded.config, model_config, path, "start from it with", grow=True)
    shift = loaded.extra.get("decision_threshold", {}).get("logit_shift")
    if shift is not None:
        # An export folds its decision threshold into the heads' biases; training goes on from the function the
        # run trained (raw logits), so the shift comes out again.
        with torch.no_grad():
            for head in loaded.model.occupancy_heads():
                head.bias.sub_(float(shift))
    return _adapted_weights(loaded.model.state_dict(), loaded.config, model_config)


def _adapted_weights(weights: dict[str, torch.Tensor], stored: StereoVoxelNetConfig, preset: StereoVoxelNetConfig
                     ) -> dict[str, torch.Tensor]:
    """A `stored` model's weights for a `preset` run: its quarter map narrowed, then its new branches grown."""
    narrowed = narrow_quarter_weights(weights, stored.quarter_channels, preset.quarter_channels, preset.lift_groups)
    return grow_weights(narrowed, stored, preset)
