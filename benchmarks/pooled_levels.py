"""How far a coarse level could get from the finer ones: each level's prediction pooled to every coarser grid.

A voxel of a coarse level is occupied when any voxel of the finest grid inside it is (simnav.voxels), so the
finer predictions, pooled by "any child occupied", are predictions of the coarse levels too. This scores them as
such: for every pair of levels (coarse k <= fine l), the mean per-frame smoothed IoU of level l's binary
prediction pooled to level k's grid, against level k's ground truth, beside SGBM's level k. The diagonal is the
network's own level (what `simnav eval` reports). A coarse level whose column stays low all the way down is
limited by what the network sees, not by its coarse head: a better 8^3 head alone cannot pass the best entry of
its row. One decode at full depth per frame, the shipped sparse decoder (each level's output as early exit at that
level would give it; the finer levels are gated by the coarser ones as they are deployed).

    python benchmarks/pooled_levels.py --data $DATA/sim [--split test] [--num 300] [--checkpoint CKPT]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from common import add_split_arguments, exit_code, machine, markdown_table, sparse_network_on_split
from tqdm import tqdm

from simnav.config import SgbmConfig
from simnav.perception.metrics import smoothed_iou
from simnav.perception.sgbm import SgbmPerceiver
from simnav.training.data import subset_indices
from simnav.training.evaluate import load_frame
from simnav.voxels import NUM_LEVELS, max_pool


def main(argv: list[str] | None = None) -> int:
    return exit_code(run, argv)


def run(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_split_arguments(parser, "test")
    args = parser.parse_args(argv)
    dataset, camera, grid, checkpoint, network = sparse_network_on_split(args)
    sgbm = SgbmPerceiver(grid, SgbmConfig())  # simnav eval's SGBM row: the default settings
    # [coarse level k, fine level l]: IoU sums of level l pooled to level k (k <= l); [k]: SGBM's level k
    iou = np.zeros((NUM_LEVELS, NUM_LEVELS))
    sgbm_iou = np.zeros(NUM_LEVELS)
    ids = [dataset.ids[i] for i in subset_indices(len(dataset), args.num)]
    for sid in tqdm(ids, desc="frames", unit="frame"):
        frame, gt = load_frame(dataset.root, sid, camera, dataset.n_voxels, grid)
        pred, _ = network.infer(frame, NUM_LEVELS)
        classical, _ = sgbm.infer(frame, NUM_LEVELS)
        for k in range(1, NUM_LEVELS + 1):
            truth = gt.binary(k)
            sgbm_iou[k - 1] += smoothed_iou(classical.binary(k), truth)
            for fine in range(k, NUM_LEVELS + 1):
                iou[k - 1, fine - 1] += smoothed_iou(max_pool(pred.binary(fine), 2 ** (fine - k)), truth)
    n = len(ids)
    sizes = [grid.level_size(level) for level in range(1, NUM_LEVELS + 1)]
    print(f"machine: {machine()}")
    # Names, not paths: the table is pasted into the docs as printed.
    print(f"data: {Path(args.data).name} ({args.split}, {n} frames); checkpoint {Path(checkpoint).name}; sparse "
          "decoder\n")
    header = ["scored at", "SGBM", *(f"from {g}^3" for g in sizes), "best / SGBM"]
    rows = []
    for k in range(NUM_LEVELS):
        cells = [f"{iou[k, fine] / n:.3f}" if fine >= k else "" for fine in range(NUM_LEVELS)]
        best = iou[k, k:].max() / n
        rows.append([f"{sizes[k]}^3", f"{sgbm_iou[k] / n:.3f}", *cells, f"{best / (sgbm_iou[k] / n):.2f}x"])
    print(markdown_table(header, rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
