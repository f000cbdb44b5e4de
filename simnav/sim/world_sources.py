"""Turn a world source string into a WorldSpec: YAML scenes, BARN worlds, procedural generators.

Sources:
    "office"                  a YAML scene shipped in worlds/ (by name)
    "worlds/office.yaml"      any path to a YAML scene (format: simnav.sim.world_spec's module docstring)
    "barn:N"                  BARN world N shipped in worlds/barn/ (indices not a multiple of 6)
    "path/to/world_001.json"  any file in the BARN JSON format
    "random:KIND:SEED"        a procedural world, KIND in cluttered, corridor, office; same seed, same world
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from simnav.config import NumberLoader
from simnav.errors import WorldError
from simnav.resources import worlds_dir
from simnav.sim.barn import load_barn_file, load_barn_world
from simnav.sim.procedural import GENERATORS, generate
from simnav.sim.world_spec import ObstacleSpec, SurfaceSpec, WorldSpec, wall_obstacle
from simnav.types import Lighting, Pose2D

_TOP_KEYS = ("name", "start", "goal", "goal_tolerance_m", "timeout_s", "bounds", "lighting", "ground", "surfaces",
             "obstacles")
_REQUIRED_TOP = ("start", "goal", "goal_tolerance_m", "timeout_s", "obstacles")
_SURFACE_KEYS = ("pattern", "colors", "strength", "scale_m")
_OBSTACLE_KEYS = ("name", "position", "roll", "pitch", "yaw", "surface")
_SHAPE_KEYS = {"box": ("size",), "cylinder": ("radius", "height"), "sphere": ("radius",),
               "mesh": ("file", "scale"), "wall": ("from", "to", "thickness", "height")}
_LIGHT_KEYS = ("direction", "color", "ambient", "diffuse", "specular", "shadows")


def resolve_world(source: str) -> WorldSpec:
    """The WorldSpec a source string names (see the module docstring for the forms).

    Raises:
        WorldError: unknown name, missing or malformed file, bad BARN index, unknown generator.
    """
    source = source.strip()
    if source.startswith("barn:"):
        index = source.split(":", 1)[1]
        if not index.isdigit():
            raise WorldError(f"world {source!r}: expected barn:N with N a BARN index, e.g. barn:1")
        return load_barn_world(int(index))
    if source.startswith("random:"):
        parts = source.split(":")
        if len(parts) != 3 or not parts[2].lstrip("-").isdigit():
            raise WorldError(f"world {source!r}: expected random:KIND:SEED, KIND in {', '.join(GENERATORS)}")
        return generate(parts[1], int(parts[2]))
    path = Path(source)
    if path.suffix.lower() == ".json":
        return load_barn_file(path)
    if path.suffix.lower() in (".yaml", ".yml") or path.is_file():
        if not path.is_file() and not path.is_absolute() and (worlds_dir().parent / path).is_file():
            path = worlds_dir().parent / path  # "worlds/office.yaml" from anywhere, like the shipped name
        return load_yaml_world(path)
    named = worlds_dir() / f"{source}.yaml"
    if named.is_file():
        return load_yaml_world(named)
    available = ", ".join(sorted(p.stem for p in worlds_dir().glob("*.yaml")))
    raise WorldError(f"world {source!r} not found: give a shipped name ({available}), a YAML or BARN JSON path, "
                     f"barn:N or random:KIND:SEED")


# ---------------------------------------------------------------------------------------------------------------
# YAML scenes
# ---------------------------------------------------------------------------------------------------------------


class _Mapping(dict):
    """A YAML mapping that remembers the line of each key (1-based) for error messages."""

    line: int = 0
    key_lines: dict[Any, int]


class _LineLoader(NumberLoader):
    """A safe loader whose mappings record line numbers."""


def _construct_mapping(loader: _LineLoader, node: yaml.MappingNode) -> _Mapping:
    loader.flatten_mapping(node)
    mapping = _Mapping()
    mapping.line, mapping.key_lines = node.start_mark.line + 1, {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        mapping[key] = loader.construct_object(value_node, deep=True)
        mapping.key_lines[key] = key_node.start_mark.line + 1
    return mapping


_LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


class _Reader:
    """Checks values of one YAML file and raises WorldError naming the file, line and dotted key."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, key: str, message: str, line: int | None = None) -> WorldError:
        where = f"{self.path}:{line}" if line else str(self.path)
        return WorldError(f"{where}: {key}: {message}")

    def mapping(self, value: Any, key: str, allowed: tuple[str, ...], line: int | None = None) -> _Mapping:
        if not isinstance(value, dict):
            raise self.fail(key, f"expected a mapping with keys {', '.join(allowed)}", line)
        for k in value:
            if k not in allowed:
                raise self.fail(f"{key}.{k}" if key else str(k), f"unknown key; allowed keys are {', '.join(allowed)}",
                                _line(value, k))
        return value

    def number(self, m: _Mapping, k: str, key: str, positive: bool = False) -> float:
        v = m[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(f"{key}.{k}".lstrip("."), f"expected a number, got {v!r}", _line(m, k))
        if positive and not v > 0:
            raise self.fail(f"{key}.{k}".lstrip("."), f"must be > 0, got {v!r}", _line(m, k))
        return float(v)

    def vector(self, m: _Mapping, k: str, key: str, lengths: tuple[int, ...]) -> tuple[float, ...]:
        v = m[k]
        if (not isinstance(v, (list, tuple)) or len(v) not in lengths
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v)):
            want = " or ".join(str(n) for n in lengths)
            raise self.fail(f"{key}.{k}".lstrip("."), f"expected a list of {want} numbers, got {v!r}", _line(m, k))
        return tuple(float(x) for x in v)


