"""How fast the encoder and decoder learn 8^3 occupancy from a perfect cost volume, per encoder variant.

Diagnoses where StereoVoxelNet's training stalls. The feature extractor and the matching layers are taken out:
each sample's cost volume is replaced by its ground-truth plane targets (`simnav.training.loss.plane_targets` of
the stored disparity: a one- or two-hot vector over the planes per feature pixel), so the encoder sees exactly
where every surface is. The encoder and decoder then train on `--samples` samples (batch 4, Adam at `--lr`, the
level-1 soft-IoU loss alone) and the binarised 8^3 IoU on those same samples is reported every `--every` steps.
As a reference the decoder alone trains on free per-sample latent vectors (what any encoder could at best hand
it). A variant that cannot memorise a few samples from perfect input will not learn the task from images.

    python benchmarks/encoder_capacity.py --data $DATA/sim [--model sim] [--samples 16] [--steps 300]
                                          [--variants free none batch] [--lr 1e-3] [--threads 1]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from common import machine, markdown_table

from simnav.perception.stereovoxelnet import load_model_config
from simnav.perception.stereovoxelnet.blocks import init_weights
from simnav.perception.stereovoxelnet.decoder import OctreeDecoder
from simnav.perception.stereovoxelnet.disparities import plane_disparities
from simnav.perception.stereovoxelnet.encoder import Encoder
from simnav.training.loss import plane_targets, soft_iou
from simnav.training.sim_dataset import SimStereoDataset


def binary_iou(prob: torch.Tensor, target: torch.Tensor) -> float:
    """Mean per-sample IoU of (B, g, g, g) probabilities binarised at 0.5 against a 0/1 target."""
    pred, gt = prob > 0.5, target > 0.5
    union = (pred | gt).flatten(1).sum(1)
    inter = (pred & gt).flatten(1).sum(1)
    return float(torch.where(union > 0, inter / union.clamp(min=1), torch.ones_like(union, dtype=torch.float)).mean())


def run_variant(variant: str, volumes: torch.Tensor, grids: torch.Tensor, steps: int, every: int,
                seed: int, lr: float = 1e-3) -> list[float]:
    """Train one variant; returns the 8^3 IoU on the training samples after every `every` steps."""
    torch.manual_seed(seed)
    n, planes, h, w = volumes.shape
    decoder = OctreeDecoder("dense", 128)
    init_weights(decoder)
    params = list(decoder.parameters())
    if variant == "free":
        latents = torch.nn.Parameter(torch.rand(n, 128))
        params.append(latents)

        def encode(idx: torch.Tensor) -> torch.Tensor:
            return torch.relu(latents[idx])
        encoder = None
    else:
        encoder = Encoder(planes, h, w, 128, norm=variant)
        init_weights(encoder)
        params += list(encoder.parameters())

        def encode(idx: torch.Tensor) -> torch.Tensor:
            return encoder(volumes[idx])
    optimizer = torch.optim.Adam(params, lr=lr)
    rng = np.random.default_rng(seed)
    curve = []
    for step in range(1, steps + 1):
        idx = torch.from_numpy(rng.choice(n, 4, replace=False))
        probs, _ = decoder(encode(idx), 1)
        loss = 1.0 - soft_iou(probs[0], grids[idx])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        if step % every == 0:
            decoder.eval()
            if encoder is not None:
                encoder.eval()
            with torch.no_grad():
                curve.append(binary_iou(decoder(encode(torch.arange(n)), 1)[0][0], grids))
            decoder.train()
            if encoder is not None:
                encoder.train()
    return curve


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, help="a simnav dataset folder (simnav gen-data)")
    parser.add_argument("--model", default="sim", help="model preset: input size and planes")
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--every", type=int, default=100)
    parser.add_argument("--variants", nargs="+", default=["free", "none", "batch"],
                        choices=["free", "none", "batch"])
    parser.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    cfg = load_model_config(args.model)
    planes = plane_disparities(cfg)
    data = SimStereoDataset(args.data, "train", load_depth=True, input_size=(cfg.input_width_px, cfg.input_height_px))
    picks = np.random.default_rng(args.seed).choice(len(data), args.samples, replace=False)
    items = [data[int(i)] for i in picks]
    hw = (cfg.feature_height, cfg.feature_width)
    volumes = torch.cat([plane_targets(item["disparity"][None], planes, hw) for item in items])
    grids = torch.stack([item["voxel_grid"][0] for item in items])
    rows = []
    for variant in args.variants:
        t0 = time.perf_counter()
        curve = run_variant(variant, volumes, grids, args.steps, args.every, args.seed, args.lr)
        name = {"free": "decoder on free latents", "none": "encoder, upstream", "batch": "encoder, norm=batch"}
        rows.append([name[variant], *[f"{v:.3f}" for v in curve], f"{time.perf_counter() - t0:.0f}"])
    print(f"# 8^3 IoU on {args.samples} training samples from ground-truth plane volumes ({args.model} preset, "
          f"{len(planes)} planes, {hw[0]}x{hw[1]}, lr {args.lr:g})\n{machine()}, {args.threads} thread(s)\n")
    steps = [f"step {s}" for s in range(args.every, args.steps + 1, args.every)]
    print(markdown_table(["variant", *steps, "s"], rows))


if __name__ == "__main__":
    main()
