"""Doorways of a world: openings between two collinear wall boxes, found from its obstacle list.

A narrow opening seen from close range is where an imagined obstacle costs a trial: the costmap blocks the gap and
the planner turns away. The data generator places poses before doorways (`data.doorway_prob`) and
`benchmarks/doorways.py` scores how often a backend closes them; both find them here.

A wall is a box at least `WALL_MIN_HEIGHT_M` high and `WALL_MIN_ASPECT` times longer than thick. A doorway is the
gap between the facing ends of two collinear walls (directions within `PARALLEL_SIN`, centre lines within
`COLLINEAR_M`) with no third wall on that line covering it. Its free volume is the opening less `POST_MARGIN_M` at
each post and within `GAP_DEPTH_M` of the wall line; a doorway with an obstacle within half a 64^3 voxel of that
volume (furniture in it, a crossing wall) is not free. Everything is in the world frame, metres.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

#: A wall box: at least this high (m) and this many times longer than thick.
WALL_MIN_HEIGHT_M = 1.5
WALL_MIN_ASPECT = 4.0
#: Collinear: directions within this sine, centre lines within this offset (m).
PARALLEL_SIN = 0.01
COLLINEAR_M = 0.02
#: Distance kept from each post's face (m): voxels there may be the post itself.
POST_MARGIN_M = 0.1
#: Depth of the gap's free volume on each side of the wall's centre line (m).
GAP_DEPTH_M = 0.1
#: A doorway whose free volume comes nearer than half of this to an obstacle is not free (m: a 64^3 voxel).
VOXEL_M = 0.1


@dataclass(frozen=True)
class Doorway:
    """An opening between two collinear walls (world frame, metres).

    Attributes:
        centre_xy: the opening's centre on the wall line.
        along_xy: unit vector along the wall line.
        width_m: clear width between the two wall ends.
    """

    centre_xy: tuple[float, float]
    along_xy: tuple[float, float]
    width_m: float

    @property
    def normal_xy(self) -> np.ndarray:
        """Unit vector across the wall line."""
        return np.array([-self.along_xy[1], self.along_xy[0]])


class ObstacleLike(Protocol):
    """What doorway finding reads of an obstacle (an ObstacleSpec)."""

    shape: str
    position_m: tuple[float, float, float]
    yaw_rad: float
    size_m: tuple[float, float, float] | None


class WorldSpecLike(Protocol):
    """What doorway finding reads of a world's spec (a WorldSpec)."""

    obstacles: tuple[ObstacleLike, ...]


class WorldLike(Protocol):
    """A built world: its spec and planar obstacle distance queries (a BuiltWorld)."""

    spec: WorldSpecLike

    def distance_xy(self, points_xy: np.ndarray, z_min_m: float = 0.0, z_max_m: float = 0.5) -> np.ndarray:
        """(N, 2) world points -> (N,) distance to the nearest obstacle footprint reaching into the band (m)."""
        ...


_Wall = tuple[np.ndarray, np.ndarray, float]  # centre (2,), unit direction (2,), half length (m)


def _walls(obstacles: Iterable[ObstacleLike]) -> list[_Wall]:
    walls = []
    for o in obstacles:
        if o.shape != "box" or o.size_m is None:
            continue
        length, thickness, height = o.size_m
        if height >= WALL_MIN_HEIGHT_M and length >= WALL_MIN_ASPECT * thickness:
            walls.append((np.array(o.position_m[:2], dtype=float),
                          np.array([math.cos(o.yaw_rad), math.sin(o.yaw_rad)]), length / 2))
    return walls


def find_doorways(obstacles: Iterable[ObstacleLike], min_width_m: float, max_width_m: float) -> list[Doorway]:
    """The doorways `min_width_m`..`max_width_m` wide between the wall boxes of `obstacles`, each once."""
    walls = _walls(obstacles)
    doorways = []
    for (ca, ua, ha), (cb, ub, hb) in itertools.combinations(walls, 2):
        if abs(ua[0] * ub[1] - ua[1] * ub[0]) > PARALLEL_SIN:
            continue
        offset = cb - ca
        if abs(offset[0] * ua[1] - offset[1] * ua[0]) > COLLINEAR_M:
            continue
        t = float(offset @ ua)  # b's centre along a's line
        a_lo, a_hi, b_lo, b_hi = -ha, ha, t - hb, t + hb
        lo, hi = (a_hi, b_lo) if t > 0 else (b_hi, a_lo)
        if not min_width_m <= hi - lo <= max_width_m:
            continue
        mid = ca + ua * (lo + hi) / 2
        if not any(_fills(mid, ua, (hi - lo) / 2, c, u, h) for c, u, h in walls
                   if not (np.array_equal(c, ca) or np.array_equal(c, cb))):
            doorways.append(Doorway((float(mid[0]), float(mid[1])), (float(ua[0]), float(ua[1])), hi - lo))
    return doorways


def _fills(mid: np.ndarray, along: np.ndarray, half_gap_m: float, centre: np.ndarray, direction: np.ndarray,
           half_length_m: float) -> bool:
    """Whether a wall (centre, direction, half length) lies on the line through `mid` and overlaps the gap."""
    offset = centre - mid
    on_line = abs(direction[0] * along[1] - direction[1] * along[0]) <= PARALLEL_SIN and \
        abs(offset[0] * along[1] - offset[1] * along[0]) <= COLLINEAR_M
    return on_line and abs(float(offset @ along)) < half_length_m + half_gap_m


def gap_is_free(world: WorldLike, door: Doorway, z_band: tuple[float, float]) -> bool:
    """Whether no obstacle of `world` comes within half a voxel of `door`'s free volume in the height band (m)."""
    along = np.linspace(-(door.width_m / 2 - POST_MARGIN_M), door.width_m / 2 - POST_MARGIN_M, 15)
    across = np.linspace(-GAP_DEPTH_M, GAP_DEPTH_M, 5)
    a, c = np.meshgrid(along, across)
    points = np.array(door.centre_xy) + a.reshape(-1, 1) * np.array(door.along_xy) + c.reshape(-1, 1) * door.normal_xy
    return float(world.distance_xy(points, *z_band).min()) > VOXEL_M / 2


def free_doorways(world: WorldLike, min_width_m: float, max_width_m: float, z_band: tuple[float, float]
                  ) -> list[Doorway]:
    """The doorways of `world`'s walls (`find_doorways`) whose free volume no obstacle comes near (`gap_is_free`)."""
    return [door for door in find_doorways(world.spec.obstacles, min_width_m, max_width_m)
            if gap_is_free(world, door, z_band)]