def _line(m: Any, k: Any) -> int | None:
    return getattr(m, "key_lines", {}).get(k) or getattr(m, "line", None)


def load_yaml_world(path: Path | str) -> WorldSpec:
    """Read a YAML scene file (format in simnav.sim.world_spec's module docstring).

    Raises:
        WorldError: missing file, malformed YAML, unknown key, wrong type or bad value (naming file, line, key).
    """
    path = Path(path)
    if not path.is_file():
        raise WorldError(f"world file {path} not found; pass an existing YAML scene or a shipped world name")
    try:
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=_LineLoader)  # noqa: S506 - a SafeLoader subclass
    except UnicodeDecodeError:
        raise WorldError(f"world file {path}: not UTF-8 text; save it as UTF-8") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f":{mark.line + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "cannot be parsed"
        raise WorldError(f"{path}{where}: malformed YAML ({problem}); fix the syntax") from None
    r = _Reader(path)
    top = r.mapping(data, "", _TOP_KEYS, 1)
    for k in _REQUIRED_TOP:
        if k not in top:
            raise r.fail(k, f"missing; a world needs {', '.join(_REQUIRED_TOP)}", top.line)
    surfaces: dict[str, SurfaceSpec] = {}
    if "surfaces" in top:
        named = r.mapping(top["surfaces"], "surfaces", tuple(top["surfaces"] or ()), _line(top, "surfaces"))
        for name, value in named.items():
            surfaces[str(name)] = _surface(r, value, f"surfaces.{name}", _line(named, name), {})
    ground = _surface(r, top["ground"], "ground", _line(top, "ground"), surfaces) if "ground" in top else \
        SurfaceSpec(pattern="noise", colors=((0.5, 0.5, 0.48), (0.35, 0.35, 0.34)), strength=0.8, scale_m=2.0)
    items = top["obstacles"] or []
    if not isinstance(items, list):
        raise r.fail("obstacles", "expected a list of obstacles", _line(top, "obstacles"))
    obstacles = tuple(_obstacle(r, item, i, surfaces, _line(top, "obstacles")) for i, item in enumerate(items))
    x, y, yaw = r.vector(top, "start", "", (2, 3)) + ((0.0,) if len(top["start"]) == 2 else ())
    goal = r.vector(top, "goal", "", (2,))
    bounds = r.vector(top, "bounds", "", (4,)) if "bounds" in top else _default_bounds(obstacles, (x, y), goal)
    lighting = _lighting(r, top["lighting"], _line(top, "lighting")) if "lighting" in top else Lighting()
    name = top.get("name", path.stem)
    if not isinstance(name, str):
        raise r.fail("name", f"expected a string, got {name!r}", _line(top, "name"))
    try:
        return WorldSpec(name=name, obstacles=obstacles, ground=ground, start=Pose2D(x, y, yaw),
                         goal_xy=(goal[0], goal[1]), goal_tolerance_m=r.number(top, "goal_tolerance_m", "", True),
                         timeout_s=r.number(top, "timeout_s", "", True), bounds_xy=bounds, lighting=lighting)
    except WorldError as exc:
        raise WorldError(f"{path}: {exc}") from None


