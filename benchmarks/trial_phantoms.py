"""Phantoms along a trial's path: which backends imagine obstacles where a finished trial drove, and where.

A trial that ends stuck before a gap the oracle drives through was usually blocked by imagined obstacles. This
replays the ticks of a finished trial (its folder: `steps.csv`, `config.yaml`, `metrics.json`) between `--from`
and `--to` seconds: the robot is put at each logged pose, the frame is rendered again (the sensor noise is drawn
anew, so counts vary a little from the trial's own frames) and every backend perceives it at full depth. Counted
are the 64^3 voxels the costmap would mark: occupied at `costmap.occupancy_threshold`, in its obstacle height band
(`costmap.obstacle_min_height_m` .. `obstacle_max_height_m`, world z of the voxel centre); with `--region` only
those whose world centre lies in that rectangle. A voxel is a phantom when no voxel within one voxel of it (its 26
neighbours and itself) holds obstacle volume (simnav.sim.occupancy.geometry_occupancy: the true solids, seen or
not), so a surface placed a voxel off is not counted. Each phantom is attributed to a cause by where it lies:
- "right eye blind": its centre projects into the left image only (u - f b / z < 0): stereo cannot measure it,
  what a backend reports there comes from one image or from its neighbours;
- otherwise by camera range (z of the centre): under 1 m, 1-2 m, 2 m and farther.

    python benchmarks/trial_phantoms.py TRIAL_DIR [--from 14 --to 20] [--every 1] [--region 4.3,3.6,5.9,4.9]
                                        [--world barn:235] [--models lifted-sgbm-narrow]
                                        [--checkpoints PRESET=CKPT ...]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.ndimage import binary_dilation

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import exit_code, load, machine, markdown_table  # noqa: E402
from perception import add_network_arguments, scored_backends  # noqa: E402

from simnav.config import load_config  # noqa: E402
from simnav.mapping.observation import in_band_voxels  # noqa: E402
from simnav.sim.occupancy import geometry_occupancy  # noqa: E402
from simnav.sim.scene import open_scene  # noqa: E402
from simnav.trials.records import read_steps  # noqa: E402
from simnav.types import Pose2D  # noqa: E402
from simnav.voxels import NUM_LEVELS  # noqa: E402

#: Camera-range bins of the phantoms that both eyes see (m): [0, 1), [1, 2), [2, inf).
RANGE_EDGES_M = (1.0, 2.0)
CAUSES = ("right eye blind", "range < 1 m", "range 1-2 m", "range >= 2 m")


def parse_region(text: str | None) -> tuple[float, float, float, float] | None:
    """'x0,y0,x1,y1' (m, world) -> the rectangle with x0 < x1 and y0 < y1, or None."""
    if text is None:
        return None
    try:
        x0, y0, x1, y1 = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--region {text!r}: expected four numbers x0,y0,x1,y1 (m, world)") from None
    if not (x0 < x1 and y0 < y1):
        raise ValueError(f"--region {text!r}: needs x0 < x1 and y0 < y1")
    return x0, y0, x1, y1


def phantom_causes(pyramid, frame, near_solid: np.ndarray, band: tuple[float, float], threshold: float,
                   region: tuple[float, float, float, float] | None) -> tuple[int, np.ndarray]:
    """In-band 64^3 voxels of `pyramid` (in `region`) and its phantoms counted per cause of `CAUSES`.

    Args:
        pyramid: a backend's occupancy of `frame` (camera frame).
        frame: the rendered stereo frame (its camera and `world_T_cam`).
        near_solid: (64, 64, 64) bool, voxels within one voxel of obstacle volume.
        band: (min, max) world heights of the costmap's obstacle band (m).
        threshold: the probability from which the costmap counts a voxel (`costmap.occupancy_threshold`).
        region: world rectangle (x0, y0, x1, y1) the voxels must lie in, or None for all.

    Returns:
        (voxels counted, (4,) int phantoms per cause).
    """
    indices, world = in_band_voxels(pyramid, NUM_LEVELS, frame.world_T_cam, band, threshold)
    if region is not None:
        x0, y0, x1, y1 = region
        inside = (world[:, 0] >= x0) & (world[:, 0] < x1) & (world[:, 1] >= y0) & (world[:, 1] < y1)
        indices = indices[inside]
    phantoms = indices[~near_solid[tuple(indices.T)]]
    centres = pyramid.spec.indices_to_points(phantoms, NUM_LEVELS)  # (K, 3) camera frame (m)
    cam = frame.camera
    z = np.maximum(centres[:, 2], 1e-6)
    u = cam.fx_px * centres[:, 0] / z + cam.cx_px
    blind = (u - cam.fx_px * cam.baseline_m / z) < 0
    by_range = np.bincount(np.digitize(z[~blind], RANGE_EDGES_M), minlength=len(RANGE_EDGES_M) + 1)
    counts = np.concatenate(([blind.sum()], by_range))
    return len(indices), counts


def main(argv: list[str] | None = None) -> int:
    return exit_code(run, argv)


def run(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trial", type=Path, help="a finished trial's folder")
    parser.add_argument("--from", dest="start_s", type=float, default=0.0, help="first tick replayed (s)")
    parser.add_argument("--to", dest="end_s", type=float, default=float("inf"), help="last tick replayed (s)")
    parser.add_argument("--every", type=int, default=1, help="replay every N-th tick of the window")
    parser.add_argument("--region", default=None, help="x0,y0,x1,y1: count only voxels in this world rectangle")
    parser.add_argument("--world", default=None,
                        help="the trial's world source (barn:235, random:office:3, ...); default: the name in its "
                             "metrics.json, which is the source for the shipped worlds")
    add_network_arguments(parser, ["lifted-sgbm-narrow"])
    args = parser.parse_args(argv)
    try:
        region = parse_region(args.region)
    except ValueError as exc:
        parser.error(str(exc))
    needed = [args.trial / name for name in ("steps.csv", "config.yaml", "metrics.json")]
    missing = [p.name for p in needed if not p.is_file()]
    if missing:
        parser.error(f"{args.trial}: not a finished trial folder (no {', '.join(missing)}); give the folder a "
                     f"`simnav trial` run wrote")
    if args.every < 1:
        parser.error(f"--every must be at least 1, got {args.every}")
    cfg = load_config(files=[args.trial / "config.yaml"])
    world = args.world or json.loads((args.trial / "metrics.json").read_text())["world"]
    rows = [r for r in read_steps(args.trial / "steps.csv") if args.start_s <= float(r["time_s"]) <= args.end_s]
    rows = rows[::args.every]
    if not rows:
        parser.error(f"{args.trial}: no tick between {args.start_s} and {args.end_s} s; pick a window inside the "
                     f"trial")
    grid = cfg.occupancy.grid()
    backends = scored_backends(parser, args, cfg)
    band = (cfg.costmap.obstacle_min_height_m, cfg.costmap.obstacle_max_height_m)
    voxels = {name: 0 for name in backends}
    causes = {name: np.zeros(len(CAUSES), int) for name in backends}
    frames_hit = {name: 0 for name in backends}
    with open_scene(world, cfg) as scene:
        for row in rows:
            scene.robot.reset(Pose2D(float(row["x_m"]), float(row["y_m"]), float(row["yaw_rad"])))
            frame = scene.render()
            solid = geometry_occupancy(scene.world, frame.world_T_cam, grid).binary(NUM_LEVELS)
            near_solid = binary_dilation(solid, structure=np.ones((3, 3, 3), bool))
            for name, perceiver in backends.items():
                pyramid, _ = perceiver.infer(frame, NUM_LEVELS)
                n, counts = phantom_causes(pyramid, frame, near_solid, band, cfg.costmap.occupancy_threshold, region)
                voxels[name] += n
                causes[name] += counts
                frames_hit[name] += int(counts.sum() > 0)
    print(f"machine: {machine()}; {load()}")
    where = f"in x {region[0]}..{region[2]}, y {region[1]}..{region[3]} m" if region else "anywhere in the ROI"
    print(f"trial {args.trial.name} ({world}): {len(rows)} ticks between {rows[0]['time_s']} and "
          f"{rows[-1]['time_s']} s re-rendered at their logged poses; 64^3 voxels {band[0]}-{band[1]} m high "
          f"{where}; a phantom has no obstacle volume within one voxel")
    table = [(name, voxels[name], int(causes[name].sum()), f"{frames_hit[name]} of {len(rows)}",
              *(int(c) for c in causes[name])) for name in backends]
    print(markdown_table(["backend", "in-band voxels", "phantoms", "frames with a phantom",
                          *(f"phantoms: {c}" for c in CAUSES)], table))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
