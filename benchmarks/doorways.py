"""Doorways: how often a perception backend closes a door gap the robot must drive through.

A narrow opening seen from close range is where an imagined obstacle costs a trial: the costmap blocks the gap and
the planner turns away. For each door of `office` (the two 1.0 m doors in its y = 5 m partition, 0.9 m clear
between the wall faces) the robot is placed on the door's centre line, facing it, at several distances; each
backend perceives the frame at full depth, and its occupied 64^3 voxels are moved into the world frame
(`StereoFrame.world_T_cam`). Counted are the voxels whose centre lies inside the gap's free volume: the central
0.7 m of the opening (0.1 m clear of each post), within 0.1 m of the wall's centre line, and within the costmap's
obstacle height band (`costmap.obstacle_min_height_m` .. `obstacle_max_height_m`). The true depth (`oracle`) has
none there; a frame counts as closed when a backend has at least one. Each pose is rendered `--repeats` times: the
sensor model's noise differs between renders, and whether a network closes a gap turns on it.

    python benchmarks/doorways.py [--models lifted-sgbm lifted-sgbm-separable] [--distances 0.5 0.8 1.1 1.5]
                                  [--repeats 3]
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import load, machine, markdown_table  # noqa: E402
from perception import network  # noqa: E402

from simnav.config import load_config  # noqa: E402
from simnav.perception.oracle import OraclePerceiver  # noqa: E402
from simnav.perception.sgbm import SgbmPerceiver  # noqa: E402
from simnav.sim.scene import open_scene  # noqa: E402
from simnav.types import Pose2D  # noqa: E402
from simnav.voxels import NUM_LEVELS  # noqa: E402


@dataclass(frozen=True)
class Door:
    """A door in a wall along world x: the opening x0..x1 (m, between the wall ends) at y = wall_y (m)."""

    name: str
    x0_m: float
    x1_m: float
    wall_y_m: float


#: The doors of worlds/office.yaml's partition at y = 5 m (approached from the open-plan side, y < 5).
OFFICE_DOORS = (Door("west door", 2.5, 3.5, 5.0), Door("east door", 8.5, 9.5, 5.0))
#: Wall half-thickness in office.yaml (m): the posts' faces are this far inside the opening's ends.
WALL_HALF_THICKNESS_M = 0.05
#: Distance kept from each post's face (m): voxels there may be the post itself.
POST_MARGIN_M = 0.1
#: Depth of the gap's free volume on each side of the wall's centre line (m).
GAP_DEPTH_M = 0.1


def gap_voxels(pyramid, frame, door: Door, z_band: tuple[float, float]) -> int:
    """Occupied 64^3 voxels of `pyramid` whose world centre lies in `door`'s free volume."""
    occupied = pyramid.binary(NUM_LEVELS)
    centres = pyramid.spec.centres(NUM_LEVELS)[occupied]  # (N, 3) camera frame
    world = centres @ frame.world_T_cam[:3, :3].T + frame.world_T_cam[:3, 3]
    x, y, z = world[:, 0], world[:, 1], world[:, 2]
    lo = door.x0_m + WALL_HALF_THICKNESS_M + POST_MARGIN_M
    hi = door.x1_m - WALL_HALF_THICKNESS_M - POST_MARGIN_M
    inside = (x > lo) & (x < hi) & (np.abs(y - door.wall_y_m) <= GAP_DEPTH_M) & (z >= z_band[0]) & (z <= z_band[1])
    return int(inside.sum())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=["lifted-sgbm", "lifted-sgbm-separable"],
                        help="network presets (each runs its shipped checkpoint)")
    parser.add_argument("--distances", nargs="+", type=float, default=[0.5, 0.8, 1.1, 1.5],
                        help="robot distance before the wall's centre line (m)")
    parser.add_argument("--repeats", type=int, default=3, help="renders per pose (each with its own sensor noise)")
    args = parser.parse_args(argv)
    cfg = load_config()
    grid = cfg.occupancy.grid()
    backends = {"oracle": OraclePerceiver(grid), "sgbm": SgbmPerceiver(grid, cfg.perception.sgbm)}
    for preset in args.models:
        backends[f"stereovoxelnet {preset}"] = network(preset, "sparse", cfg)[0]
    z_band = (cfg.costmap.obstacle_min_height_m, cfg.costmap.obstacle_max_height_m)
    counts: dict[str, list[int]] = {name: [] for name in backends}
    rows = []
    with open_scene("office", cfg) as scene:
        for door in OFFICE_DOORS:
            for distance in args.distances:
                x = (door.x0_m + door.x1_m) / 2
                scene.robot.reset(Pose2D(x, door.wall_y_m - distance, math.pi / 2))
                per_render: dict[str, list[int]] = {name: [] for name in backends}
                for _ in range(args.repeats):
                    frame = scene.render()
                    for name, perceiver in backends.items():
                        pyramid, _ = perceiver.infer(frame, NUM_LEVELS)
                        per_render[name].append(gap_voxels(pyramid, frame, door, z_band))
                for name, found in per_render.items():
                    counts[name] += found
                rows.append([door.name, f"{distance:.1f}", *(" / ".join(map(str, v)) for v in per_render.values())])
    print(f"machine: {machine()}; {load()}")
    print(f"world office, camera {cfg.camera.width_px}x{cfg.camera.height_px}, 64^3 voxels in the gap's free volume "
          f"(central {1.0 - 2 * (WALL_HALF_THICKNESS_M + POST_MARGIN_M):.1f} m, +-{GAP_DEPTH_M} m of the wall, "
          f"{z_band[0]}-{z_band[1]} m high) per render; robot on the door's centre line, facing it, "
          f"{args.repeats} renders per pose")
    print(markdown_table(["door", "distance (m)", *backends], rows))
    print()
    summary = [(name, f"{sum(1 for n in v if n > 0)} of {len(v)}", f"{np.mean(v):.1f}") for name, v in counts.items()]
    print(markdown_table(["backend", "frames with the gap closed", "mean voxels in the gap"], summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
