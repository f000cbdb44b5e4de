"""Doorways found from a world's walls: the gap between collinear walls, and only when nothing stands in it."""

import numpy as np
import pybullet as p
import pytest

from simnav.config import WorldConfig
from simnav.sim.doorways import find_doorways, free_doorways
from simnav.sim.world_builder import build_world
from simnav.sim.world_spec import ObstacleSpec, SurfaceSpec, WorldSpec, wall_obstacle
from simnav.types import Pose2D

SURFACE = SurfaceSpec()
# A wall along y = 1 from x = -3 to 3 with a 0.9 m opening centred at x = 0.5.
WALLS = (wall_obstacle("west", (-3.0, 1.0), (0.0, 1.0), 0.1, 2.0, SURFACE),
         wall_obstacle("east", (1.0, 1.0), (3.0, 1.0), 0.1, 2.0, SURFACE))


def _world(obstacles, client):
    spec = WorldSpec(name="doors", obstacles=tuple(obstacles), ground=SurfaceSpec(), start=Pose2D(0.0, -2.0),
                     goal_xy=(0.0, 3.0), goal_tolerance_m=0.5, timeout_s=30.0, bounds_xy=(-4.0, -4.0, 4.0, 4.0))
    return build_world(spec, client, WorldConfig(texture_px=64), np.random.default_rng(0))


@pytest.fixture
def client():
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(cid)


def test_the_gap_between_two_collinear_walls_is_one_doorway() -> None:
    # wall_obstacle lengthens each box by its thickness: the ends face each other at x = 0.05 and 0.95.
    (door,) = find_doorways(WALLS, 0.6, 1.5)
    assert door.centre_xy == pytest.approx((0.5, 1.0))
    assert door.width_m == pytest.approx(0.9)
    assert abs(door.along_xy[0]) == pytest.approx(1.0)
    assert find_doorways(WALLS, 0.6, 0.8) == []  # narrower than the opening asked for
    low = tuple(ObstacleSpec(o.name, o.shape, (*o.position_m[:2], 0.2), size_m=(*o.size_m[:2], 0.4))
                for o in WALLS)
    assert find_doorways(low, 0.6, 1.5) == []  # 0.4 m boxes are not walls


def test_a_wall_across_the_gap_closes_it_and_furniture_in_it_makes_it_unfree(client: int) -> None:
    across = wall_obstacle("shut", (0.0, 1.0), (1.0, 1.0), 0.1, 2.0, SURFACE)
    assert find_doorways((*WALLS, across), 0.6, 1.5) == []
    assert len(free_doorways(_world(WALLS, client), 0.6, 1.5, (0.05, 0.45))) == 1
    crate = ObstacleSpec("crate", "box", (0.5, 1.2, 0.2), size_m=(0.3, 0.3, 0.4))
    world = _world((*WALLS, crate), client)
    assert len(find_doorways(world.spec.obstacles, 0.6, 1.5)) == 1
    assert free_doorways(world, 0.6, 1.5, (0.05, 0.45)) == []
    assert len(free_doorways(world, 0.6, 1.5, (0.5, 1.0))) == 1  # above the crate
