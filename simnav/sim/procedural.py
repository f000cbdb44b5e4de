"""Procedural worlds: `random:cluttered:SEED`, `random:corridor:SEED`, `random:office:SEED`.

Each generator draws everything from `numpy.random.default_rng(seed)`, so the same seed gives the same WorldSpec.
Start and goal are free and connected: obstacles are placed one at a time and any obstacle that would leave the
goal unreachable for a disc of the robot's radius (on a 5 cm grid) is dropped. Surfaces are drawn with
`textures.random_surface`, so about a third of them (and every painted wall) are weakly textured.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from simnav.errors import WorldError
from simnav.sim.solids import SolidIndex
from simnav.sim.textures import random_surface
from simnav.sim.world_spec import ObstacleSpec, SurfaceSpec, WorldSpec, wall_obstacle
from simnav.types import Pose2D

# A disc this wide must fit through every passage between start and goal: the Jackal is 0.51 x 0.43 m.
ROBOT_RADIUS_M = 0.3
_GRID_M = 0.05
_BAND = (0.0, 0.5)  # obstacles reaching into this height band block the robot


@dataclass
class _Layout:
    """A world under construction, with its free-space grid kept up to date."""

    name: str
    bounds: tuple[float, float, float, float]
    start: Pose2D
    goal: tuple[float, float]
    obstacles: list[ObstacleSpec] = field(default_factory=list)

    def __post_init__(self) -> None:
        xmin, ymin, xmax, ymax = self.bounds
        xs = np.arange(xmin + _GRID_M / 2, xmax, _GRID_M)
        ys = np.arange(ymin + _GRID_M / 2, ymax, _GRID_M)
        self._shape = (len(xs), len(ys))
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        self._cells = np.column_stack([X.ravel(), Y.ravel()])
        self._clearance = np.full(len(self._cells), np.inf)

    def _index(self, xy: tuple[float, float]) -> int:
        i = int((xy[0] - self.bounds[0]) / _GRID_M)
        j = int((xy[1] - self.bounds[1]) / _GRID_M)
        return int(np.clip(i, 0, self._shape[0] - 1)) * self._shape[1] + int(np.clip(j, 0, self._shape[1] - 1))

    def _connected(self, clearance: np.ndarray) -> bool:
        free = (clearance > ROBOT_RADIUS_M).reshape(self._shape)
        labels, _ = ndimage.label(free)
        a, b = labels.ravel()[self._index((self.start.x_m, self.start.y_m))], labels.ravel()[self._index(self.goal)]
        return bool(a and a == b)

    def try_add(self, obstacle: ObstacleSpec, keep_clear_m: float = 0.0, force: bool = False,
                meshes: dict | None = None) -> bool:
        """Add `obstacle` unless it blocks the route or comes within `keep_clear_m` of the start or goal."""
        solid = SolidIndex((obstacle,), meshes or {})
        # Only cells within the robot radius of the obstacle can change from free to blocked.
        reach = ROBOT_RADIUS_M + _GRID_M
        lo, hi = solid.bounds_xy()
        lo, hi = lo - reach, hi + reach
        near_cells = np.nonzero(np.all((self._cells >= lo) & (self._cells <= hi), axis=1))[0]
        clearance = self._clearance.copy()
        clearance[near_cells] = np.minimum(clearance[near_cells], solid.distance_xy(self._cells[near_cells], *_BAND))
        near = solid.distance_xy(np.array([[self.start.x_m, self.start.y_m], self.goal]), *_BAND)
        if not force and (near.min() < keep_clear_m + ROBOT_RADIUS_M or not self._connected(clearance)):
            return False
        self._clearance = clearance
        self.obstacles.append(obstacle)
        return True

    def route_length_m(self) -> float:
        """Length of the shortest 8-connected grid route from start to goal (m), by a wavefront."""
        free = (self._clearance > ROBOT_RADIUS_M).reshape(self._shape)
        reached = np.zeros_like(free)
        reached.ravel()[self._index((self.start.x_m, self.start.y_m))] = True
        goal = np.unravel_index(self._index(self.goal), self._shape)
        for steps in range(1, free.size):
            grown = ndimage.binary_dilation(reached, structure=np.ones((3, 3), bool)) & free
            if grown[goal]:
                return steps * _GRID_M * 1.08  # 8-connected steps undercount diagonal moves a little
            if (grown == reached).all():
                break
            reached = grown
        raise WorldError(f"procedural world {self.name}: the goal is not reachable (a generator bug)")

    def spec(self, ground: SurfaceSpec, tolerance_m: float = 0.5) -> WorldSpec:
        if not self._connected(self._clearance):
            raise WorldError(f"procedural world {self.name}: the goal is not reachable (a generator bug)")
        timeout = float(max(60.0, 10.0 * math.ceil(self.route_length_m())))  # BARN's 10 s per metre of route
        return WorldSpec(name=self.name, obstacles=tuple(self.obstacles), ground=ground, start=self.start,
                         goal_xy=self.goal, goal_tolerance_m=tolerance_m, timeout_s=timeout, bounds_xy=self.bounds)


def _random_obstacle(rng: np.random.Generator, name: str, xy: tuple[float, float]) -> ObstacleSpec:
    """A box (crate, bin, pillar) or a cylinder (barrel, post) standing on the ground."""
    surface = random_surface(rng, patterns=("noise", "wood", "tiles", "brick", "plain"))
    if rng.random() < 0.6:
        size = (float(rng.uniform(0.2, 1.0)), float(rng.uniform(0.2, 1.0)), float(rng.uniform(0.3, 1.5)))
        return ObstacleSpec(name=name, shape="box", position_m=(xy[0], xy[1], size[2] / 2),
                            yaw_rad=float(rng.uniform(-math.pi, math.pi)), surface=surface, size_m=size)
    r, h = float(rng.uniform(0.08, 0.4)), float(rng.uniform(0.3, 1.6))
    return ObstacleSpec(name=name, shape="cylinder", position_m=(xy[0], xy[1], h / 2),
                        yaw_rad=float(rng.uniform(-math.pi, math.pi)), surface=surface, radius_m=r, height_m=h)


def _perimeter(layout: _Layout, rng: np.random.Generator, height_m: float, thickness_m: float = 0.1) -> None:
    """Walls along the bounds (their inner faces on the bounds), one drawn surface each."""
    xmin, ymin, xmax, ymax = layout.bounds
    t = thickness_m / 2
    corners = [(xmin - t, ymin - t), (xmax + t, ymin - t), (xmax + t, ymax + t), (xmin - t, ymax + t)]
    for k in range(4):
        layout.try_add(wall_obstacle(f"boundary_{k}", corners[k], corners[(k + 1) % 4], thickness_m, height_m,
                                     random_surface(rng)), force=True)


def cluttered(seed: int) -> WorldSpec:
    """A walled field of crates, bins and barrels between a start on one side and a goal on the other."""
    rng = np.random.default_rng(seed)
    length, width = float(rng.uniform(8.0, 12.0)), float(rng.uniform(5.0, 8.0))
    start = Pose2D(0.8, float(width / 2 + rng.uniform(-1.0, 1.0)), 0.0)
    goal = (length - 0.8, float(width / 2 + rng.uniform(-1.5, 1.5)))
    layout = _Layout(f"random_cluttered_{seed}", (0.0, 0.0, length, width), start, goal)
    _perimeter(layout, rng, height_m=float(rng.uniform(0.6, 1.2)))
    target = int(rng.integers(12, 22) * length * width / 60.0)
    placed = 0
    for attempt in range(6 * target):
        if placed >= target:
            break
        xy = (float(rng.uniform(1.2, length - 1.0)), float(rng.uniform(0.3, width - 0.3)))
        placed += layout.try_add(_random_obstacle(rng, f"clutter_{attempt}", xy), keep_clear_m=0.5)
    ground = random_surface(rng, patterns=("noise", "tiles"), strength=float(rng.uniform(0.4, 1.0)),
                            scale_m=float(rng.uniform(1.0, 3.0)))
    return layout.spec(ground)


def _corridor_path(rng: np.random.Generator, width_m: float) -> list[np.ndarray]:
    """Waypoints of a corridor centre line: 3-5 straight legs with +-90 degree turns that never cross."""
    for _ in range(100):
        points, heading = [np.zeros(2)], 0.0
        for leg in range(int(rng.integers(3, 6))):
            if leg:
                heading += float(rng.choice([-1.0, 1.0])) * math.pi / 2
            step = float(rng.uniform(3.0, 7.0))
            points.append(points[-1] + step * np.array([math.cos(heading), math.sin(heading)]))
        if _legs_apart(points, width_m + 1.0):
            return [np.round(p, 6) for p in points]
    raise WorldError("random:corridor: could not draw a non-crossing corridor (a generator bug)")


def _legs_apart(points: list[np.ndarray], gap_m: float) -> bool:
    """Whether legs that are not neighbours stay `gap_m` apart (sampled every 10 cm)."""
    legs = zip(points, points[1:], strict=False)
    samples = [np.linspace(a, b, max(2, int(np.linalg.norm(b - a) / 0.1))) for a, b in legs]
    for i in range(len(samples)):
        for j in range(i + 2, len(samples)):
            d = np.linalg.norm(samples[i][:, None] - samples[j][None], axis=2)
            if d.min() < gap_m:
                return False
    return True


def corridor(seed: int) -> WorldSpec:
    """A closed corridor of 3-5 legs with right-angle turns, painted walls and a few boxes along them."""
    rng = np.random.default_rng(seed)
    width = float(rng.uniform(1.3, 2.0))
    points = _corridor_path(rng, width)
    h = width / 2
    dirs = [(b - a) / np.linalg.norm(b - a) for a, b in zip(points, points[1:], strict=False)]
    normals = [np.array([-d[1], d[0]]) for d in dirs]
    sides = []
    for sign in (1.0, -1.0):
        offset = [points[0] + sign * h * normals[0]]
        for k in range(1, len(points) - 1):
            # Miter joint: for a right angle the corner point sits at h along both legs' normals.
            n1, n2 = normals[k - 1], normals[k]
            offset.append(points[k] + sign * h * (n1 + n2) / (1.0 + float(n1 @ n2)))
        offset.append(points[-1] + sign * h * normals[-1])
        sides.append(offset)
    all_pts = np.concatenate(sides)
    margin = 0.3
    bounds = (float(all_pts[:, 0].min() - margin), float(all_pts[:, 1].min() - margin),
              float(all_pts[:, 0].max() + margin), float(all_pts[:, 1].max() + margin))
    start_xy = points[0] + 0.9 * dirs[0]
    goal = points[-1] - 0.9 * dirs[-1]
    layout = _Layout(f"random_corridor_{seed}", bounds,
                     Pose2D(float(start_xy[0]), float(start_xy[1]), math.atan2(dirs[0][1], dirs[0][0])),
                     (float(goal[0]), float(goal[1])))
    height, thickness = float(rng.uniform(2.0, 2.6)), 0.1
    for s, side in enumerate(sides):
        for k, (a, b) in enumerate(zip(side, side[1:], strict=False)):
            surface = random_surface(rng, patterns=("plain", "plain", "brick", "noise", "tiles"))
            layout.try_add(wall_obstacle(f"wall_{s}_{k}", tuple(a), tuple(b), thickness, height, surface), force=True)
    for end, (a, b) in (("start", (sides[0][0], sides[1][0])), ("end", (sides[0][-1], sides[1][-1]))):
        layout.try_add(wall_obstacle(f"wall_{end}", tuple(a), tuple(b), thickness, height, random_surface(rng)),
                       force=True)
    for attempt in range(int(rng.integers(3, 8)) * 3):
        leg = int(rng.integers(len(dirs)))
        t = float(rng.uniform(0.15, 0.85))
        size = (float(rng.uniform(0.3, 0.9)), float(rng.uniform(0.25, 0.5)), float(rng.uniform(0.4, 1.4)))
        side = float(rng.choice([-1.0, 1.0]))
        centre = points[leg] + t * (points[leg + 1] - points[leg]) + side * (h - size[1] / 2 - 0.06) * normals[leg]
        box = ObstacleSpec(name=f"box_{attempt}", shape="box", position_m=(float(centre[0]), float(centre[1]),
                           size[2] / 2), yaw_rad=math.atan2(dirs[leg][1], dirs[leg][0]), surface=random_surface(rng),
                           size_m=size)
        layout.try_add(box, keep_clear_m=0.6)
    floor = random_surface(rng, patterns=("tiles", "wood", "noise"), scale_m=float(rng.uniform(0.8, 2.0)))
    return layout.spec(floor)


def office(seed: int) -> WorldSpec:
    """A grid of 2x2 to 3x3 rooms joined by doorways (a random spanning tree plus a few loops), with furniture."""
    rng = np.random.default_rng(seed)
    nx, ny = int(rng.integers(2, 4)), int(rng.integers(2, 4))
    xs = np.concatenate([[0.0], np.cumsum(rng.uniform(3.0, 5.0, nx))])
    ys = np.concatenate([[0.0], np.cumsum(rng.uniform(3.0, 5.0, ny))])
    rooms = [(i, j) for i in range(nx) for j in range(ny)]
    doors = _door_edges(rng, nx, ny)
    first = rooms[int(rng.integers(len(rooms)))]
    last = max(rooms, key=lambda r: (_room_hops(first, r, doors), rng.random()))

    def room_point(room: tuple[int, int]) -> tuple[float, float]:
        i, j = room
        return (float(rng.uniform(xs[i] + 0.9, xs[i + 1] - 0.9)), float(rng.uniform(ys[j] + 0.9, ys[j + 1] - 0.9)))

    sx, sy = room_point(first)
    layout = _Layout(f"random_office_{seed}", (0.0, 0.0, float(xs[-1]), float(ys[-1])),
                     Pose2D(sx, sy, float(rng.uniform(-math.pi, math.pi))), room_point(last))
    height, thickness = float(rng.uniform(2.2, 2.8)), 0.1
    paint = [random_surface(rng, patterns=("plain", "plain", "brick", "noise")) for _ in range(3)]
    _perimeter(layout, rng, height, thickness)
    # Interior walls: one per shared room edge, split by a doorway where the door graph has an edge.
    for i in range(nx):
        for j in range(ny):
            for di, dj in ((1, 0), (0, 1)):
                if i + di >= nx or j + dj >= ny:
                    continue
                if di:  # wall at x = xs[i+1] between y = ys[j] .. ys[j+1]
                    a, b = (xs[i + 1], ys[j]), (xs[i + 1], ys[j + 1])
                else:
                    a, b = (xs[i], ys[j + 1]), (xs[i + 1], ys[j + 1])
                has_door = frozenset({(i, j), (i + di, j + dj)}) in doors
                for k, (p0, p1) in enumerate(_split_for_door(rng, np.array(a), np.array(b), has_door)):
                    layout.try_add(wall_obstacle(f"wall_{i}_{j}_{di}{dj}_{k}", tuple(p0), tuple(p1), thickness,
                                                 height, paint[int(rng.integers(len(paint)))]), force=True)
    furniture = (("desk", (1.2, 0.6, 0.75)), ("cabinet", (0.5, 0.45, 1.2)), ("bookcase", (1.0, 0.35, 1.8)),
                 ("bin", (0.35, 0.35, 0.6)))
    for room in rooms:
        i, j = room
        for k in range(int(rng.integers(1, 5))):
            kind, size = furniture[int(rng.integers(len(furniture)))]
            along_x = rng.random() < 0.5
            if along_x:  # against the room's bottom or top wall
                x = float(rng.uniform(xs[i] + size[0] / 2 + 0.1, xs[i + 1] - size[0] / 2 - 0.1))
                top = rng.random() < 0.5
                y = ys[j + 1] - size[1] / 2 - 0.06 if top else ys[j] + size[1] / 2 + 0.06
                yaw = 0.0
            else:  # against the left or right wall
                y = float(rng.uniform(ys[j] + size[0] / 2 + 0.1, ys[j + 1] - size[0] / 2 - 0.1))
                right = rng.random() < 0.5
                x = xs[i + 1] - size[1] / 2 - 0.06 if right else xs[i] + size[1] / 2 + 0.06
                yaw = math.pi / 2
            surface = random_surface(rng, patterns=("wood", "noise", "plain", "tiles"))
            layout.try_add(ObstacleSpec(name=f"{kind}_{i}_{j}_{k}", shape="box", position_m=(float(x), float(y),
                           size[2] / 2), yaw_rad=yaw, surface=surface, size_m=size), keep_clear_m=0.4)
    floor = random_surface(rng, patterns=("tiles", "wood", "noise"), scale_m=float(rng.uniform(0.8, 2.0)))
    return layout.spec(floor)


def _door_edges(rng: np.random.Generator, nx: int, ny: int) -> set[frozenset]:
    """Doors between grid rooms: a random spanning tree (every room reachable) plus each other edge with p = 0.25."""
    edges = [((i, j), (i + di, j + dj)) for i in range(nx) for j in range(ny) for di, dj in ((1, 0), (0, 1))
             if i + di < nx and j + dj < ny]
    order = rng.permutation(len(edges))
    parent = {(i, j): (i, j) for i in range(nx) for j in range(ny)}

    def root(r: tuple[int, int]) -> tuple[int, int]:
        while parent[r] != r:
            r = parent[r]
        return r

    doors = set()
    for k in order:
        a, b = edges[k]
        if root(a) != root(b):
            parent[root(a)] = root(b)
            doors.add(frozenset((a, b)))
        elif rng.random() < 0.25:
            doors.add(frozenset((a, b)))
    return doors


def _room_hops(a: tuple[int, int], b: tuple[int, int], doors: set[frozenset]) -> int:
    """Number of doorways on the way from room a to room b (breadth-first)."""
    frontier, seen, hops = {a}, {a}, 0
    while b not in frontier:
        frontier = {r for d in doors for r in d if (d - {r}) & frontier} - seen
        seen |= frontier
        hops += 1
    return hops


def _split_for_door(rng: np.random.Generator, a: np.ndarray, b: np.ndarray,
                    door: bool) -> list[tuple[np.ndarray, np.ndarray]]:
    """The wall a-b, or the two pieces either side of a 0.9-1.2 m doorway placed at random along it."""
    if not door:
        return [(a, b)]
    length = float(np.linalg.norm(b - a))
    u = (b - a) / length
    w = float(rng.uniform(0.9, 1.2))
    c = float(rng.uniform(0.4 + w / 2, length - 0.4 - w / 2))
    return [(a, a + (c - w / 2) * u), (a + (c + w / 2) * u, b)]


GENERATORS: dict[str, Callable[[int], WorldSpec]] = {"cluttered": cluttered, "corridor": corridor,
                                                     "office": office}


def generate(kind: str, seed: int) -> WorldSpec:
    """The procedural world `random:KIND:SEED`.

    Raises:
        WorldError: unknown kind or negative seed.
    """
    if kind not in GENERATORS:
        raise WorldError(f"random:{kind}: unknown generator; choose one of {', '.join(GENERATORS)}")
    if seed < 0:
        raise WorldError(f"random:{kind}:{seed}: the seed must be >= 0")
    return GENERATORS[kind](seed)


def is_reachable(spec: WorldSpec, robot_radius_m: float = ROBOT_RADIUS_M) -> bool:
    """Whether a disc of `robot_radius_m` can travel from the start to the goal of `spec` inside its bounds.

    Obstacles reaching into the 0-0.5 m band block; the check runs on a 5 cm grid (a disc that only just fits may
    be judged either way).
    """
    layout = _Layout(spec.name, spec.bounds_xy, spec.start, spec.goal_xy)
    meshes = _meshes_of(spec)
    for obstacle in spec.obstacles:
        layout.try_add(obstacle, force=True, meshes=meshes)
    free = (layout._clearance > robot_radius_m).reshape(layout._shape)
    labels, _ = ndimage.label(free)
    flat = labels.ravel()
    a, b = flat[layout._index((spec.start.x_m, spec.start.y_m))], flat[layout._index(spec.goal_xy)]
    return bool(a and a == b)


def _meshes_of(spec: WorldSpec) -> dict:
    from simnav.sim.meshes import load_uv_mesh

    return {o.mesh_file: load_uv_mesh(o.mesh_file) for o in spec.obstacles if o.shape == "mesh"}