def _default_bounds(obstacles: tuple[ObstacleSpec, ...], start: tuple[float, float],
                    goal: tuple[float, ...]) -> tuple[float, float, float, float]:
    """The obstacles' centres, start and goal, grown by 1 m (a rough box when a scene gives no bounds)."""
    xs = [o.position_m[0] for o in obstacles] + [start[0], goal[0]]
    ys = [o.position_m[1] for o in obstacles] + [start[1], goal[1]]
    return (min(xs) - 1.0, min(ys) - 1.0, max(xs) + 1.0, max(ys) + 1.0)


def _surface(r: _Reader, value: Any, key: str, line: int | None, named: dict[str, SurfaceSpec]) -> SurfaceSpec:
    if isinstance(value, str):
        if value not in named:
            raise r.fail(key, f"unknown surface {value!r}; named surfaces are {', '.join(named) or 'none'}", line)
        return named[value]
    m = r.mapping(value, key, _SURFACE_KEYS, line)
    kwargs: dict[str, Any] = {}
    if "pattern" in m:
        kwargs["pattern"] = m["pattern"]
    if "colors" in m:
        colors = m["colors"]
        if not isinstance(colors, list) or not colors:
            raise r.fail(f"{key}.colors", "expected a list of [r, g, b] colours", _line(m, "colors"))
        kwargs["colors"] = tuple(r.vector({"c": c}, "c", f"{key}.colors[{i}]", (3,)) for i, c in enumerate(colors))
    if "strength" in m:
        kwargs["strength"] = r.number(m, "strength", key)
    if "scale_m" in m:
        kwargs["scale_m"] = r.number(m, "scale_m", key, positive=True)
    try:
        return SurfaceSpec(**kwargs)
    except WorldError as exc:
        raise r.fail(key, str(exc), line) from None


