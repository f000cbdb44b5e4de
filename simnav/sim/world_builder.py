"""Build a WorldSpec into a pybullet client: textured visual meshes, primitive collision shapes, the ground.

Visuals are meshes with UVs in metres (see simnav.sim.meshes) so every surface carries its texture at the density
its `scale_m` asks for; collisions use pybullet primitives (concave triangle meshes for mesh obstacles). Obstacles
that share a surface share a small pool of texture variants, and obstacles with equal geometry share one visual and
one collision shape, so a BARN world of 365 cylinders builds in a fraction of a second.

The built world also answers geometric ground-truth queries (`contains`, `distance_xy`) from the spec itself, not
from pybullet, so they are exact for primitives and vectorised.
"""

from __future__ import annotations

import logging
import math
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
import pybullet as p

from simnav.config import WorldConfig
from simnav.errors import WorldError
from simnav.sim.meshes import (
    UVMesh,
    box_mesh,
    cylinder_mesh,
    ground_mesh,
    load_uv_mesh,
    sphere_mesh,
    write_obj,
)
from simnav.sim.solids import SolidIndex
from simnav.sim.textures import make_texture, random_surface
from simnav.sim.world_spec import ObstacleSpec, SurfaceSpec, WorldSpec
from simnav.types import Lighting

log = logging.getLogger(__name__)

# Texture images per group of obstacles sharing one surface: enough that neighbouring obstacles differ, few enough
# that a 365-cylinder world loads a handful of images rather than hundreds.
_VARIANTS_PER_SURFACE = 6
# The ground reaches this far beyond the navigable bounds so the horizon stays textured out to the far plane.
_GROUND_MARGIN_M = 25.0
_DEFAULT_LIGHT = Lighting().direction


@dataclass
class _SurfaceGroup:
    """Bodies that share one surface and therefore one pool of texture variants."""

    surface: SurfaceSpec
    body_ids: list[int]


@dataclass
class BuiltWorld:
    """A world living in one pybullet client.

    Attributes:
        spec: the spec it was built from.
        client: the pybullet physics client id.
        ground_id: body id of the ground (its top is z = 0); contacts with it are not collisions.
        body_names: pybullet body id -> obstacle name, for every obstacle (the ground excluded).
        lighting: what the stereo rig passes to getCameraImage.
    """

    spec: WorldSpec
    client: int
    ground_id: int
    body_names: dict[int, str]
    lighting: Lighting
    _solids: SolidIndex = field(repr=False)
    _groups: list[_SurfaceGroup] = field(repr=False)
    _texture_px: int = field(repr=False, default=256)
    _strength: float | None = field(repr=False, default=None)

    def contains(self, points_world: np.ndarray) -> np.ndarray:
        """Which points lie inside an obstacle (the ground excluded).

        Args:
            points_world: (N, 3) points in the world frame (m).

        Returns:
            (N,) bool, True inside (or on the surface of) any obstacle.
        """
        return self._solids.contains(points_world)

    def distance_xy(self, points_xy: np.ndarray, z_min_m: float = 0.0, z_max_m: float = 0.5) -> np.ndarray:
        """Planar distance to the nearest obstacle footprint among obstacles reaching into a height band.

        Args:
            points_xy: (N, 2) points in the world frame (m).
            z_min_m: bottom of the height band (m).
            z_max_m: top of the height band (m).

        Returns:
            (N,) float64 distances (m); 0 inside a footprint, inf when no obstacle reaches the band.
        """
        return self._solids.distance_xy(points_xy, z_min_m, z_max_m)

    def randomize_appearance(self, rng: np.random.Generator) -> None:
        """Give every surface (ground included) a new pattern, colours and strength, drawn from `rng`.

        The pattern period (scale_m) is kept because it is baked into the meshes' UVs. pybullet cannot free
        textures, so a data generator should rebuild the world every few hundred calls.
        """
        with tempfile.TemporaryDirectory(prefix="simnav_tex_") as tmp:
            for group in self._groups:
                surface = random_surface(rng, strength=self._strength, scale_m=group.surface.scale_m)
                size = _texture_size(self._texture_px, self.ground_id in group.body_ids)
                _apply_textures(self.client, group.body_ids, surface, size, self._strength, rng, Path(tmp))


