"""How much SGBM's points can add to the network: rule-based unions of the two, scored per frame at 64^3.

Before training a network that takes SGBM's evidence (`sgbm_evidence`, preset `lifted-sgbm`), this measures the
room there is, with no training: on stored frames it runs the network (sparse decoder) and the SGBM pipeline and
scores, with `simnav eval`'s per-frame smoothed IoU at 64^3 (mean over frames):
- the network alone and SGBM alone;
- SGBM's voxels below the network's occupied 32^3 (or 16^3) voxels: SGBM's precision where the network's coarse
  levels, which SGBM's phantoms do not fool, say there is something;
- the network's voxels or those (the union);
- SGBM's voxels next to (26-neighbourhood) the network's 64^3 voxels, and the union with the network's.

    python benchmarks/sgbm_union.py --data $DATA/sim-fresh --split all [--num 480] [--checkpoint CKPT]
"""

from __future__ import annotations

import argparse

import numpy as np
from common import add_split_arguments, exit_code, machine, markdown_table, sparse_network_on_split
from tqdm import tqdm

from simnav.config import SgbmConfig
from simnav.perception.metrics import smoothed_iou
from simnav.perception.sgbm import SgbmPerceiver
from simnav.training.data import subset_indices
from simnav.training.evaluate import load_frame
from simnav.voxels import NUM_LEVELS


def upsample(grid: np.ndarray, factor: int) -> np.ndarray:
    """Each voxel of a (g, g, g) grid repeated into its factor^3 children."""
    return grid.repeat(factor, 0).repeat(factor, 1).repeat(factor, 2)


def dilate(grid: np.ndarray) -> np.ndarray:
    """A bool (g, g, g) grid grown by its 26-neighbourhood (no wrap-around at the borders)."""
    g = grid.shape[0]
    padded = np.pad(grid, 1)
    out = np.zeros_like(grid)
    for dx in range(3):
        for dy in range(3):
            for dz in range(3):
                out |= padded[dx:dx + g, dy:dy + g, dz:dz + g]
    return out


def combinations(net: dict[int, np.ndarray], sgbm: np.ndarray) -> dict[str, np.ndarray]:
    """The scored 64^3 grids from the network's binary levels {level: grid} and SGBM's 64^3 grid."""
    below32 = sgbm & upsample(net[3], 2)
    near64 = sgbm & dilate(net[4])
    return {
        "network": net[4],
        "SGBM": sgbm,
        "SGBM below the network's 32^3": below32,
        "SGBM below the network's 16^3": sgbm & upsample(net[2], 4),
        "network or SGBM below its 32^3": net[4] | below32,
        "SGBM next to the network's 64^3": near64,
        "network or SGBM next to its 64^3": net[4] | near64,
    }


def main(argv: list[str] | None = None) -> int:
    return exit_code(run, argv)


def run(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_split_arguments(parser, "test")
    args = parser.parse_args(argv)
    dataset, camera, grid, checkpoint, network = sparse_network_on_split(args)
    sgbm = SgbmPerceiver(grid, SgbmConfig())
    scores: dict[str, list[float]] = {}
    ids = [dataset.ids[i] for i in subset_indices(len(dataset), args.num)]
    for sid in tqdm(ids, unit="frame", desc="frames", leave=False):
        frame, gt = load_frame(dataset.root, sid, camera, dataset.n_voxels, grid)
        net_pyramid, _ = network.infer(frame, NUM_LEVELS)
        sgbm_pyramid, _ = sgbm.infer(frame, NUM_LEVELS)
        net = {level: net_pyramid.binary(level) for level in range(1, NUM_LEVELS + 1)}
        truth = gt.binary(NUM_LEVELS)
        for name, pred in combinations(net, sgbm_pyramid.binary(NUM_LEVELS)).items():
            scores.setdefault(name, []).append(smoothed_iou(pred, truth))
    print(f"machine: {machine()}")
    print(f"data: {args.data} ({args.split}, {len(ids)} frames); checkpoint {checkpoint}")
    base = float(np.mean(scores["SGBM"]))
    rows = [(name, f"{np.mean(v):.3f}", f"{np.mean(v) / base:.2f}x") for name, v in scores.items()]
    print(markdown_table(("64^3 voxels", "IoU (mean per frame)", "IoU / SGBM's"), rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
