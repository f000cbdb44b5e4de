"""Training throughput of StereoVoxelNet: samples per second of `simnav.training.train_step` per batch size.

Measures what `simnav train` does per step (forward with ground-truth masks for the sparse decoder, the weighted
soft-IoU loss, backward, Adam), on real samples of a dataset (`--data`, its first train samples) or, without one,
on random images with a box-scene ground truth. Data loading is not included (the trainer overlaps it with a
worker process). Per configuration the median step time over `--steps` steps after one warm-up step is reported.
With a frozen front end (`--front-ends frozen`, `simnav train --set freeze_front_end=true`) the step trains the
encoder and decoder alone on the batch's cost volumes, computed once beforehand as the run's volume cache holds
them (reading the cache is not timed either).

    python benchmarks/train.py [--model sim] [--data $DATA/sim] [--batch-sizes 1 2 4] [--steps 4]
                               [--front-ends trained frozen] [--threads 2] [--decoders sparse dense]
                               [--no-deterministic] [--tiny]
    python benchmarks/train.py --model lifted --training lifted --data $DATA/sim --batch-sizes 4 8
    python benchmarks/train.py --model lifted-sgbm --training lifted --data $DATA/sim --batch-sizes 4

The lifted architecture has one stage (end to end: no front end to freeze); its loss options (per-sample IoU,
band weights, the matching-volume plane loss) come from the training preset as in `simnav train`.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import sys
import time
from typing import NoReturn

import torch
from common import machine, markdown_table
from network import box_scene_masks

from simnav.perception.stereovoxelnet import StereoVoxelNetConfig, build_model, load_model_config
from simnav.training import TrainingConfig, load_training_config, train_step
from simnav.training.trainer import loss_options
from simnav.training.volume_cache import front_end_parameters

log = logging.getLogger("benchmarks.train")


def synthetic_batch(batch_size: int, height: int, width: int, seed: int = 0) -> dict[str, object]:
    """Random normalised images and a box-scene pyramid (surface voxels) per sample."""
    gen = torch.Generator().manual_seed(seed)
    grids = [box_scene_masks(seed + b) for b in range(batch_size)]
    return {"id": [str(b) for b in range(batch_size)],
            "left": torch.randn(batch_size, 3, height, width, generator=gen),
            "right": torch.randn(batch_size, 3, height, width, generator=gen),
            "voxel_grid": [torch.cat([g[level] for g in grids]).float() for level in range(4)]}


def dataset_batch(root: str, batch_size: int, cfg: StereoVoxelNetConfig) -> dict[str, object]:
    """The first `batch_size` train samples of a dataset (read while incomplete too), with disparity maps.

    A network with `sgbm_evidence` also gets SGBM's disparity of each pair (computed by the loader, untimed).
    """
    from simnav.perception.stereovoxelnet.evidence_matcher import EvidenceMatcher
    from simnav.training.sim_dataset import SimStereoDataset

    data = SimStereoDataset(root, "train", allow_incomplete=True, input_size=(cfg.input_width_px, cfg.input_height_px),
                            load_depth=True, evidence=EvidenceMatcher(cfg) if cfg.sgbm_evidence else None)
    return torch.utils.data.default_collate([data[i] for i in range(batch_size)])


def measure(preset: str, batch: dict[str, object], decoder: str, steps: int, training: TrainingConfig,
            frozen: bool = False) -> list[float]:
    """Step times (s) of `steps` optimizer steps after one warm-up step, as `training` trains.

    `frozen`: the front end is fixed and the steps see the batch's cost volumes instead of its images.
    """
    model = build_model(load_model_config(preset), seed=0)
    model.set_decoder_mode(decoder)
    model.decoder.union_with_predictions = training.train_masks == "union"
    model.train()
    plane_weight = training.plane_loss_weight if "disparity" in batch and not frozen else 0.0
    if frozen:
        for p in front_end_parameters(model):
            p.requires_grad_(False)
        with torch.inference_mode():
            volume = model.eval().front_end(batch["left"], batch["right"])
        model.train()
        batch = {"id": batch["id"], "volume": volume.clone(), "voxel_grid": batch["voxel_grid"]}
    optimizer = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=1e-3)
    times = []
    for i in range(steps + 1):
        t0 = time.perf_counter()
        train_step(model, optimizer, batch, training.level_weights, torch.device("cpu"), plane_weight=plane_weight,
                   **loss_options(training, model.config.grid()))
        if i:
            times.append(time.perf_counter() - t0)
    return times


def bad_input(message: str) -> NoReturn:
    """One line on stderr and exit code 2, as the CLI answers bad input."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def run(preset: str, data: str | None, batch_sizes: list[int], decoders: list[str], steps: int,
        training: TrainingConfig, front_ends: list[str]) -> list[list[object]]:
    """One table row per (front end, decoder, batch size)."""
    cfg = load_model_config(preset)
    rows: list[list[object]] = []
    if cfg.architecture == "lifted" and "frozen" in front_ends:
        bad_input("the lifted architecture trains end to end; use --front-ends trained")
    if cfg.sgbm_evidence and not data:
        bad_input(f"{preset} takes SGBM's disparity of real pairs; pass --data DIR")
    for front_end in front_ends:
        for decoder in decoders:
            for bs in batch_sizes:
                batch = (dataset_batch(data, bs, cfg) if data else
                         synthetic_batch(bs, cfg.input_height_px, cfg.input_width_px))
                times = measure(preset, batch, decoder, steps, training, frozen=front_end == "frozen")
                med = statistics.median(times)
                rows.append([preset, f"{cfg.input_width_px}x{cfg.input_height_px}", front_end, decoder, bs,
                             f"{med:.3f}", f"{min(times):.3f}", f"{bs / med:.2f}"])
                log.info("%s %s %s batch %d: %.3f s/step", preset, front_end, decoder, bs, med)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="sim")
    parser.add_argument("--data", default=None, help="dataset folder for real samples (default: synthetic)")
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[1, 2, 4])
    parser.add_argument("--decoders", nargs="+", default=["sparse"], choices=("sparse", "dense"))
    parser.add_argument("--steps", type=int, default=4)
    parser.add_argument("--front-ends", nargs="+", default=["trained"], choices=("trained", "frozen"),
                        help="frozen: encoder and decoder alone on cached cost volumes (freeze_front_end)")
    parser.add_argument("--training", default="sim",
                        help="training preset whose plane loss and mask gating are timed (plane loss: --data only)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--no-deterministic", action="store_true",
                        help="torch's default kernels (simnav train uses deterministic ones)")
    parser.add_argument("--tiny", action="store_true", help="also the tiny preset (synthetic data)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    torch.set_num_threads(args.threads)
    torch.use_deterministic_algorithms(not args.no_deterministic, warn_only=True)
    training = load_training_config([args.training])
    rows = run(args.model, args.data, args.batch_sizes, args.decoders, args.steps, training, args.front_ends)
    if args.tiny:
        rows += run("tiny", None, args.batch_sizes, args.decoders, args.steps, training, args.front_ends)
    print(f"Training throughput ({machine()}; deterministic kernels: {not args.no_deterministic}; "
          f"data: {args.data or 'synthetic'}; training preset {args.training}: plane loss weight "
          f"{training.plane_loss_weight if args.data else 0.0:g}, {training.train_masks} gating; "
          f"median of {args.steps} steps after a warm-up)\n")
    print(markdown_table(["preset", "input", "front end", "decoder", "batch", "s/step (median)", "s/step (best)",
                          "samples/s"], rows))


if __name__ == "__main__":
    main()
