"""Where the sparse network's octree loses what is there: pooled recall and precision per level and depth band.

For each level and depth band (z of the voxel centre in the left camera frame) it pools true positives, false
positives and misses over the frames, and it counts the true 64^3 voxels that lie below a 32^3 voxel the network
left closed: the sparse decoder never computes those, whatever the 64^3 level would have said. With
`--gate-thresholds` it also decodes the same frames with a lower threshold for opening the 64^3 level (the 32^3
output itself unchanged) and reports the 64^3 IoU and the sites computed, which tells a confident miss at 32^3
from a marginal one.

    python benchmarks/octree_recall.py --data $DATA/sim [--split val] [--num 40] [--checkpoint CKPT]
                                       [--gate-thresholds 0.3 0.2]
"""

from __future__ import annotations

import argparse

import numpy as np
from common import add_split_arguments, exit_code, machine, markdown_table, sparse_network_on_split

from simnav.perception.metrics import evaluate_pyramid
from simnav.perception.stereovoxelnet.decoder import gate_mask
from simnav.training.data import subset_indices
from simnav.training.evaluate import load_frame
from simnav.voxels import NUM_LEVELS

#: Depth bands (m): within 2 m (the costmap's near range), then by the default rig's quarter-resolution
#: disparity: 2.82 m is 2 feature columns, 5.64 m one.
BANDS_M = ((0.0, 2.0), (2.0, 2.82), (2.82, 5.64), (5.64, 6.4))


def main(argv: list[str] | None = None) -> int:
    return exit_code(run, argv)


def run(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_split_arguments(parser, "val")
    parser.add_argument("--gate-thresholds", type=float, nargs="*", default=[0.3, 0.2],
                        help="thresholds for opening the 64^3 level to try besides the decision threshold")
    parser.set_defaults(num=40)
    args = parser.parse_args(argv)
    dataset, camera, grid, checkpoint, network = sparse_network_on_split(args)
    decoder = network.model.decoder
    ids = [dataset.ids[i] for i in subset_indices(len(dataset), args.num)]
    frames = [load_frame(dataset.root, sid, camera, dataset.n_voxels, grid) for sid in ids]
    counts = np.zeros((NUM_LEVELS, len(BANDS_M), 3))  # tp, fp, fn
    below_closed = true_fine = 0
    z_min, extent = grid.z_min_m, grid.n_voxels * grid.voxel_size_m
    for frame, truth in frames:
        pred, _ = network.infer(frame, NUM_LEVELS)
        for level in range(NUM_LEVELS):
            p = np.asarray(pred.probabilities[level]) >= 0.5
            t = np.asarray(truth.probabilities[level]) > 0
            g = p.shape[2]
            z = z_min + (np.arange(g) + 0.5) * extent / g
            for b, (lo, hi) in enumerate(BANDS_M):
                sel = (z >= lo) & (z < hi)
                pb, tb = p[:, :, sel], t[:, :, sel]
                counts[level, b] += ((pb & tb).sum(), (pb & ~tb).sum(), (~pb & tb).sum())
        opened = np.asarray(pred.probabilities[2]) >= 0.5
        opened = opened.repeat(2, 0).repeat(2, 1).repeat(2, 2)
        fine = np.asarray(truth.probabilities[3]) > 0
        true_fine += int(fine.sum())
        below_closed += int((fine & ~opened).sum())
    print(f"machine: {machine()}")
    print(f"data: {args.data} ({args.split}, {len(frames)} frames); checkpoint {checkpoint}\n")
    rows = []
    for level in range(NUM_LEVELS):
        for b, (lo, hi) in enumerate(BANDS_M):
            tp, fp, fn = counts[level, b]
            rows.append((f"{grid.level_size(level + 1)}^3", f"{lo:.2f}-{hi:.2f}", f"{tp + fn:.0f}",
                         f"{tp / max(tp + fn, 1):.3f}", f"{tp / max(tp + fp, 1):.3f}",
                         f"{tp / max(tp + fp + fn, 1):.3f}"))
    print(markdown_table(("level", "depth band (m)", "true voxels", "recall", "precision", "IoU (pooled)"), rows))
    print(f"\ntrue 64^3 voxels below a 32^3 voxel left closed (never computed): {below_closed / max(true_fine, 1):.3f} "
          f"of {true_fine}\n")
    gate_rows = []
    for gate in [0.5, *args.gate_thresholds]:
        # Only the gate from 32^3 to 64^3 moves; the levels' outputs are still read at 0.5.
        decoder.mask = (lambda p, level, masks, gate=gate: gate_mask(
            p, level, masks, gate if level == 3 else 0.5, decoder.union_with_predictions))
        iou, sites = 0.0, 0
        for frame, truth in frames:
            pred, record = network.infer(frame, NUM_LEVELS)
            iou += evaluate_pyramid(pred, truth, 0.5)[-1].iou
            sites += record.active_voxels[-1]
        gate_rows.append((f"{gate:g}", f"{iou / len(frames):.3f}", f"{sites / len(frames):.0f}"))
    del decoder.mask
    print(markdown_table(("threshold opening 64^3", "64^3 IoU (mean per frame)", "64^3 sites computed per frame"),
                         gate_rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
