"""The `stereovoxelnet` perception backend: the network behind the Perceiver interface."""

from __future__ import annotations

import time
from pathlib import Path

import torch

from simnav.allocator import keep_freed_memory
from simnav.config import PerceptionConfig, SgbmConfig, SimnavConfig
from simnav.errors import ConfigError
from simnav.perception.base import check_level
from simnav.perception.stereovoxelnet import (
    CheckpointError,
    StereoVoxelNetConfig,
    input_scale,
    load_checkpoint,
    load_model_config,
    prepare_pair,
)
from simnav.perception.stereovoxelnet.evidence_matcher import EvidenceMatcher
from simnav.perception.stereovoxelnet.lifted import LiftedStereoNet
from simnav.perception.stereovoxelnet.network import Network
from simnav.resources import weights_dir
from simnav.types import CameraModel, ComputeRecord, StereoFrame
from simnav.voxels import NUM_LEVELS, OccupancyPyramid, VoxelGridSpec

#: The shipped checkpoint of each model preset: what `perception.model` runs when `perception.checkpoint` is unset.
SHIPPED_CHECKPOINTS = {"sim": "stereovoxelnet-sim.pt", "lifted": "stereovoxelnet-lifted.pt",
                       "lifted-sgbm": "stereovoxelnet-lifted-sgbm.pt",
                       "lifted-sgbm-half": "stereovoxelnet-lifted-sgbm-half.pt",
                       "lifted-sgbm-fast": "stereovoxelnet-lifted-sgbm-fast.pt",
                       "lifted-sgbm-separable": "stereovoxelnet-lifted-sgbm-separable.pt",
                       "lifted-sgbm-rows": "stereovoxelnet-lifted-sgbm-rows.pt",
                       "lifted-sgbm-free": "stereovoxelnet-lifted-sgbm-free.pt",
                       "lifted-sgbm-narrow": "stereovoxelnet-lifted-sgbm-narrow.pt"}


def shipped_checkpoint(model: str | None = None) -> Path:
    """Path of the shipped checkpoint of a model preset (default: `perception.model`'s default).

    Raises:
        ConfigError: no checkpoint is shipped for that preset.
    """
    name = PerceptionConfig().model if model is None else model
    if name not in SHIPPED_CHECKPOINTS:
        raise ConfigError(f"perception.model: no checkpoint is shipped for preset {name!r} (shipped: "
                          f"{', '.join(SHIPPED_CHECKPOINTS)}); pass --set perception.checkpoint=PATH")
    return weights_dir() / SHIPPED_CHECKPOINTS[name]


def check_geometry(model: StereoVoxelNetConfig, camera: CameraModel, grid: VoxelGridSpec) -> None:
    """Refuse a network whose input size, camera or ROI differ from this run's rig and occupancy grid."""
    _, problems = input_scale(model, camera)
    if model.grid() != grid:
        problems.append(f"ROI {grid} vs {model.grid()}")
    if problems:
        raise ConfigError("stereovoxelnet does not fit this rig: " + "; ".join(problems)
                          + " [config vs network]; use matching camera/occupancy settings or another checkpoint")


class StereoVoxelNetPerceiver:
    """Runs StereoVoxelNet on each frame, decoding only the levels the early-exit policy asks for."""

    name = "stereovoxelnet"

    def __init__(self, model: Network, grid: VoxelGridSpec, sgbm: SgbmConfig | None = None,
                 feature_precision: str = "float32") -> None:
        """Wrap a network for trials.

        Args:
            model: the network, weights loaded.
            grid: the run's ROI.
            sgbm: the SGBM settings of a network with `sgbm_evidence` (None: the defaults).
            feature_precision: float32, or bfloat16 for a lifted network's feature convs
                (`LiftedStereoNet.set_feature_precision`).

        Raises:
            ConfigError: bfloat16 asked of the paper network.
        """
        keep_freed_memory()  # the per-frame tensors are reused instead of page-faulted back (simnav.allocator)
        if feature_precision != "float32":
            if not isinstance(model, LiftedStereoNet):
                raise ConfigError(f"perception.feature_precision={feature_precision} needs a lifted network; "
                                  f"the {model.config.architecture} network runs in float32 only: leave it float32")
            model.set_feature_precision(feature_precision)
        self.model = model.optimize_for_inference()
        self.grid = grid
        self._evidence = EvidenceMatcher(model.config, sgbm) if model.config.sgbm_evidence else None

    @classmethod
    def from_config(cls, cfg: SimnavConfig) -> StereoVoxelNetPerceiver:
        """Load the configured (or shipped) checkpoint for this run's camera and ROI.

        Raises:
            ConfigError / CheckpointError: no checkpoint, or one made for another rig.
        """
        torch.set_num_threads(cfg.perception.threads)
        camera = cfg.camera.model()
        grid = cfg.occupancy.grid()
        path = (Path(cfg.perception.checkpoint) if cfg.perception.checkpoint
                else shipped_checkpoint(cfg.perception.model))
        if not path.is_file():
            raise ConfigError(f"perception.checkpoint: {path} not found; train one with `simnav train` "
                              f"or pass --set perception.checkpoint=PATH")
        expected = load_model_config(cfg.perception.model)
        try:
            checkpoint = load_checkpoint(path, expected_camera=camera, expected_config=expected)
            check_geometry(checkpoint.config, camera, grid)
        except (CheckpointError, ConfigError) as exc:
            # The network is the default backend, so a run on another rig meets this first: name the way out.
            raise type(exc)(f"{exc}; or run without the network: --perception sgbm (or oracle)") from None
        return cls(checkpoint.model, grid, cfg.perception.sgbm, cfg.perception.feature_precision)

    def infer(self, frame: StereoFrame, max_level: int = NUM_LEVELS) -> tuple[OccupancyPyramid, ComputeRecord]:
        """Occupancy of levels 1..max_level from the stereo pair."""
        check_level(max_level)
        t0 = time.perf_counter()
        config = self.model.config
        left, right = prepare_pair(frame.left_rgb, frame.right_rgb, config)
        prep_ms = (time.perf_counter() - t0) * 1e3
        disparity, sgbm_ms, pixel_disparities, pixels = None, {}, 0, 0
        if self._evidence is not None:
            # SGBM on the images the network's evidence comes from (the input area-averaged: EvidenceMatcher).
            t0 = time.perf_counter()
            disparity = torch.from_numpy(self._evidence(frame.left_rgb, frame.right_rgb))[None]
            sgbm_ms = {"sgbm": (time.perf_counter() - t0) * 1e3}
            pixel_disparities, pixels = self._evidence.pixel_disparities, self._evidence.pixels
        out = self.model.infer(left, right, max_level, disparity=disparity) if disparity is not None else \
            self.model.infer(left, right, max_level)
        probabilities = tuple(p[0].numpy() for p in out.probabilities)
        stage_ms = {"preprocess": prep_ms, **sgbm_ms, **out.stage_ms}
        record = ComputeRecord(stage_ms, out.total_macs, tuple(int(a) for a in out.active_voxels), out.level,
                               pixels=pixels, pixel_disparities=pixel_disparities)
        return OccupancyPyramid(self.grid, probabilities), record