def random_lighting(rng: np.random.Generator) -> Lighting:
    """Draw a plausible directional light: any azimuth, 25-80 degrees elevation, mild tint and shading."""
    azimuth = rng.uniform(0.0, 2 * math.pi)
    elevation = rng.uniform(math.radians(25), math.radians(80))
    direction = (math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth), math.sin(elevation))
    tint = 1.0 - rng.uniform(0.0, 0.15, 3)
    return Lighting(direction=tuple(float(d) for d in direction), color=tuple(float(c) for c in tint / tint.max()),
                    ambient=float(rng.uniform(0.45, 0.75)), diffuse=float(rng.uniform(0.2, 0.5)),
                    specular=float(rng.uniform(0.0, 0.1)), shadows=False)


def build_world(spec: WorldSpec, client: int, cfg: WorldConfig, rng: np.random.Generator) -> BuiltWorld:
    """Create every body of `spec` in pybullet client `client`.

    Args:
        spec: the world.
        client: a connected pybullet client id.
        cfg: texture size, strength override and randomisation flags.
        rng: the only random source used (textures, randomised surfaces and lighting).

    Returns:
        The built world with its body ids and ground-truth geometry.

    Raises:
        WorldError: a mesh file is missing or has no UVs, or pybullet rejects a shape.
    """
    t0 = time.perf_counter()
    texture_rng, surface_rng, light_rng = rng.spawn(3)
    lighting = _lighting(spec, cfg, light_rng)
    meshes = {o.mesh_file: load_uv_mesh(o.mesh_file) for o in spec.obstacles if o.shape == "mesh"}
    with tempfile.TemporaryDirectory(prefix="simnav_world_") as tmp:
        # pybullet reads mesh and texture files when the shape is created, so the files can go right after.
        cache = Path(tmp)
        ground_id = _build_ground(client, spec, cache)
        body_names: dict[int, str] = {}
        groups: dict[SurfaceSpec, list[int]] = {spec.ground: [ground_id]}
        shapes: dict[tuple, tuple[int, int]] = {}
        for obstacle in spec.obstacles:
            key = _shape_key(obstacle)
            if key not in shapes:
                shapes[key] = _make_shapes(client, obstacle, meshes, cache)
            body = _create_body(client, *shapes[key], obstacle)
            body_names[body] = obstacle.name
            groups.setdefault(obstacle.surface, []).append(body)
        surface_groups = []
        for surface, bodies in groups.items():
            if cfg.randomize_textures:
                surface = random_surface(surface_rng, strength=cfg.texture_strength, scale_m=surface.scale_m)
            _apply_textures(client, bodies, surface, _texture_size(cfg.texture_px, ground_id in bodies),
                            cfg.texture_strength, texture_rng, cache)
            surface_groups.append(_SurfaceGroup(surface, bodies))
    solids = SolidIndex(spec.obstacles, meshes)
    log.info("built world %s: %d obstacles, %d shapes, %d surfaces in %.3f s", spec.name, len(body_names),
             len(shapes), len(surface_groups), time.perf_counter() - t0)
    return BuiltWorld(spec=spec, client=client, ground_id=ground_id, body_names=body_names, lighting=lighting,
                      _solids=solids, _groups=surface_groups, _texture_px=cfg.texture_px,
                      _strength=cfg.texture_strength)


def _lighting(spec: WorldSpec, cfg: WorldConfig, rng: np.random.Generator) -> Lighting:
    """The world's lighting, with the config's light direction (when changed from the default) or a random one."""
    if cfg.randomize_lighting:
        return random_lighting(rng)
    if tuple(cfg.light_direction) != tuple(_DEFAULT_LIGHT):
        return replace(spec.lighting, direction=tuple(cfg.light_direction))
    return spec.lighting


def _build_ground(client: int, spec: WorldSpec, cache: Path) -> int:
    """A textured ground: a tiled visual mesh at z = 0 over a 1 m thick static collision box whose top is z = 0."""
    xmin, ymin, xmax, ymax = spec.bounds_xy
    m = _GROUND_MARGIN_M
    cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
    half = ((xmax - xmin) / 2 + m, (ymax - ymin) / 2 + m)
    mesh = ground_mesh((-half[0], -half[1], half[0], half[1]))
    # Shift the UV origin to the world origin so the ground pattern does not depend on the bounds.
    mesh = UVMesh(mesh.vertices, mesh.faces, mesh.vertices[:, :2] + [cx, cy] + 1000.0, mesh.normals)
    obj = write_obj(cache / "ground.obj", mesh, uv_scale=spec.ground.scale_m)
    vis = p.createVisualShape(p.GEOM_MESH, fileName=str(obj), rgbaColor=[1, 1, 1, 1], specularColor=[0, 0, 0],
                              physicsClientId=client)
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[half[0], half[1], 0.5],
                                 collisionFramePosition=[0, 0, -0.5], physicsClientId=client)
    if vis < 0 or col < 0:
        raise WorldError(f"world {spec.name!r}: pybullet could not create the ground")
    return p.createMultiBody(0.0, col, vis, basePosition=[cx, cy, 0.0], physicsClientId=client)


