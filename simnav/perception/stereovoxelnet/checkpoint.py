"""Checkpoints that carry their model config and camera, loaded with `torch.load(weights_only=True)`.

Layout (a plain dict, so the safe unpickler accepts it):
    {"format": "simnav-stereovoxelnet/1", "model_config": {...}, "camera": {...}, "state_dict": {...},
     "extra": {...}}
Config and camera are stored as plain dicts of str/int/float/bool; `extra` must hold only such values (plus
lists, dicts and tensors), e.g. epoch, metrics, the dataset name.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from simnav.config import replace, to_dict
from simnav.errors import ConfigError, SimnavError
from simnav.io import staging_file
from simnav.perception.stereovoxelnet.model_config import StereoVoxelNetConfig
from simnav.perception.stereovoxelnet.network import Network, network_class
from simnav.types import CameraModel

FORMAT = "simnav-stereovoxelnet/1"

# Fields that fix the weights' meaning: input size, camera geometry of the cost volume, ROI, planes, widths.
_GEOMETRY_FIELDS = ("architecture", "input_height_px", "input_width_px", "fx_px", "fy_px", "cx_px", "cy_px",
                    "baseline_m", "n_voxels", "voxel_size_m", "x_min_m", "y_min_m", "z_min_m", "alpha",
                    "max_disparity_px", "drop_smallest", "cost_volume", "latent", "encoder_norm", "lift_samples",
                    "lift_groups")
# Camera fields the network depends on (near/far are renderer clip planes).
_CAMERA_FIELDS = ("width_px", "height_px", "fx_px", "fy_px", "cx_px", "cy_px", "baseline_m")


class CheckpointError(SimnavError):
    """A checkpoint cannot be read, or was made for another camera, ROI, input size or architecture."""


@dataclass
class Checkpoint:
    """A loaded checkpoint.

    Attributes:
        model: the network in eval mode, weights loaded.
        config: its model config (the expected config's runtime choices if one was given).
        camera: the camera it was trained for.
        extra: the free-form metadata saved with it.
        path: where it was read from.
    """

    model: Network
    config: StereoVoxelNetConfig
    camera: CameraModel
    extra: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None


def save_checkpoint(path: Path | str, model: Network, config: StereoVoxelNetConfig, camera: CameraModel,
                    extra: dict[str, Any] | None = None) -> Path:
    """Write model weights, model config and camera atomically (temporary file in the same folder, then rename).

    Returns:
        The path written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": FORMAT,
        "model_config": to_dict(config),
        "camera": {k: (float(v) if isinstance(v, float) else int(v)) for k, v in camera.as_dict().items()},
        "state_dict": {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()},
        "extra": dict(extra or {}),
    }
    tmp = staging_file(path.parent, ".tmp-", ".pt")
    try:
        torch.save(payload, tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return math.isclose(float(a), float(b), rel_tol=1e-6, abs_tol=1e-9)
    return a == b


def _diff(stored: dict[str, Any], wanted: dict[str, Any], keys: tuple[str, ...]) -> list[str]:
    return [f"{k} {stored.get(k)!r} vs {wanted.get(k)!r}" for k in keys if not _same(stored.get(k), wanted.get(k))]


def read_payload(path: Path, what: str = "checkpoint") -> Any:
    """Unpickle a checkpoint file safely (`weights_only=True`, tensors on the CPU).

    Raises:
        CheckpointError: the file is missing or cannot be unpickled (one line; `what` names it).
    """
    if not path.is_file():
        raise CheckpointError(f"{what} {path} not found")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unpickling failure means the file is not ours or corrupt
        raise CheckpointError(f"{what} {path} cannot be read ({type(exc).__name__}: {exc})"
                              .splitlines()[0]) from None


#: What a weights-only checkpoint must hold besides its format tag.
CHECKPOINT_KEYS = ("model_config", "camera", "state_dict")


def require_keys(payload: dict[str, Any], keys: tuple[str, ...], path: Path, what: str = "checkpoint") -> None:
    """Refuse a checkpoint whose format tag is right but which lacks a key its loader reads.

    Raises:
        CheckpointError: naming the first missing key (one line).
    """
    missing = [k for k in keys if k not in payload]
    if missing:
        raise CheckpointError(f"{what} {path} has no {missing[0]!r} entry (incomplete or not written by simnav); "
                              f"use a checkpoint that `simnav train` wrote")


def load_checkpoint(path: Path | str, expected_camera: CameraModel | None = None,
                    expected_config: StereoVoxelNetConfig | None = None) -> Checkpoint:
    """Load a checkpoint and check that it fits the camera and model config of this run.

    Args:
        path: checkpoint file.
        expected_camera: the camera of this run; intrinsics, size and baseline must match.
        expected_config: this run's model config; input size, camera focal/baseline, ROI and cost-volume planes
            must match. Its decoder mode (dense <-> sparse), threshold and channels_last are then used.

    Raises:
        CheckpointError: unreadable file, unknown format, or a mismatch (one line naming the differing fields).
    """
    path = Path(path)
    payload = read_payload(path, "checkpoint")
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path} is not a {FORMAT} checkpoint")
    require_keys(payload, CHECKPOINT_KEYS, path)
    try:
        stored = replace(StereoVoxelNetConfig(), **payload["model_config"])
        camera = CameraModel(**payload["camera"])
    except (ConfigError, TypeError) as exc:
        raise CheckpointError(f"checkpoint {path} has an invalid model config or camera: {exc}") from None
    if expected_camera is not None:
        diff = _diff(camera.as_dict(), expected_camera.as_dict(), _CAMERA_FIELDS)
        if diff:
            raise CheckpointError(f"checkpoint {path} was trained for another camera ({'; '.join(diff)} "
                                  f"[checkpoint vs this run]); use a checkpoint for this camera or retrain")
    config = stored
    if expected_config is not None:
        diff = _diff(to_dict(stored), to_dict(expected_config), _GEOMETRY_FIELDS)
        if diff:
            raise CheckpointError(f"checkpoint {path} does not fit this model config ({'; '.join(diff)} "
                                  f"[checkpoint vs this run]); use a matching preset or retrain")
        if (stored.decoder == "straight") != (expected_config.decoder == "straight"):
            raise CheckpointError(f"checkpoint {path} has a {stored.decoder} decoder, which cannot run as "
                                  f"{expected_config.decoder}")
        config = dataclasses.replace(stored, decoder=expected_config.decoder, threshold=expected_config.threshold,
                                     channels_last=expected_config.channels_last)
    model = network_class(config)(config)
    try:
        model.load_state_dict(payload["state_dict"])
    except RuntimeError as exc:
        raise CheckpointError(f"checkpoint {path} weights do not fit the network: "
                              f"{str(exc).splitlines()[0]}") from None
    model.eval()
    return Checkpoint(model, config, camera, dict(payload.get("extra", {})), path)
