"""Occupancy IoU by depth band: where the network's cost volume can resolve depth and where it cannot.

StereoVoxelNet matches features at 1/4 of its input resolution, so a surface at depth z (m) shifts by
d = (fx / 4) * baseline / z feature columns between the views. Below about one column the cost volume cannot tell
depths apart and the network can place such a surface only from monocular cues; SGBM matches at full resolution
with 1/16-pixel steps. This script splits the ROI along its depth axis (camera z) at the depths where the
network's feature disparity is 2 and 1 columns, and at the near range the robot acts on (`--near-m`, 2 m as
`trial.score_range_m`), and scores SGBM, the network (sparse decoder) and the constant
prior in each band on the same test frames, per octree level: the IoU of the voxels whose centres lie in the band,
pooled over frames (sum of intersections / sum of unions: a band empty in one frame adds nothing, where the
per-frame smoothed IoU of `simnav eval` would count it as a perfect 1); and the share of the ground truth's
occupied 64^3 voxels in each band.

    python benchmarks/depth_bands.py --data $DATA/sim [--num 300] [--checkpoint CKPT] [--threads 2]
                                     [--near-m 2.0]
"""

from __future__ import annotations

import argparse

import numpy as np
from common import add_split_arguments, exit_code, machine, markdown_table, sparse_network_on_split
from tqdm import tqdm

from simnav.config import SgbmConfig
from simnav.perception.sgbm import SgbmPerceiver
from simnav.perception.stereovoxelnet.model_config import FEATURE_STRIDE
from simnav.training.data import subset_indices
from simnav.training.evaluate import fit_prior, load_frame
from simnav.voxels import NUM_LEVELS


def band_masks(centres_z_m: np.ndarray, edges_m: list[float]) -> list[np.ndarray]:
    """Boolean masks over a level's depth index, one per band [edges[i], edges[i+1])."""
    return [(centres_z_m >= lo) & (centres_z_m < hi) for lo, hi in zip(edges_m[:-1], edges_m[1:], strict=True)]


def main(argv: list[str] | None = None) -> int:
    return exit_code(run, argv)


def run(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_split_arguments(parser, "test")
    parser.add_argument("--near-m", type=float, default=2.0, help="edge of the near band (m, camera z)")
    args = parser.parse_args(argv)
    dataset, camera, grid, checkpoint, network = sparse_network_on_split(args)
    root = dataset.root
    config = network.model.config
    column_m = config.fx_px / FEATURE_STRIDE * config.baseline_m  # feature disparity (columns) x depth (m)
    far_m = grid.min_m[2] + grid.n_voxels * grid.voxel_size_m
    edges = sorted({float(grid.min_m[2]), args.near_m, column_m / 2, column_m, far_m})
    edges = [e for e in edges if grid.min_m[2] <= e <= far_m]
    methods = {"SGBM pipeline": SgbmPerceiver(grid, SgbmConfig()), "StereoVoxelNet (sparse)": network,
               "constant prior": fit_prior(root, grid, False, False)}
    masks = [band_masks(grid.centres(level)[0, 0, :, 2], edges) for level in range(1, NUM_LEVELS + 1)]
    # [band, level, (intersection, union)] voxel counts summed over frames
    counts = {m: np.zeros((len(edges) - 1, NUM_LEVELS, 2)) for m in methods}
    gt_share = np.zeros(len(edges) - 1)
    ids = [dataset.ids[i] for i in subset_indices(len(dataset), args.num)]
    for sid in tqdm(ids, desc="frames", unit="frame"):
        frame, gt = load_frame(root, sid, camera, dataset.n_voxels, grid)
        finest = gt.probability(NUM_LEVELS) >= 0.5
        gt_share += [finest[:, :, m].sum() / max(finest.sum(), 1) for m in masks[-1]]
        for name, perceiver in methods.items():
            pred, _ = perceiver.infer(frame, NUM_LEVELS)
            for li in range(NUM_LEVELS):
                p, g = pred.probability(li + 1) >= 0.5, gt.probability(li + 1) >= 0.5
                for bi, m in enumerate(masks[li]):
                    counts[name][bi, li] += ((p[:, :, m] & g[:, :, m]).sum(), (p[:, :, m] | g[:, :, m]).sum())
    n = len(ids)
    full_res_m = camera.fx_px * camera.baseline_m
    print(f"machine: {machine()}")
    print(f"data: {args.data} ({args.split}, {n} frames); checkpoint {checkpoint}")
    print(f"network: {config.input_width_px}x{config.input_height_px} input, feature disparity = "
          f"{column_m:.2f} / z columns; SGBM at {camera.width_px}x{camera.height_px}: {full_res_m:.2f} / z px\n")
    header = ["method", "depth band (m)", "network feature disparity (columns)", "SGBM disparity (px)",
              "GT share of occupied 64^3 voxels", *(f"IoU {grid.level_size(lv)}^3" for lv in range(1, 5))]
    rows = []
    for name in methods:
        for bi, (lo, hi) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
            near_d = np.inf if lo <= 0 else column_m / lo
            rows.append([name, f"{lo:.2f}-{hi:.2f}", f"{column_m / hi:.2f}-{near_d:.2f}",
                         f"{full_res_m / hi:.1f}-{full_res_m / lo if lo > 0 else np.inf:.1f}",
                         f"{gt_share[bi] / n:.2f}",
                         *(f"{i / u:.3f}" if u else "-" for i, u in counts[name][bi])])
    print(markdown_table(header, rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