def _shape_key(o: ObstacleSpec) -> tuple:
    """Obstacles with equal keys can share one visual and one collision shape."""
    return (o.shape, o.size_m, o.radius_m, o.height_m, o.mesh_file, o.mesh_scale, o.surface.scale_m)


def _visual_mesh(o: ObstacleSpec, meshes: dict[str, UVMesh]) -> UVMesh:
    if o.shape == "box":
        return box_mesh(o.size_m)
    if o.shape == "cylinder":
        return cylinder_mesh(o.radius_m, o.height_m)
    if o.shape == "sphere":
        return sphere_mesh(o.radius_m)
    return meshes[o.mesh_file]


def _make_shapes(client: int, o: ObstacleSpec, meshes: dict[str, UVMesh], cache: Path) -> tuple[int, int]:
    """(collision shape id, visual shape id) for obstacle `o`'s geometry."""
    name = f"shape_{len(list(cache.glob('shape_*.obj')))}.obj"
    scale = o.mesh_scale if o.shape == "mesh" else (1.0, 1.0, 1.0)
    obj = write_obj(cache / name, _visual_mesh(o, meshes), uv_scale=o.surface.scale_m, scale=scale)
    vis = p.createVisualShape(p.GEOM_MESH, fileName=str(obj), rgbaColor=[1, 1, 1, 1],
                              specularColor=[0.05, 0.05, 0.05], physicsClientId=client)
    if o.shape == "box":
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[s / 2 for s in o.size_m], physicsClientId=client)
    elif o.shape == "cylinder":
        col = p.createCollisionShape(p.GEOM_CYLINDER, radius=o.radius_m, height=o.height_m, physicsClientId=client)
    elif o.shape == "sphere":
        col = p.createCollisionShape(p.GEOM_SPHERE, radius=o.radius_m, physicsClientId=client)
    else:
        # Static bodies may use the exact (concave) triangle mesh: shelves must stay see-through for the robot.
        col = p.createCollisionShape(p.GEOM_MESH, fileName=str(obj), flags=p.GEOM_FORCE_CONCAVE_TRIMESH,
                                     physicsClientId=client)
    if vis < 0 or col < 0:
        raise WorldError(f"obstacle {o.name!r}: pybullet could not create its {o.shape} shape")
    return col, vis


def _create_body(client: int, col: int, vis: int, o: ObstacleSpec) -> int:
    """One static body for obstacle `o`.

    pybullet 3.2.7's batchPositions drops all but the last body of a batch from its body list, so bodies are made
    one by one; 365 cylinders still take about 0.1 s.
    """
    orientation = p.getQuaternionFromEuler([o.roll_rad, o.pitch_rad, o.yaw_rad])
    return p.createMultiBody(0.0, col, vis, basePosition=list(o.position_m), baseOrientation=orientation,
                             physicsClientId=client)


def _texture_size(texture_px: int, is_ground: bool) -> int:
    """Texture image size: the ground gets twice the configured size, since the camera sees it closest."""
    return min(2 * texture_px, 1024) if is_ground else texture_px


def _apply_textures(client: int, bodies: list[int], surface: SurfaceSpec, size_px: int, strength: float | None,
                    rng: np.random.Generator, cache: Path) -> None:
    """Generate a pool of texture variants for `surface` and hand them out to `bodies` in turn."""
    n = min(len(bodies), _VARIANTS_PER_SURFACE)
    textures = []
    for _ in range(n):
        image = make_texture(surface, size_px, rng, strength)
        path = cache / f"tex_{len(list(cache.glob('tex_*.png')))}.png"
        cv2.imwrite(str(path), image[:, :, ::-1])
        tex = p.loadTexture(str(path), physicsClientId=client)
        if tex < 0:
            raise WorldError(f"pybullet could not load the generated texture {path}")
        textures.append(tex)
    for i, body in enumerate(bodies):
        p.changeVisualShape(body, -1, textureUniqueId=textures[i % n], rgbaColor=[1, 1, 1, 1],
                            physicsClientId=client)
