"""What a world is, as pure data: obstacles, their surfaces, the ground, start, goal and lighting (no pybullet).

A WorldSpec is what every world source produces (YAML scenes, BARN files, procedural generators) and what
`simnav.sim.world_builder.build_world` turns into pybullet bodies. Frames and units: the world frame has x forward,
y left, z up, the ground top at z = 0; lengths in metres, angles in radians, colours RGB in [0, 1].

YAML scene format (read by `simnav.sim.world_sources.load_yaml_world`)::

    name: office                      # optional; defaults to the file name without its suffix
    start: [x, y, yaw]                # robot start pose (m, m, rad)
    goal: [x, y]                      # goal position (m)
    goal_tolerance_m: 0.5             # success radius around the goal (m)
    timeout_s: 120                    # simulated-time limit of a trial (s)
    bounds: [xmin, ymin, xmax, ymax]  # navigable area (m); optional, defaults to the obstacles' extent + 1 m
    lighting:                         # optional; any subset of simnav.types.Lighting's fields
      direction: [0.4, -0.3, 1.0]
      ambient: 0.6
    ground: <surface>                 # optional; default grey noise
    surfaces:                         # optional named surfaces, referred to by name below
      painted: {pattern: plain, colors: [[0.85, 0.84, 0.8]], strength: 0.05, scale_m: 0.5}
    obstacles:                        # a list; each item has exactly one shape key
      - box: {size: [sx, sy, sz]}                 # full extents along its own x, y, z (m)
        position: [x, y]                          # centre; z defaults to sz/2 (resting on the ground)
        yaw: 0.3                                  # optional roll, pitch, yaw (rad) about the centre
        surface: painted                          # a named surface or an inline <surface>
        name: desk                                # optional; defaults to "<shape>_<index>"
      - wall: {from: [x0, y0], to: [x1, y1], thickness: 0.1, height: 2.4}   # sugar for a box on the ground
      - cylinder: {radius: 0.2, height: 1.0}      # axis along its own z; z defaults to height/2
        position: [x, y]
      - sphere: {radius: 0.3}                     # z defaults to the radius
        position: [x, y]
      - mesh: {file: meshes/shelf.obj, scale: [1, 1, 1]}   # path relative to the YAML file; OBJ/GLB with UVs
        position: [x, y, z]                       # where the mesh's own origin goes; z defaults to 0

    <surface> = {pattern: noise|brick|wood|tiles|plain, colors: [[r, g, b], ...] (1 to 4 colours),
                 strength: 0..1 (1 rich texture, ~0.05 a nearly uniform painted wall), scale_m: pattern period (m)}

Unknown keys, wrong types and malformed YAML raise WorldError naming the file and the key (or the line).
Mesh UV coordinates are read as metres on the unscaled mesh, so a surface's `scale_m` sets the pattern period on
meshes exactly as it does on the primitives, whose UVs the builder generates in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from simnav.errors import WorldError
from simnav.types import Lighting, Pose2D

PATTERNS = ("noise", "brick", "wood", "tiles", "plain")
SHAPES = ("box", "cylinder", "sphere", "mesh")

RGB = tuple[float, float, float]


@dataclass(frozen=True)
class SurfaceSpec:
    """The look of one surface: a seeded procedural pattern, its colours and contrast.

    Attributes:
        pattern: one of "noise", "brick", "wood", "tiles", "plain".
        colors: 1 to 4 RGB colours in [0, 1] that the pattern blends between.
        strength: contrast in [0, 1]: 1 is a rich texture, about 0.05 a nearly uniform painted wall, 0 flat.
        scale_m: the pattern's period on the surface (m): one texture image covers scale_m x scale_m.
    """

    pattern: str = "noise"
    colors: tuple[RGB, ...] = ((0.55, 0.55, 0.55), (0.35, 0.35, 0.35))
    strength: float = 1.0
    scale_m: float = 1.0

    def __post_init__(self) -> None:
        if self.pattern not in PATTERNS:
            raise WorldError(f"surface pattern {self.pattern!r}: must be one of {', '.join(PATTERNS)}")
        if not 1 <= len(self.colors) <= 4:
            raise WorldError(f"surface colors: give 1 to 4 RGB colours, got {len(self.colors)}")
        for rgb in self.colors:
            if len(rgb) != 3 or not all(0.0 <= float(c) <= 1.0 for c in rgb):
                raise WorldError(f"surface colors: each colour is [r, g, b] in 0..1, got {list(rgb)}")
        if not 0.0 <= self.strength <= 1.0:
            raise WorldError(f"surface strength: must be in 0..1, got {self.strength}")
        if not self.scale_m > 0.0:
            raise WorldError(f"surface scale_m: must be > 0, got {self.scale_m}")


@dataclass(frozen=True)
class ObstacleSpec:
    """One static obstacle.

    The dimensions used depend on `shape`: box -> `size_m`; cylinder -> `radius_m`, `height_m` (axis along the
    obstacle's z); sphere -> `radius_m`; mesh -> `mesh_file` and `mesh_scale`.

    Attributes:
        name: unique name within the world (reported in collision events).
        shape: one of "box", "cylinder", "sphere", "mesh".
        position_m: (x, y, z) world position of the centre (of the mesh file's origin for meshes) (m).
        yaw_rad: rotation about world z (rad); the orientation is Rz(yaw) Ry(pitch) Rx(roll).
        surface: the texture of every face of the obstacle.
        size_m: box full extents along its own x, y, z (m).
        radius_m: cylinder or sphere radius (m).
        height_m: cylinder length along its axis (m).
        mesh_file: absolute path of an OBJ/GLB/GLTF/PLY mesh file with UV coordinates.
        mesh_scale: per-axis scale applied to the mesh file's vertices.
        roll_rad: rotation about the obstacle's x axis (rad).
        pitch_rad: rotation about the obstacle's y axis (rad).
    """

    name: str
    shape: str
    position_m: tuple[float, float, float]
    yaw_rad: float = 0.0
    surface: SurfaceSpec = field(default_factory=SurfaceSpec)
    size_m: tuple[float, float, float] | None = None
    radius_m: float | None = None
    height_m: float | None = None
    mesh_file: str | None = None
    mesh_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    roll_rad: float = 0.0
    pitch_rad: float = 0.0

    def __post_init__(self) -> None:
        where = f"obstacle {self.name!r}"
        if self.shape not in SHAPES:
            raise WorldError(f"{where}: shape must be one of {', '.join(SHAPES)}, got {self.shape!r}")
        if len(self.position_m) != 3:
            raise WorldError(f"{where}: position_m must be (x, y, z), got {self.position_m}")
        if self.shape == "box" and (self.size_m is None or len(self.size_m) != 3 or min(self.size_m) <= 0):
            raise WorldError(f"{where}: a box needs size_m = (sx, sy, sz) > 0, got {self.size_m}")
        if self.shape in ("cylinder", "sphere") and not (self.radius_m is not None and self.radius_m > 0):
            raise WorldError(f"{where}: a {self.shape} needs radius_m > 0, got {self.radius_m}")
        if self.shape == "cylinder" and not (self.height_m is not None and self.height_m > 0):
            raise WorldError(f"{where}: a cylinder needs height_m > 0, got {self.height_m}")
        if self.shape == "mesh":
            if not self.mesh_file:
                raise WorldError(f"{where}: a mesh needs mesh_file")
            if len(self.mesh_scale) != 3 or min(self.mesh_scale) <= 0:
                raise WorldError(f"{where}: mesh_scale must be three numbers > 0, got {self.mesh_scale}")

    @property
    def upright(self) -> bool:
        """True when the obstacle is only rotated about world z (its footprint does not depend on height)."""
        return abs(self.roll_rad) < 1e-9 and abs(self.pitch_rad) < 1e-9

    def rotation(self) -> np.ndarray:
        """world_R_obstacle as a (3, 3) float64 matrix: Rz(yaw) @ Ry(pitch) @ Rx(roll)."""
        return rotation_rpy(self.roll_rad, self.pitch_rad, self.yaw_rad)

    def world_T_obstacle(self) -> np.ndarray:
        """The obstacle's pose as a (4, 4) float64 matrix mapping obstacle-frame points into the world."""
        T = np.eye(4)
        T[:3, :3] = self.rotation()
        T[:3, 3] = self.position_m
        return T


@dataclass(frozen=True)
class WorldSpec:
    """A complete static world.

    Attributes:
        name: short name (used in logs and result tables).
        obstacles: every obstacle; the ground is not one of them.
        ground: the ground's surface.
        start: robot start pose in the world frame.
        goal_xy: goal position in the world frame (m).
        goal_tolerance_m: success when the robot centre is within this distance of the goal (m).
        timeout_s: simulated-time limit of a trial (s).
        bounds_xy: (xmin, ymin, xmax, ymax) of the navigable area (m).
        reference_path_xy: BARN reference path, start -> path cells -> goal, as (x, y) points (m); None elsewhere.
        lighting: the world's default lighting.
    """

    name: str
    obstacles: tuple[ObstacleSpec, ...]
    ground: SurfaceSpec
    start: Pose2D
    goal_xy: tuple[float, float]
    goal_tolerance_m: float
    timeout_s: float
    bounds_xy: tuple[float, float, float, float]
    reference_path_xy: tuple[tuple[float, float], ...] | None = None
    lighting: Lighting = field(default_factory=Lighting)

    def __post_init__(self) -> None:
        names = [o.name for o in self.obstacles]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})[0]
            raise WorldError(f"world {self.name!r}: obstacle name {dup!r} is used more than once")
        xmin, ymin, xmax, ymax = self.bounds_xy
        if not (xmax > xmin and ymax > ymin):
            raise WorldError(f"world {self.name!r}: bounds must be xmin < xmax, ymin < ymax, got {self.bounds_xy}")
        if not self.goal_tolerance_m > 0:
            raise WorldError(f"world {self.name!r}: goal_tolerance_m must be > 0, got {self.goal_tolerance_m}")
        if not self.timeout_s > 0:
            raise WorldError(f"world {self.name!r}: timeout_s must be > 0, got {self.timeout_s}")

    def reference_path_length_m(self) -> float | None:
        """Length of the reference polyline (m), or None when the world has no reference path."""
        if self.reference_path_xy is None or len(self.reference_path_xy) < 2:
            return None
        pts = np.asarray(self.reference_path_xy, dtype=float)
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix Rz(yaw) @ Ry(pitch) @ Rx(roll) (the convention of pybullet's getQuaternionFromEuler)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def wall_obstacle(name: str, start_xy: tuple[float, float], end_xy: tuple[float, float], thickness_m: float,
                  height_m: float, surface: SurfaceSpec) -> ObstacleSpec:
    """A wall standing on the ground from `start_xy` to `end_xy` (its centre line), as a box.

    The box is lengthened by the thickness so that walls meeting at a corner close it without a gap.
    """
    (x0, y0), (x1, y1) = start_xy, end_xy
    length = math.hypot(x1 - x0, y1 - y0)
    if length <= 0 or thickness_m <= 0 or height_m <= 0:
        raise WorldError(f"wall {name!r}: needs distinct end points and thickness, height > 0")
    return ObstacleSpec(name=name, shape="box", position_m=((x0 + x1) / 2, (y0 + y1) / 2, height_m / 2),
                        yaw_rad=math.atan2(y1 - y0, x1 - x0), surface=surface,
                        size_m=(length + thickness_m, thickness_m, height_m))