def _obstacle(r: _Reader, item: Any, i: int, surfaces: dict[str, SurfaceSpec], list_line: int | None) -> ObstacleSpec:
    key = f"obstacles[{i}]"
    if not isinstance(item, dict):
        raise r.fail(key, "expected a mapping with one shape key (box, cylinder, sphere, mesh, wall)", list_line)
    shapes = [k for k in item if k in _SHAPE_KEYS]
    m = r.mapping(item, key, _OBSTACLE_KEYS + tuple(_SHAPE_KEYS), list_line)
    if len(shapes) != 1:
        raise r.fail(key, f"needs exactly one shape key of {', '.join(_SHAPE_KEYS)}, got {shapes or 'none'}", m.line)
    shape = shapes[0]
    dims = r.mapping(m[shape], f"{key}.{shape}", _SHAPE_KEYS[shape], _line(m, shape))
    dkey = f"{key}.{shape}"
    required = {"box": ("size",), "cylinder": ("radius", "height"), "sphere": ("radius",), "mesh": ("file",),
                "wall": ("from", "to", "thickness", "height")}[shape]
    for k in required:
        if k not in dims:
            raise r.fail(f"{dkey}.{k}", f"missing; a {shape} needs {', '.join(required)}", dims.line)
    name = str(m.get("name", f"{shape}_{i}"))
    surface = _surface(r, m["surface"], f"{key}.surface", _line(m, "surface"), surfaces) if "surface" in m \
        else SurfaceSpec()
    if shape == "wall":
        if "position" in m or any(a in m for a in ("roll", "pitch", "yaw")):
            raise r.fail(key, "a wall is placed by its from/to points; drop position/roll/pitch/yaw", m.line)
        thickness, height = r.number(dims, "thickness", dkey, True), r.number(dims, "height", dkey, True)
        try:
            return wall_obstacle(name, r.vector(dims, "from", dkey, (2,)), r.vector(dims, "to", dkey, (2,)),
                                 thickness, height, surface)
        except WorldError as exc:
            raise r.fail(dkey, str(exc), dims.line) from None
    angles = {a: r.number(m, a, key) if a in m else 0.0 for a in ("roll", "pitch", "yaw")}
    kwargs: dict[str, Any] = {}
    if shape == "box":
        kwargs["size_m"] = r.vector(dims, "size", dkey, (3,))
        rest_z = kwargs["size_m"][2] / 2
    elif shape == "cylinder":
        kwargs["radius_m"] = r.number(dims, "radius", dkey, True)
        kwargs["height_m"] = r.number(dims, "height", dkey, True)
        rest_z = kwargs["height_m"] / 2
    elif shape == "sphere":
        kwargs["radius_m"] = r.number(dims, "radius", dkey, True)
        rest_z = kwargs["radius_m"]
    else:
        if not isinstance(dims["file"], str):
            raise r.fail(f"{dkey}.file", f"expected a file path, got {dims['file']!r}", _line(dims, "file"))
        mesh_path = Path(dims["file"])
        kwargs["mesh_file"] = str(mesh_path if mesh_path.is_absolute() else (r.path.parent / mesh_path).resolve())
        if not Path(kwargs["mesh_file"]).is_file():
            raise r.fail(f"{dkey}.file", f"mesh file {kwargs['mesh_file']} not found (paths are relative to the "
                         "YAML file)", _line(dims, "file"))
        if "scale" in dims:
            s = dims["scale"]
            kwargs["mesh_scale"] = (float(s),) * 3 if isinstance(s, (int, float)) and not isinstance(s, bool) \
                else r.vector(dims, "scale", dkey, (3,))
        rest_z = 0.0
    if "position" not in m:
        raise r.fail(f"{key}.position", "missing; give [x, y] or [x, y, z]", m.line)
    pos = r.vector(m, "position", key, (2, 3))
    position = (pos[0], pos[1], pos[2] if len(pos) == 3 else rest_z)
    try:
        return ObstacleSpec(name=name, shape=shape, position_m=position, yaw_rad=angles["yaw"], surface=surface,
                            roll_rad=angles["roll"], pitch_rad=angles["pitch"], **kwargs)
    except WorldError as exc:
        raise r.fail(key, str(exc), m.line) from None


def _lighting(r: _Reader, value: Any, line: int | None) -> Lighting:
    m = r.mapping(value, "lighting", _LIGHT_KEYS, line)
    kwargs: dict[str, Any] = {}
    for k in ("direction", "color"):
        if k in m:
            kwargs[k] = r.vector(m, k, "lighting", (3,))
    for k in ("ambient", "diffuse", "specular"):
        if k in m:
            v = r.number(m, k, "lighting")
            if not 0.0 <= v <= 1.0:
                raise r.fail(f"lighting.{k}", f"must be in 0..1, got {v}", _line(m, k))
            kwargs[k] = v
    if "shadows" in m:
        if not isinstance(m["shadows"], bool):
            raise r.fail("lighting.shadows", f"expected true or false, got {m['shadows']!r}", _line(m, "shadows"))
        kwargs["shadows"] = m["shadows"]
    return Lighting(**kwargs)
