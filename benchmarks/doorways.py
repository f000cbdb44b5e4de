"""Doorways: how often a perception backend closes a door gap the robot must drive through.

A narrow opening seen from close range is where an imagined obstacle costs a trial: the costmap blocks the gap and
the planner turns away. In each world (`--worlds`: the shipped `office` and procedural `random:office:N` by
default) the doorways `--min-width`..`--max-width` wide are found from its walls (simnav/sim/doorways.py: two
collinear wall boxes with no wall between their facing ends). For each doorway the robot is placed
on its centre line, facing it, at each of `--distances` from the wall line, from both sides (a pose whose centre
is less than 0.3 m from an obstacle is skipped); each backend perceives the frame at full depth, and its occupied
64^3 voxels are moved into the world frame (`StereoFrame.world_T_cam`). Counted are the voxels whose centre lies
inside the gap's free volume (the opening less 0.1 m at each post, within 0.1 m of the wall line) and within the
costmap's obstacle height band (`costmap.obstacle_min_height_m` .. `obstacle_max_height_m`); a doorway with an
obstacle near that volume is left out (`free_doorways`). A frame counts as closed when a backend has at least one
voxel there. Each pose is rendered
`--repeats` times: the sensor model's noise differs between renders, and whether a network closes a gap turns on it.

    python benchmarks/doorways.py [--models lifted-sgbm lifted-sgbm-separable] [--checkpoints PRESET=CKPT ...]
                                  [--worlds office random:office:1]
                                  [--distances 0.5 0.8 1.1 1.5] [--repeats 3]
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import load, machine, markdown_table  # noqa: E402
from perception import add_network_arguments, scored_backends  # noqa: E402

from simnav.config import load_config  # noqa: E402
from simnav.sim.doorways import GAP_DEPTH_M, POST_MARGIN_M, Doorway, free_doorways  # noqa: E402
from simnav.sim.scene import open_scene  # noqa: E402
from simnav.types import Pose2D  # noqa: E402
from simnav.voxels import NUM_LEVELS  # noqa: E402

#: Poses whose centre is nearer than this to an obstacle are skipped (m).
MIN_POSE_CLEARANCE_M = 0.3


def gap_voxels(pyramid, frame, door: Doorway, z_band: tuple[float, float]) -> int:
    """Occupied 64^3 voxels of `pyramid` whose world centre lies in `door`'s free volume."""
    occupied = pyramid.binary(NUM_LEVELS)
    centres = pyramid.spec.centres(NUM_LEVELS)[occupied]  # (N, 3) camera frame
    world = centres @ frame.world_T_cam[:3, :3].T + frame.world_T_cam[:3, 3]
    rel = world[:, :2] - np.array(door.centre_xy)
    along, across = rel @ np.array(door.along_xy), rel @ door.normal_xy
    inside = (np.abs(along) < door.width_m / 2 - POST_MARGIN_M) & (np.abs(across) <= GAP_DEPTH_M) & \
        (world[:, 2] >= z_band[0]) & (world[:, 2] <= z_band[1])
    return int(inside.sum())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_network_arguments(parser, ["lifted-sgbm", "lifted-sgbm-separable"])
    parser.add_argument("--worlds", nargs="+", default=["office", "random:office:1", "random:office:2"])
    parser.add_argument("--distances", nargs="+", type=float, default=[0.5, 0.8, 1.1, 1.5],
                        help="robot distance before the wall's centre line (m)")
    parser.add_argument("--repeats", type=int, default=3, help="renders per pose (each with its own sensor noise)")
    parser.add_argument("--min-width", type=float, default=0.6, help="narrowest opening counted (m)")
    parser.add_argument("--max-width", type=float, default=1.5, help="widest opening counted (m)")
    args = parser.parse_args(argv)
    cfg = load_config()
    backends = scored_backends(parser, args, cfg)
    z_band = (cfg.costmap.obstacle_min_height_m, cfg.costmap.obstacle_max_height_m)
    by_distance: dict[float, dict[str, list[int]]] = {d: {name: [] for name in backends} for d in args.distances}
    by_world: dict[str, dict[str, list[int]]] = {w: {name: [] for name in backends} for w in args.worlds}
    doors_seen = 0
    for world in args.worlds:
        with open_scene(world, cfg) as scene:
            # A doorway with furniture or a crossing wall in it is not a passage to score.
            for door in free_doorways(scene.world, args.min_width, args.max_width, z_band):
                doors_seen += 1
                for side, distance in itertools.product((1.0, -1.0), args.distances):
                    xy = np.array(door.centre_xy) - side * distance * door.normal_xy
                    if float(scene.world.distance_xy(xy[None])[0]) < MIN_POSE_CLEARANCE_M:
                        continue
                    facing = side * door.normal_xy
                    scene.robot.reset(Pose2D(float(xy[0]), float(xy[1]), math.atan2(facing[1], facing[0])))
                    for _ in range(args.repeats):
                        frame = scene.render()
                        for name, perceiver in backends.items():
                            pyramid, _ = perceiver.infer(frame, NUM_LEVELS)
                            voxels = gap_voxels(pyramid, frame, door, z_band)
                            by_distance[distance][name].append(voxels)
                            by_world[world][name].append(voxels)
    print(f"machine: {machine()}; {load()}")
    print(f"worlds {', '.join(args.worlds)}: {doors_seen} doorways {args.min_width}-{args.max_width} m wide; camera "
          f"{cfg.camera.width_px}x{cfg.camera.height_px}; 64^3 voxels in the gap's free volume (the opening less "
          f"{POST_MARGIN_M} m at each post, +-{GAP_DEPTH_M} m of the wall line, {z_band[0]}-{z_band[1]} m high); "
          f"{args.repeats} renders per pose")
    for label, groups in (("distance (m)", {f"{d:.1f}": v for d, v in by_distance.items()}), ("world", by_world)):
        rows = [(key, *(f"{sum(1 for n in v[name] if n > 0)} of {len(v[name])}" for name in backends))
                for key, v in groups.items()]
        print(markdown_table([label, *(f"{name}: closed" for name in backends)], rows))
        print()
    every = {name: [n for v in by_distance.values() for n in v[name]] for name in backends}
    summary = [(name, f"{sum(1 for n in v if n > 0)} of {len(v)}", f"{np.mean(v):.1f}" if v else "-")
               for name, v in every.items()]
    print(markdown_table(["backend", "frames with the gap closed", "mean voxels in the gap"], summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
