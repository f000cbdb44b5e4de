"""SGBM on averaged images: its time and its occupancy per level, on the input pair and on area-averaged pairs.

A network with `sgbm_evidence` runs SGBM inside its call, and SGBM is the largest stage of it. SGBM's cost grows
with pixels x disparities; its depth comes from the column disparity alone. This measures, on stored frames, what
averaging the pair costs SGBM's occupancy: for each variant `CxR` (columns averaged by C, rows by R, the
disparity range divided by C, as `simnav.perception.stereovoxelnet.evidence_matcher` does) the median ms of the
SGBM call (grey conversion, matching, texture test) and `simnav eval`'s per-frame smoothed IoU of the SGBM
pipeline's occupancy (triangulated with that image's camera) against the truth, at every level. Every variant runs
on a frame before the next frame is taken, and the ms are also given as a multiple of the input pair's on the same
frame, so the load of a shared host cancels.

    python benchmarks/sgbm_images.py --data $DATA/sim [--split test] [--num 100] [--variants 1x1 2x2 1x2 1x4]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from pathlib import Path

import numpy as np
from common import exit_code, load, machine, markdown_table
from tqdm import tqdm

from simnav.config import SgbmConfig
from simnav.data import DatasetError
from simnav.errors import ConfigError
from simnav.perception.metrics import smoothed_iou
from simnav.perception.sgbm import disparity_to_occupancy, make_matcher, pair_disparity
from simnav.perception.stereovoxelnet.evidence_matcher import evidence_sgbm_config
from simnav.perception.stereovoxelnet.lifting import area_averaged_centre
from simnav.perception.stereovoxelnet.network import fit_to_input
from simnav.training.data import calib_camera, calib_grid, open_split, subset_indices
from simnav.training.evaluate import load_frame
from simnav.types import CameraModel
from simnav.voxels import NUM_LEVELS


def parse_variant(text: str) -> tuple[int, int]:
    """'CxR' -> (column factor, row factor)."""
    try:
        cols, rows = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--variants: {text!r} is not CxR (for example 1x4: rows averaged 4x)") from None
    if cols < 1 or rows < 1:
        raise ConfigError(f"--variants: {text!r} needs factors of at least 1")
    return cols, rows


def averaged_camera(camera: CameraModel, cols: int, rows: int) -> CameraModel:
    """The camera of the image area-averaged by `cols` along u and `rows` along v (as in `sgbm_rig`)."""
    return dataclasses.replace(camera, width_px=camera.width_px // cols, height_px=camera.height_px // rows,
                               fx_px=camera.fx_px / cols, fy_px=camera.fy_px / rows,
                               cx_px=area_averaged_centre(camera.cx_px, cols),
                               cy_px=area_averaged_centre(camera.cy_px, rows))


def main(argv: list[str] | None = None) -> int:
    return exit_code(run, argv)


def run(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, help="a simnav dataset folder")
    parser.add_argument("--split", default="test")
    parser.add_argument("--num", type=int, default=100, help="frames spread evenly over the split")
    parser.add_argument("--variants", nargs="+", default=["1x1", "2x2", "1x2", "1x4"],
                        help="CxR: columns averaged by C, rows by R (1x1, the input pair, is always measured)")
    args = parser.parse_args(argv)
    variants = list(dict.fromkeys([(1, 1)] + [parse_variant(v) for v in args.variants]))
    dataset = open_split(args.data, args.split, "raise", False)
    if dataset is None:
        raise DatasetError(f"dataset {args.data}: the {args.split} split holds no samples")
    camera, grid = calib_camera(dataset.calib), calib_grid(dataset.calib)
    for cols, rows in variants:
        if camera.width_px % cols or camera.height_px % rows:
            raise ConfigError(f"--variants: {cols}x{rows} does not divide the {camera.width_px}x{camera.height_px} "
                              f"px images of {args.data}")
    base = SgbmConfig()
    settings = {v: evidence_sgbm_config(base, v[0]) for v in variants}
    matchers = {v: make_matcher(settings[v]) for v in variants}
    cameras = {v: averaged_camera(camera, *v) for v in variants}
    ms: dict[tuple[int, int], list[float]] = {v: [] for v in variants}
    iou: dict[tuple[int, int], list[list[float]]] = {v: [] for v in variants}
    ids = [dataset.ids[i] for i in subset_indices(len(dataset), args.num)]
    for sid in tqdm(ids, unit="frame", desc="frames", leave=False):
        frame, truth = load_frame(dataset.root, sid, camera, dataset.n_voxels, grid)
        for v in variants:
            size = (cameras[v].width_px, cameras[v].height_px)
            t0 = time.perf_counter()
            disparity = pair_disparity(fit_to_input(frame.left_rgb, size), fit_to_input(frame.right_rgb, size),
                                       matchers[v], settings[v])
            ms[v].append((time.perf_counter() - t0) * 1e3)
            pyramid = disparity_to_occupancy(disparity, cameras[v], grid, settings[v].max_depth_m, NUM_LEVELS)
            iou[v].append([smoothed_iou(pyramid.binary(level), truth.binary(level))
                           for level in range(1, NUM_LEVELS + 1)])
    print(f"machine: {machine()}; {load()}")
    print(f"data: {Path(args.data).name} ({args.split}, {len(ids)} frames, {camera.width_px}x{camera.height_px} px); "
          f"SGBM mode {base.mode}, block {base.block_size}")
    header = ("image (columns x rows averaged)", "px", "disparities", "SGBM median ms", "ms / input pair's") + \
        tuple(f"IoU {g}^3" for g in (8, 16, 32, 64))
    table = []
    for v in variants:
        ratio = statistics.median(a / b for a, b in zip(ms[v], ms[(1, 1)], strict=True))
        levels = np.mean(np.array(iou[v]), axis=0)
        table.append((f"{v[0]}x{v[1]}", f"{cameras[v].width_px}x{cameras[v].height_px}",
                      settings[v].num_disparities, f"{statistics.median(ms[v]):.1f}", f"{ratio:.2f}x",
                      *(f"{x:.3f}" for x in levels)))
    print(markdown_table(header, table))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
