r"""An example learned perception plug-in: a small torch stereo network, loaded from a checkpoint you bring.

The network (`TinyStereoNet`, about 7k parameters) is a real, if small, stereo matcher: a shared two-layer conv
feature extractor on each grey image, a correlation cost volume over `max_disparity` disparities, three convs that
aggregate it, and a soft-argmin that gives a sub-pixel disparity per pixel. It runs on the images shrunk by
`scale`; its disparity becomes depth (z = fx b / d) and simnav's own back-projection and voxelisation (the SGBM
backend's helpers) make the occupancy pyramid.

Bring a checkpoint and its camera. A checkpoint is a torch file of plain data (it loads with
`torch.load(..., weights_only=True)`): `{"state_dict": ..., "meta": {"max_disparity", "channels", "hidden",
"scale", "camera": {width_px, height_px, fx_px, fy_px, cx_px, cy_px, baseline_m}}}`. `save_checkpoint` writes it
and, beside it, `<name>.camera.yaml`: a simnav config preset that sets simnav's camera to the one the network was
trained for. Train one on a simnav dataset (read here with numpy, cv2 and json alone, docs/dataset-format.md), then
run it, from the repository root::

    python examples/torch_depth.py train --data DATASET --out my_depth.pt --steps 300
    simnav trial --config my_depth.camera.yaml --set perception.backend=examples.torch_depth:build \
        --set perception.checkpoint=my_depth.pt
    simnav eval --data DATASET --out out/eval --perception examples/torch_depth.py:build \
        --set perception.checkpoint=my_depth.pt

`build` refuses a camera other than the checkpoint's (one line naming the preset to pass); `simnav eval` takes the
camera from the dataset. Your own network fits the same way: load its weights in `build`, run it in `infer`.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
import torch.nn.functional as F
import yaml
from torch import nn

from simnav.config import SimnavConfig, build_config, spec
from simnav.errors import ConfigError
from simnav.perception.base import StageTimer, active_voxels, check_level
from simnav.perception.sgbm import disparity_to_occupancy
from simnav.types import CameraModel, ComputeRecord, StereoFrame
from simnav.voxels import NUM_LEVELS, OccupancyPyramid, VoxelGridSpec

#: The camera fields a checkpoint records and a run must match.
CAMERA_FIELDS = ("width_px", "height_px", "fx_px", "fy_px", "cx_px", "cy_px", "baseline_m")


class TinyStereoNet(nn.Module):
    """Features -> correlation volume -> aggregation -> soft-argmin disparity (px at the network's resolution).

    Args:
        max_disparity: disparities searched, 0..max_disparity-1 (px at the network's resolution).
        channels: feature channels.
        hidden: channels of the aggregation convs.
    """

    def __init__(self, max_disparity: int = 16, channels: int = 8, hidden: int = 16) -> None:
        super().__init__()
        self.max_disparity = max_disparity
        self.features = nn.Sequential(nn.Conv2d(1, channels, 3, padding=1), nn.ReLU(),
                                      nn.Conv2d(channels, channels, 3, padding=1))
        self.aggregate = nn.Sequential(nn.Conv2d(max_disparity, hidden, 3, padding=1), nn.ReLU(),
                                       nn.Conv2d(hidden, hidden, 3, padding=1), nn.ReLU(),
                                       nn.Conv2d(hidden, max_disparity, 3, padding=1))
        self.gain = nn.Parameter(torch.tensor(10.0))  # sharpness of the raw matching scores

    def forward(self, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
        """(B, 1, h, w) grey images in [0, 1] -> (B, h, w) disparity of the left image (px)."""
        fl = F.normalize(self.features(left), dim=1)
        fr = F.normalize(self.features(right), dim=1)
        volume = correlation(fl, fr, self.max_disparity)
        probabilities = torch.softmax(self.gain * volume + self.aggregate(volume), dim=1)
        candidates = torch.arange(self.max_disparity, dtype=left.dtype, device=left.device).view(1, -1, 1, 1)
        return (probabilities * candidates).sum(dim=1)

    def macs(self, height: int, width: int) -> int:
        """Multiply-accumulates of one forward pass on an (height, width) pair: convs and the correlation."""
        convs = sum(m.in_channels * m.out_channels * m.kernel_size[0] * m.kernel_size[1]
                    for m in self.aggregate if isinstance(m, nn.Conv2d))
        features = sum(m.in_channels * m.out_channels * m.kernel_size[0] * m.kernel_size[1]
                       for m in self.features if isinstance(m, nn.Conv2d))
        channels = self.features[-1].out_channels
        return height * width * (2 * features + self.max_disparity * channels + convs)


def correlation(fl: torch.Tensor, fr: torch.Tensor, max_disparity: int) -> torch.Tensor:
    """(B, C, h, w) left and right features -> (B, D, h, w) mean feature products at disparities 0..D-1.

    A left pixel (v, u) at disparity d matches the right pixel (v, u - d); where u < d there is none (0).
    """
    b, _, h, w = fl.shape
    volume = fl.new_zeros(b, max_disparity, h, w)
    for d in range(max_disparity):
        volume[:, d, :, d:] = (fl[..., d:] * fr[..., :w - d]).mean(dim=1)
    return volume


def grey_tensor(rgb: np.ndarray, scale: int) -> torch.Tensor:
    """(H, W, 3) uint8 RGB -> (1, 1, H/scale, W/scale) float32 grey in [0, 1], area-averaged."""
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    if scale > 1:
        grey = cv2.resize(grey, (grey.shape[1] // scale, grey.shape[0] // scale), interpolation=cv2.INTER_AREA)
    return torch.from_numpy(grey.astype(np.float32) / 255.0)[None, None]


# -----------------------------------------------------------------------------------------------------------
# Checkpoints
# -----------------------------------------------------------------------------------------------------------


def camera_dict(camera: CameraModel) -> dict[str, float]:
    """The camera fields a checkpoint records."""
    return {k: float(getattr(camera, k)) for k in CAMERA_FIELDS}


def save_checkpoint(path: Path, model: TinyStereoNet, camera: dict[str, float], scale: int) -> Path:
    """Write the checkpoint and `<name>.camera.yaml` (the simnav camera preset) beside it; returns the preset path."""
    path = Path(path)
    meta = {"max_disparity": model.max_disparity, "channels": model.features[-1].out_channels,
            "hidden": model.aggregate[0].out_channels, "scale": scale, "camera": dict(camera)}
    torch.save({"state_dict": model.state_dict(), "meta": meta}, path)
    preset = path.with_suffix(".camera.yaml")
    fields = {k: int(v) if k in ("width_px", "height_px") else float(v) for k, v in camera.items()}
    preset.write_text(f"# The camera {path.name} was trained for: pass it as --config {preset.name}\n"
                      + yaml.safe_dump({"camera": fields}, sort_keys=False))
    return preset


def load_checkpoint(path: Path) -> tuple[TinyStereoNet, dict[str, Any]]:
    """The network of a checkpoint, in eval mode, and its meta data.

    Raises:
        ConfigError: the file is missing or is not such a checkpoint.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"perception.checkpoint: {path} not found")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
        meta = data["meta"]
        model = TinyStereoNet(int(meta["max_disparity"]), int(meta["channels"]), int(meta["hidden"]))
        model.load_state_dict(data["state_dict"])
    except (KeyError, TypeError, RuntimeError, ValueError) as exc:
        raise ConfigError(f"perception.checkpoint: {path} is not a torch_depth checkpoint "
                          f"({type(exc).__name__})") from None
    return model.eval(), meta


# -----------------------------------------------------------------------------------------------------------
# The plug-in
# -----------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TorchDepthSettings:
    """`perception.options.<name>` of this plug-in."""

    max_depth_m: float = spec(20.0, gt=0.0, doc="points farther than this are dropped (m)")
    min_disparity_px: float = spec(0.5, ge=0.0, doc="disparities below this (full-resolution px) are invalid")


class TorchDepthPerceiver:
    """TinyStereoNet disparity -> depth -> voxels of the ROI (a simnav Perceiver); the same cost at every level."""

    name = "torch_depth"

    def __init__(self, model: TinyStereoNet, scale: int, grid: VoxelGridSpec, settings: TorchDepthSettings) -> None:
        self.model = model
        self.scale = scale
        self.grid = grid
        self.settings = settings

    def disparity(self, frame: StereoFrame) -> np.ndarray:
        """(H, W) float32 disparity of the left image at full resolution (px)."""
        with torch.inference_mode():
            small = self.model(grey_tensor(frame.left_rgb, self.scale), grey_tensor(frame.right_rgb, self.scale))
        h, w = frame.left_rgb.shape[:2]
        return cv2.resize(small[0].numpy(), (w, h), interpolation=cv2.INTER_LINEAR) * self.scale

    def infer(self, frame: StereoFrame, max_level: int = NUM_LEVELS) -> tuple[OccupancyPyramid, ComputeRecord]:
        """Occupancy of levels 1..max_level in the left camera frame over the ROI, and what it cost."""
        check_level(max_level)
        timer = StageTimer()
        with timer.stage("network"):
            disparity = self.disparity(frame)
        with timer.stage("voxelize"):
            disparity[disparity < self.settings.min_disparity_px] = -1.0
            pyramid = disparity_to_occupancy(disparity, frame.camera, self.grid, self.settings.max_depth_m,
                                             max_level)
        h, w = frame.left_rgb.shape[:2]
        macs = self.model.macs(h // self.scale, w // self.scale)
        return pyramid, ComputeRecord(timer.stage_ms, macs, active_voxels(pyramid), max_level)


def check_camera(camera: CameraModel, trained: dict[str, float], checkpoint: Path) -> None:
    """Refuse a run camera other than the one the checkpoint was trained for (one line naming the preset)."""
    differing = [f"{k} {getattr(camera, k):g} (trained {trained[k]:g})" for k in CAMERA_FIELDS
                 if not math.isclose(getattr(camera, k), trained[k], rel_tol=1e-6, abs_tol=1e-9)]
    if differing:
        preset = Path(checkpoint).with_suffix(".camera.yaml")
        raise ConfigError(f"camera: {Path(checkpoint).name} was trained for another camera: {', '.join(differing)}; "
                          f"pass --config {preset}")


def build(cfg: SimnavConfig) -> TorchDepthPerceiver:
    """The plug-in's entry point: the network of `perception.checkpoint`, on the config's camera and ROI."""
    if cfg.perception.checkpoint is None:
        raise ConfigError("perception.checkpoint: examples/torch_depth.py needs one: train it with `python "
                          "examples/torch_depth.py train --data DATASET --out my_depth.pt`, then pass --set "
                          "perception.checkpoint=my_depth.pt --config my_depth.camera.yaml")
    settings = build_config(TorchDepthSettings, dict(cfg.perception.options), "perception.options.")
    model, meta = load_checkpoint(Path(cfg.perception.checkpoint))
    check_camera(cfg.camera.model(), meta["camera"], Path(cfg.perception.checkpoint))
    torch.set_num_threads(cfg.perception.threads)
    return TorchDepthPerceiver(model, int(meta["scale"]), cfg.occupancy.grid(), settings)


# -----------------------------------------------------------------------------------------------------------
# Training on a simnav dataset (its files read directly: docs/dataset-format.md)
# -----------------------------------------------------------------------------------------------------------


def read_split(root: Path, split: str) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(left RGB uint8, right RGB uint8, disparity float32 px with 0 = invalid) of every sample a list file names."""
    samples = []
    for line in (Path(root) / f"{split}.txt").read_text().split("\n"):
        if not line.strip():
            continue
        left, right, disparity = (Path(root) / p for p in line.split())
        pair = [cv2.cvtColor(cv2.imread(str(p), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB) for p in (left, right)]
        d = cv2.imread(str(disparity), cv2.IMREAD_UNCHANGED).astype(np.float32) / 256.0
        samples.append((pair[0], pair[1], d))
    return samples


def dataset_camera(root: Path) -> dict[str, float]:
    """The camera fields of a dataset's calib.json."""
    camera = json.loads((Path(root) / "calib.json").read_text())["camera"]
    return {k: float(camera[k]) for k in CAMERA_FIELDS}


def network_batch(samples: list[tuple[np.ndarray, np.ndarray, np.ndarray]], scale: int, max_disparity: int
                  ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Samples at the network's resolution: grey pairs, target disparity and where it is valid.

    Returns:
        Left and right (N, 1, h, w) grey in [0, 1]; the target (N, h, w), every scale-th pixel of the stored
        disparity in the network's px; the mask (N, h, w) of targets known and inside the search range.
    """
    lefts = torch.cat([grey_tensor(s[0], scale) for s in samples])
    rights = torch.cat([grey_tensor(s[1], scale) for s in samples])
    h, w = lefts.shape[-2:]
    target = torch.from_numpy(np.stack([s[2][::scale, ::scale][:h, :w] for s in samples]) / scale)
    return lefts, rights, target, (target > 0) & (target < max_disparity - 1)


def end_point_error(model: TinyStereoNet, samples: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
                    scale: int) -> float:
    """Mean absolute disparity error (full-resolution px) over the valid target pixels of `samples`."""
    lefts, rights, target, valid = network_batch(samples, scale, model.max_disparity)
    with torch.no_grad():
        return float((model(lefts, rights) - target)[valid].abs().mean()) * scale


def train(data_dir: Path, out: Path, steps: int = 300, scale: int = 2, max_disparity: int | None = None,
          seed: int = 0, lr: float = 3e-3, batch: int = 4, threads: int = 1) -> dict[str, float]:
    """Train TinyStereoNet on a dataset's train split; writes the checkpoint and its camera preset.

    Args:
        data_dir: a simnav dataset.
        out: the checkpoint to write (`<out>.camera.yaml` goes beside it).
        steps: optimiser steps.
        scale: the network runs on images shrunk by this factor.
        max_disparity: disparities searched at the network's resolution; default: enough for 0.3 m.
        seed: seeds the initial weights and the batches.
        lr: Adam learning rate.
        batch: samples per step.
        threads: torch threads (on a shared machine more threads than free cores make each step far slower).

    Returns:
        The mean end-point error (px, full resolution) on the train samples before and after, and the wall time.
    """
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    rng = np.random.default_rng(seed)
    camera = dataset_camera(data_dir)
    if max_disparity is None:
        max_disparity = int(math.ceil(camera["fx_px"] * camera["baseline_m"] / 0.3 / scale))
    samples = read_split(data_dir, "train")
    if not samples:
        raise ValueError(f"{data_dir}: the train split is empty")
    lefts, rights, target, valid = network_batch(samples, scale, max_disparity)
    model = TinyStereoNet(max_disparity)
    optimiser = torch.optim.Adam(model.parameters(), lr=lr)
    before = end_point_error(model, samples, scale)
    start = time.perf_counter()
    for _ in range(steps):
        pick = torch.from_numpy(rng.choice(len(samples), size=min(batch, len(samples)), replace=False))
        prediction = model(lefts[pick], rights[pick])
        loss = F.smooth_l1_loss(prediction[valid[pick]], target[pick][valid[pick]])
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    wall_s = time.perf_counter() - start
    model.eval()
    save_checkpoint(out, model, camera, scale)
    return {"epe_before_px": before, "epe_after_px": end_point_error(model, samples, scale), "train_s": wall_s}


def main() -> None:
    """`python examples/torch_depth.py train --data DATASET --out CKPT [--steps N]`."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    tr = sub.add_parser("train", help="train on a simnav dataset's train split")
    tr.add_argument("--data", required=True, help="a simnav dataset folder (simnav gen-data)")
    tr.add_argument("--out", required=True, help="the checkpoint to write; <name>.camera.yaml goes beside it")
    tr.add_argument("--steps", type=int, default=300)
    tr.add_argument("--scale", type=int, default=2, help="the network runs on images shrunk by this factor")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--threads", type=int, default=1, help="torch threads")
    args = parser.parse_args()
    report = train(Path(args.data), Path(args.out), steps=args.steps, scale=args.scale, seed=args.seed,
                   threads=args.threads)
    print(f"wrote {args.out} and {Path(args.out).with_suffix('.camera.yaml')}: train end-point error "
          f"{report['epe_before_px']:.2f} -> {report['epe_after_px']:.2f} px in {report['train_s']:.0f} s")


if __name__ == "__main__":
    main()
