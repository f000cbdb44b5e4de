"""Occupancy threshold of the sparse network: IoU and Chamfer distance per level as the threshold varies.

The threshold decides twice in the sparse decoder: which voxels of a level are occupied (binarising) and which
voxels' children the next level computes (gating), so a lower one can recover fine-level voxels that a coarse,
unsure prediction prunes. Choose it on the validation split, then check it once on the test split with
`simnav eval`. Scores are per-frame means as `simnav eval` reports them; "empty" counts frames whose 64^3
prediction holds no voxel (their Chamfer distance is undefined and left out of the mean).

    python benchmarks/threshold.py --data $DATA/sim [--split val] [--num 300] [--checkpoint CKPT]
                                   [--thresholds 0.5 0.4 0.3 0.2] [--threads 2]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from common import add_split_arguments, exit_code, machine, markdown_table, sparse_network_on_split
from tqdm import tqdm

from simnav.perception.metrics import evaluate_pyramid
from simnav.training.data import subset_indices
from simnav.training.evaluate import load_frame
from simnav.voxels import NUM_LEVELS


def main(argv: list[str] | None = None) -> int:
    return exit_code(run, argv)


def run(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_split_arguments(parser, "val")
    parser.add_argument("--thresholds", type=float, nargs="+", default=[0.5, 0.4, 0.3, 0.2])
    args = parser.parse_args(argv)
    if any(not 0.0 < t < 1.0 for t in args.thresholds):
        print(f"--thresholds must lie in (0, 1), got {args.thresholds}", file=sys.stderr)
        return 2
    dataset, camera, grid, checkpoint, network = sparse_network_on_split(args)
    root = dataset.root
    decoder = network.model.decoder
    # [threshold, level]: IoU sum, CD sum, CD count; [threshold]: empty 64^3 predictions
    iou = np.zeros((len(args.thresholds), NUM_LEVELS))
    cd = np.zeros((len(args.thresholds), NUM_LEVELS))
    cd_n = np.zeros((len(args.thresholds), NUM_LEVELS))
    empty = np.zeros(len(args.thresholds), int)
    ids = [dataset.ids[i] for i in subset_indices(len(dataset), args.num)]
    for sid in tqdm(ids, desc="frames", unit="frame"):
        frame, gt = load_frame(root, sid, camera, dataset.n_voxels, grid)
        for ti, threshold in enumerate(args.thresholds):
            decoder.threshold = threshold
            pred, _ = network.infer(frame, NUM_LEVELS)
            metrics = evaluate_pyramid(pred, gt, threshold)
            for li, m in enumerate(metrics):
                iou[ti, li] += m.iou
                if m.chamfer.defined:
                    cd[ti, li] += m.chamfer.value_m2
                    cd_n[ti, li] += 1
            empty[ti] += int(metrics[-1].chamfer.pred_empty)
    n = len(ids)
    print(f"machine: {machine()}")
    print(f"data: {args.data} ({args.split}, {n} frames); checkpoint {checkpoint}\n")
    sizes = [grid.level_size(lv) for lv in range(1, NUM_LEVELS + 1)]
    header = ["threshold", *(f"IoU {g}^3" for g in sizes), *(f"CD {g}^3 (m^2)" for g in sizes),
              "empty 64^3 predictions"]
    rows = [[f"{t:g}", *(f"{v / n:.3f}" for v in iou[ti]),
             *(f"{c / k:.3f}" if k else "-" for c, k in zip(cd[ti], cd_n[ti], strict=True)), f"{empty[ti]} of {n}"]
            for ti, t in enumerate(args.thresholds)]
    print(markdown_table(header, rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
