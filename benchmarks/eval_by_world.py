"""Occupancy IoU by world kind: which worlds of a split the network's standing against SGBM comes from.

A split mixes world kinds (procedural cluttered, corridor and office worlds, shipped mesh worlds, BARN worlds), and
one held-out mesh world can hold half of a split's frames: the sim set's test split draws the shipped `warehouse`
for about half of its frames. This scores SGBM and the network (sparse decoder) on the frames `simnav eval`
scores (`--num` spread evenly over the split) and reports the mean per-frame IoU per octree level for each kind
of world (the world source without its seed: `random:cluttered`, `warehouse`, `barn`), as `simnav eval` computes
it (simnav.perception.metrics.evaluate_pyramid), with the network / SGBM ratio.

    python benchmarks/eval_by_world.py --data $DATA/sim [--split test] [--num 300] [--checkpoint CKPT] [--threads 2]
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np
from common import add_split_arguments, exit_code, machine, markdown_table, sparse_network_on_split
from tqdm import tqdm

from simnav.config import SgbmConfig
from simnav.data.layout import read_manifest
from simnav.perception.metrics import evaluate_pyramid
from simnav.perception.sgbm import SgbmPerceiver
from simnav.training.data import subset_indices
from simnav.training.evaluate import load_frame
from simnav.voxels import NUM_LEVELS


def world_kind(source: str) -> str:
    """A world source without its seed or number: `random:office:12` -> `random:office`, `barn:7` -> `barn`."""
    if source.startswith("random:"):
        return ":".join(source.split(":")[:2])
    if source.startswith("barn:"):
        return "barn"
    return source


def main(argv: list[str] | None = None) -> int:
    return exit_code(run, argv)


def run(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_split_arguments(parser, "test")
    args = parser.parse_args(argv)
    dataset, camera, grid, checkpoint, network = sparse_network_on_split(args)
    root = dataset.root
    worlds = {record.id: record.world for record in read_manifest(root).values()}
    sgbm = SgbmPerceiver(grid, SgbmConfig())
    # kind -> method -> (frames, levels) per-frame IoU
    scores: dict[str, dict[str, list[list[float]]]] = defaultdict(lambda: {"sgbm": [], "network": []})
    ids = [dataset.ids[i] for i in subset_indices(len(dataset), args.num)]
    for sid in tqdm(ids, desc="frames", unit="frame"):
        frame, gt = load_frame(root, sid, camera, dataset.n_voxels, grid)
        kind = world_kind(worlds[sid])
        for method, perceiver in (("sgbm", sgbm), ("network", network)):
            pred, _ = perceiver.infer(frame, NUM_LEVELS)
            scores[kind][method].append([m.iou for m in evaluate_pyramid(pred, gt)])
    print(f"machine: {machine()}")
    print(f"data: {args.data} ({args.split}, {len(ids)} frames); checkpoint {checkpoint}; sparse decoder; mean "
          f"per-frame IoU\n")
    sizes = [grid.level_size(lv) for lv in range(1, NUM_LEVELS + 1)]
    rows = []
    every: dict[str, list[list[float]]] = {"sgbm": [], "network": []}
    for kind in sorted(scores, key=lambda k: -len(scores[k]["sgbm"])):
        for method in every:
            every[method] += scores[kind][method]
        rows.append(_row(kind, scores[kind]))
    rows.append(_row("all", every))
    header = ["worlds", "frames", *(f"{g}^3 SGBM / network (ratio)" for g in sizes)]
    print(markdown_table(header, rows))
    return 0


def _row(kind: str, methods: dict[str, list[list[float]]]) -> list[str]:
    sgbm, net = np.mean(methods["sgbm"], axis=0), np.mean(methods["network"], axis=0)
    cells = (f"{s:.3f} / {n:.3f} ({n / s:.2f}x)" if s > 0 else f"{s:.3f} / {n:.3f}"
             for s, n in zip(sgbm, net, strict=True))
    return [kind, str(len(methods["sgbm"])), *cells]


if __name__ == "__main__":
    raise SystemExit(main())
