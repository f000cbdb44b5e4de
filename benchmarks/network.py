"""StereoVoxelNet inference time per stage at a model preset: dense vs sparse decoder, eager vs BN-folded.

Random weights; the sparse decoder is driven by ground-truth-like masks (a floor-standing box scene, surface voxels
only) so that its active voxels are realistic. Runs are interleaved; per stage the minimum over the runs is
reported (the least disturbed by other processes on a shared 2-core machine), and the total's median as well.

    python benchmarks/network.py [--model sim] [--repeats 15] [--threads 2] [--train-steps 4]
"""

from __future__ import annotations

import argparse
import logging
import platform
import statistics

import numpy as np
import torch
import torch.nn.functional as F

from simnav.perception.stereovoxelnet import build_model, load_model_config
from simnav.perception.stereovoxelnet.network import STAGES

log = logging.getLogger("benchmarks.network")


def box_scene_masks(seed: int = 0, boxes: int = 8) -> list[torch.Tensor]:
    """Masks for levels 1..3 and the 64^3 grid of a few boxes on a floor (surface voxels only)."""
    rng = np.random.default_rng(seed)
    g = np.zeros((64, 64, 64), bool)
    for _ in range(boxes):
        x0, z0 = rng.integers(0, 56, 2)
        w, d = rng.integers(3, 12, 2)
        h = rng.integers(10, 50)
        g[x0:x0 + w, 64 - h:64, z0:z0 + d] = True
    inner = np.zeros_like(g)
    inner[1:-1, 1:-1, 1:-1] = (g[1:-1, 1:-1, 1:-1] & g[:-2, 1:-1, 1:-1] & g[2:, 1:-1, 1:-1] & g[1:-1, :-2, 1:-1]
                               & g[1:-1, 2:, 1:-1] & g[1:-1, 1:-1, :-2] & g[1:-1, 1:-1, 2:])
    fine = torch.from_numpy(g & ~inner)[None]
    return [F.max_pool3d(fine.float().unsqueeze(1), k).squeeze(1).bool() for k in (8, 4, 2)] + [fine]


def train_step_seconds(cfg, mode: str, masks: list[torch.Tensor], steps: int) -> float:
    """Best wall time of one Adam step (forward, soft-IoU-like loss over all levels, backward) at batch 2."""
    import dataclasses
    import time

    model = build_model(dataclasses.replace(cfg, decoder=mode)).train()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    shape = (2, 3, cfg.input_height_px, cfg.input_width_px)
    left, right = torch.randn(shape), torch.randn(shape)
    targets = [torch.cat([m, m]).float() for m in masks]
    times = []
    for _ in range(steps):
        t0 = time.perf_counter()
        out = model(left, right, masks=[t.bool() for t in targets[:3]] if mode == "sparse" else None)
        pairs = zip(out.probabilities, targets, strict=True)
        loss = sum(1 - ((p * t).sum() + 1) / ((p + t - p * t).sum() + 1) for p, t in pairs)
        opt.zero_grad()
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - t0)
    return min(times[1:] or times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="sim")
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--train-steps", type=int, default=0, help="also time N Adam steps at batch 2 per decoder")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    torch.set_num_threads(args.threads)
    cfg = load_model_config(args.model)
    masks = box_scene_masks()
    occupancy = [float(m.float().mean()) for m in masks]
    shape = (1, 3, cfg.input_height_px, cfg.input_width_px)
    left, right = torch.randn(shape), torch.randn(shape)
    variants = {}
    for folded in (False, True):
        model = build_model(cfg).eval()
        if folded:
            model.optimize_for_inference()
        for mode in ("dense", "sparse"):
            variants[(mode, folded)] = model
    runs: dict[tuple[str, bool], list] = {k: [] for k in variants}
    with torch.inference_mode():
        for _ in range(2):  # warm-up
            for (mode, _f), model in variants.items():
                model.set_decoder_mode(mode)
                model(left, right, masks=masks[:3] if mode == "sparse" else None)
        for _ in range(args.repeats):
            for key, model in variants.items():
                model.set_decoder_mode(key[0])
                runs[key].append(model(left, right, masks=masks[:3] if key[0] == "sparse" else None))
    print(f"## StereoVoxelNet `{args.model}` at {shape[1]}x{shape[2]}x{shape[3]}, batch 1, {args.threads} threads, "
          f"torch {torch.__version__}, {platform.processor() or platform.machine()}")
    print(f"best of {args.repeats} interleaved runs per stage (ms); sparse masks: occupancy per level "
          + ", ".join(f"{o:.1%}" for o in occupancy) + "\n")
    header = "| variant | " + " | ".join(STAGES) + " | sum of best | median total | executed GMACs |"
    print(header)
    print("|" + "---|" * (len(STAGES) + 4))
    for (mode, folded), outs in runs.items():
        best = [min(o.stage_ms.get(s, 0.0) for o in outs) for s in STAGES]
        total = statistics.median(o.total_ms for o in outs)
        print(f"| {mode}{' + BN folded' if folded else ''} | " + " | ".join(f"{b:.1f}" for b in best)
              + f" | {sum(best):.1f} | {total:.1f} | {outs[0].total_macs / 1e9:.3f} |")
    if args.train_steps:
        print("\n| training (batch 2, Adam) | best step s | samples/s |\n|---|---|---|")
        for mode in ("dense", "sparse"):
            best = train_step_seconds(cfg, mode, masks, args.train_steps)
            print(f"| {mode} | {best:.2f} | {2 / best:.2f} |")
    sparse = runs[("sparse", True)][0]
    print(f"\nsparse active voxels per level: {sparse.active_voxels}; decoder MACs per level: "
          + ", ".join(f"{k} {v / 1e6:.1f} M" for k, v in sparse.macs.items() if k.startswith("decoder")))


if __name__ == "__main__":
    main()
