"""World sources, the builder and the ground-truth geometry queries, on real pybullet in DIRECT mode."""

import json
import math
import time
from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from simnav.config import WorldConfig
from simnav.errors import WorldError
from simnav.resources import worlds_dir
from simnav.sim.procedural import is_reachable
from simnav.sim.world_builder import BuiltWorld, build_world, random_lighting
from simnav.sim.world_sources import resolve_world
from simnav.sim.world_spec import ObstacleSpec, SurfaceSpec, WorldSpec, wall_obstacle
from simnav.types import Lighting, Pose2D

FAST = WorldConfig(texture_px=64)


@pytest.fixture
def client():
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(cid)


def _build(spec: WorldSpec, client: int, cfg: WorldConfig = FAST, seed: int = 0) -> BuiltWorld:
    return build_world(spec, client, cfg, np.random.default_rng(seed))


def _spec(obstacles, name="test") -> WorldSpec:
    return WorldSpec(name=name, obstacles=tuple(obstacles), ground=SurfaceSpec(), start=Pose2D(-3.0, 0.0),
                     goal_xy=(3.0, 0.0), goal_tolerance_m=0.5, timeout_s=30.0, bounds_xy=(-4.0, -4.0, 4.0, 4.0))


@pytest.mark.parametrize("path", sorted(worlds_dir().glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_yaml_world_loads_builds_and_has_a_route(path: Path, client: int) -> None:
    spec = resolve_world(path.stem)
    assert spec == resolve_world(str(path))
    world = _build(spec, client)
    assert len(world.body_names) == len(spec.obstacles) > 5
    assert world.ground_id not in world.body_names
    assert p.getNumBodies(physicsClientId=client) == len(spec.obstacles) + 1
    free = world.distance_xy(np.array([[spec.start.x_m, spec.start.y_m], spec.goal_xy]))
    assert (free > 0.3).all(), f"start or goal of {spec.name} is within 0.3 m of an obstacle"
    assert is_reachable(spec)


@pytest.mark.parametrize("index", [1, 299])
def test_barn_world_builds_with_its_cylinders_fast(index: int, client: int) -> None:
    data = json.loads((worlds_dir() / "barn" / f"world_{index:03d}.json").read_text())
    spec = resolve_world(f"barn:{index}")
    t0 = time.perf_counter()
    world = _build(spec, client, WorldConfig())
    build_s = time.perf_counter() - t0
    assert len(world.body_names) == len(data["cylinder_centres_xyz_m"]) == len(spec.obstacles)
    assert build_s < 2.0  # about 0.2 s here; generous for slow CI machines
    assert spec.start == Pose2D(-2.25, 3.0, 1.57) and spec.goal_xy == (-2.25, 13.0)
    assert spec.goal_tolerance_m == 1.0 and spec.timeout_s == 100.0
    ref = spec.reference_path_xy
    assert ref[0] == (-2.25, 3.0) and ref[-1] == (-2.25, 13.0) and len(ref) == len(data["path_cells_row_col"]) + 2
    r, c = data["path_cells_row_col"][3]
    assert ref[4] == pytest.approx((0.15 * r - 4.575, 0.15 * c + 5.075))
    assert 10.0 <= spec.reference_path_length_m() <= 14.0
    # Cylinders stand half above the ground: 0.5 m high, 0.075 m radius.
    x, y, _ = data["cylinder_centres_xyz_m"][0]
    assert world.contains(np.array([[x, y, 0.45], [x + 0.07, y, 0.1], [x, y, 0.55], [x + 0.08, y, 0.1]])).tolist() \
        == [True, True, False, False]
    pos, _ = p.getBasePositionAndOrientation(next(iter(world.body_names)), physicsClientId=client)
    assert pos == pytest.approx((x, y, 0.0))
    assert is_reachable(spec)


def test_barn_json_path_is_a_source(tmp_path: Path) -> None:
    src = worlds_dir() / "barn" / "world_002.json"
    copy = tmp_path / "mine.json"
    copy.write_text(src.read_text())
    assert resolve_world(str(copy)).obstacles == resolve_world("barn:2").obstacles


@pytest.mark.parametrize("source, words", [("barn:6", "multiples of 6"), ("barn:300", "0..299"),
                                           ("barn:x", "barn:N"), ("random:maze:1", "cluttered"),
                                           ("random:office", "random:KIND:SEED"), ("no_such_world", "office")])
def test_bad_sources_raise_world_error(source: str, words: str) -> None:
    with pytest.raises(WorldError, match=words):
        resolve_world(source)


@pytest.mark.parametrize("kind", ["cluttered", "corridor", "office"])
def test_procedural_worlds_are_seeded_reachable_and_varied(kind: str, client: int) -> None:
    a, b, c = (resolve_world(f"random:{kind}:{s}") for s in (5, 5, 6))
    assert a == b
    assert a != c
    for spec in (a, c):
        assert is_reachable(spec)
        xmin, ymin, xmax, ymax = spec.bounds_xy
        for x, y in ((spec.start.x_m, spec.start.y_m), spec.goal_xy):
            assert xmin < x < xmax and ymin < y < ymax
        assert math.hypot(spec.goal_xy[0] - spec.start.x_m, spec.goal_xy[1] - spec.start.y_m) > 3.0
    strengths = [o.surface.strength for s in (a, c) for o in s.obstacles]
    assert min(strengths) < 0.35 < max(strengths), "some surfaces must be weakly textured, some richly"
    world = _build(a, client)
    assert len(world.body_names) == len(a.obstacles)


def test_contains_and_distance_on_known_primitives(client: int) -> None:
    box = ObstacleSpec("box", "box", (0.0, 0.0, 0.5), yaw_rad=math.pi / 4, size_m=(2.0, 1.0, 1.0))
    cyl = ObstacleSpec("cyl", "cylinder", (3.0, 0.0, 0.5), radius_m=0.5, height_m=1.0)
    ball = ObstacleSpec("ball", "sphere", (0.0, 3.0, 1.5), radius_m=0.5)  # floats above the 0-0.5 m band
    lying = ObstacleSpec("lying", "cylinder", (-3.0, 0.0, 0.2), pitch_rad=math.pi / 2, radius_m=0.2, height_m=2.0)
    world = _build(_spec([box, cyl, ball, lying]), client)
    c45 = math.cos(math.pi / 4)
    pts = np.array([
        [0.0, 0.0, 0.5], [0.9 * c45, 0.9 * c45, 0.1], [1.1 * c45, 1.1 * c45, 0.5], [0.0, 0.0, 1.01],
        [3.0, 0.45, 0.9], [3.0, 0.55, 0.5], [0.0, 3.0, 1.95], [0.0, 3.0, 2.05], [-2.1, 0.0, 0.2], [-3.0, 0.0, 0.45],
        [-3.0, 0.0, 0.39], [0.0, 0.0, -0.1],
    ])
    assert world.contains(pts).tolist() == [True, True, False, False, True, False, True, False, True, False, True,
                                            False]
    q = np.array([[0.0, 0.0], [3.0, 1.5], [0.0, 3.0], [-3.0, 1.0], [2.0 * c45 + 1.0 * c45, 0.0]])
    d = world.distance_xy(q)
    assert d[0] == 0.0
    assert d[1] == pytest.approx(1.0)
    # The sphere does not reach into 0-0.5 m; the nearest footprint to (0, 3) is the box corner region.
    assert d[2] > 1.0
    assert d[3] == pytest.approx(0.8, abs=0.01)  # the lying cylinder's footprint: 2 m x 0.4 m along x
    # (3 cos45, 0) is 1.118 m from the rotated box (local offset (0.5, 1.0) beyond its half extents), nearer the
    # cylinder's rim.
    assert d[4] == pytest.approx(3.0 - 3.0 * c45 - 0.5)
    assert world.distance_xy(np.array([[0.0, 3.0]]), 1.2, 1.8)[0] == 0.0  # the sphere is in its own band
    assert world.distance_xy(np.zeros((0, 2))).shape == (0,)
    assert world.contains(np.zeros((0, 3))).shape == (0,)


def test_box_distance_matches_brute_force() -> None:
    from simnav.sim.solids import SolidIndex

    rng = np.random.default_rng(1)
    boxes = [ObstacleSpec(f"b{i}", "box", (*rng.uniform(-3, 3, 2), 0.4), yaw_rad=float(rng.uniform(-3, 3)),
                          size_m=tuple(rng.uniform(0.2, 1.5, 3))) for i in range(8)]
    index = SolidIndex(tuple(boxes), {})
    q = rng.uniform(-4, 4, (300, 2))
    # Reference: the textbook rectangle distance in each box's own frame, |max(|local| - half, 0)|.
    brute = np.full(len(q), np.inf)
    for b in boxes:
        c, s = math.cos(b.yaw_rad), math.sin(b.yaw_rad)
        local = (q - b.position_m[:2]) @ np.array([[c, -s], [s, c]])
        excess = np.maximum(np.abs(local) - np.asarray(b.size_m[:2]) / 2, 0.0)
        brute = np.minimum(brute, np.linalg.norm(excess, axis=1))
    assert np.allclose(index.distance_xy(q), brute, atol=1e-9)
    inside3d = index.contains(np.column_stack([q, np.full(len(q), 0.4)]))
    assert ((index.distance_xy(q) == 0.0) == inside3d).mean() > 0.99


def test_clearance_of_a_footprint_is_exact_among_many_obstacles() -> None:
    """distance_xy skips the footprints that cannot be nearest; it must give what each one alone would."""
    from simnav.sim.solids import SolidIndex

    rng = np.random.default_rng(4)
    obstacles = [ObstacleSpec(f"c{i}", "cylinder", (*rng.uniform(-6, 6, 2), 0.5),
                              radius_m=float(rng.uniform(0.05, 0.4)), height_m=1.0) for i in range(60)]
    obstacles += [ObstacleSpec(f"b{i}", "box", (*rng.uniform(-6, 6, 2), 0.4), yaw_rad=float(rng.uniform(-3, 3)),
                               size_m=tuple(rng.uniform(0.2, 1.5, 3))) for i in range(10)]
    index = SolidIndex(tuple(obstacles), {})
    singles = [SolidIndex((o,), {}) for o in obstacles]
    for _ in range(20):
        # A robot-sized cluster of points, as a trial's footprint outline.
        q = rng.uniform(-7, 7, 2) + rng.uniform(-0.3, 0.3, (40, 2))
        brute = np.min([single.distance_xy(q) for single in singles], axis=0)
        assert np.array_equal(index.distance_xy(q), brute)


def test_mesh_obstacle_geometry_follows_its_parts(client: int) -> None:
    spec = resolve_world("warehouse")
    world = _build(spec, client)
    shelf = next(o for o in spec.obstacles if o.name == "shelf_a1")
    x, y = shelf.position_m[:2]
    # Boards are at 0.1 m and higher; between them a shelf is empty; posts stand at the corners.
    assert world.contains(np.array([[x, y, 0.115], [x, y, 0.4], [x + 1.17, y + 0.27, 1.0]])).tolist() == \
        [True, False, True]
    assert world.distance_xy(np.array([[x, y + 0.8]]))[0] == pytest.approx(0.5, abs=1e-6)


def test_wall_sugar_makes_a_box_closing_corners() -> None:
    wall = wall_obstacle("w", (0.0, 0.0), (4.0, 0.0), 0.1, 2.5, SurfaceSpec())
    assert wall.shape == "box" and wall.size_m == pytest.approx((4.1, 0.1, 2.5))
    assert wall.position_m == pytest.approx((2.0, 0.0, 1.25))


def test_mesh_without_uvs_fails_with_the_file_and_the_fix(tmp_path: Path, client: int) -> None:
    import trimesh

    obj = tmp_path / "plain.obj"
    trimesh.creation.box((1, 1, 1)).export(obj)
    scene = tmp_path / "scene.yaml"
    scene.write_text("start: [0, 0, 0]\ngoal: [3, 0]\ngoal_tolerance_m: 0.5\ntimeout_s: 10\n"
                     "obstacles:\n  - mesh: {file: plain.obj}\n    position: [1.5, 1.5]\n")
    spec = resolve_world(str(scene))
    with pytest.raises(WorldError, match=r"plain\.obj has no UV coordinates.*export it with UVs"):
        _build(spec, client)


def test_missing_and_malformed_yaml_fail_with_file_and_line(tmp_path: Path) -> None:
    with pytest.raises(WorldError, match="not found"):
        resolve_world(str(tmp_path / "absent.yaml"))
    bad = tmp_path / "bad.yaml"
    bad.write_text("start: [0, 0, 0]\ngoal: [1, 0\nobstacles: []\n")
    with pytest.raises(WorldError, match=r"bad\.yaml:\d+: malformed YAML"):
        resolve_world(str(bad))
    typo = tmp_path / "typo.yaml"
    typo.write_text("start: [0, 0, 0]\ngoal: [3, 0]\ngoal_tolerance_m: 0.5\ntimeout_s: 10\nobstacles:\n"
                    "  - box: {size: [1, 1, 1]}\n    position: [1, 1]\n  - box: {sise: [1, 1, 1]}\n")
    with pytest.raises(WorldError, match=r"typo\.yaml:8: obstacles\[1\]\.box\.sise: unknown key"):
        resolve_world(str(typo))
    missing_mesh = tmp_path / "mesh.yaml"
    missing_mesh.write_text("start: [0, 0, 0]\ngoal: [3, 0]\ngoal_tolerance_m: 0.5\ntimeout_s: 10\nobstacles:\n"
                            "  - mesh: {file: nothere.obj}\n    position: [1, 1]\n")
    with pytest.raises(WorldError, match=r"mesh\.yaml:6: .*nothere\.obj not found"):
        resolve_world(str(missing_mesh))
    no_goal = tmp_path / "nogoal.yaml"
    no_goal.write_text("start: [0, 0, 0]\ngoal_tolerance_m: 0.5\ntimeout_s: 10\nobstacles: []\n")
    with pytest.raises(WorldError, match="goal: missing"):
        resolve_world(str(no_goal))


def test_lighting_and_textures_follow_the_config_and_the_rng(client: int) -> None:
    spec = resolve_world("random:cluttered:2")
    plain = _build(spec, client)
    assert plain.lighting == spec.lighting
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    assert random_lighting(rng_a) == random_lighting(rng_b)
    lit = random_lighting(np.random.default_rng(4))
    assert isinstance(lit, Lighting) and lit.direction[2] > 0
    cfg = WorldConfig(texture_px=64, randomize_lighting=True, randomize_textures=True, light_direction=(0, 0, 1))
    other = p.connect(p.DIRECT)
    try:
        randomised = build_world(spec, other, cfg, np.random.default_rng(9))
        assert randomised.lighting != spec.lighting
        randomised.randomize_appearance(np.random.default_rng(10))
    finally:
        p.disconnect(other)
