"""Triangle meshes with UV coordinates in metres: primitives, the ground, shelves, OBJ reading and writing.

pybullet's own primitive UVs stretch one texture copy over a whole face, so a 4 m wall and a 0.2 m box would carry
textures at very different densities; stereo matching wants the same metric density everywhere. Every mesh made
here therefore has UVs equal to metres along its surface, and `write_obj` divides them by the surface's scale_m.
Frames: a mesh is in its obstacle's own frame (centred on the obstacle's centre; z up along a cylinder's axis).
The ground-truth queries on the solids these meshes bound are in `simnav.sim.solids`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from simnav.errors import WorldError


@dataclass(frozen=True)
class UVMesh:
    """A triangle mesh whose vertices each carry one UV and one normal.

    Attributes:
        vertices: (V, 3) float64 positions (m).
        faces: (F, 3) int64 vertex indices, counter-clockwise seen from outside.
        uv: (V, 2) float64 texture coordinates in metres along the surface.
        normals: (V, 3) float64 unit normals.
    """

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    normals: np.ndarray

    def transformed(self, T: np.ndarray) -> UVMesh:
        """The mesh moved by the (4, 4) rigid transform `T` (UVs unchanged)."""
        R, t = T[:3, :3], T[:3, 3]
        return UVMesh(self.vertices @ R.T + t, self.faces, self.uv, self.normals @ R.T)


def concatenate(meshes: list[UVMesh]) -> UVMesh:
    """One mesh holding all of `meshes` (faces re-indexed)."""
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return UVMesh(np.concatenate([m.vertices for m in meshes]),
                  np.concatenate([m.faces + o for m, o in zip(meshes, offsets, strict=True)]),
                  np.concatenate([m.uv for m in meshes]), np.concatenate([m.normals for m in meshes]))


def _quad(corners: np.ndarray, uv: np.ndarray, normal: np.ndarray) -> UVMesh:
    """Two triangles over four corners given counter-clockwise around `normal`."""
    return UVMesh(corners, np.array([[0, 1, 2], [0, 2, 3]]), uv, np.repeat(normal[None], 4, axis=0))


def box_mesh(size_m: tuple[float, float, float]) -> UVMesh:
    """An axis-aligned box centred on the origin with full extents `size_m`; each face mapped in metres.

    Side faces take v along z so brick courses and planks stay horizontal on walls; top and bottom take (x, y).
    """
    h = np.asarray(size_m, dtype=float) / 2.0
    quads = []
    for axis in range(3):
        ua, ub = ((0, 1) if axis == 2 else (1 - axis, 2))  # x faces: (y, z); y faces: (x, z); z faces: (x, y)
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            corners = []
            for cu, cv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis] = sign * h[axis]
                p[ua], p[ub] = cu * h[ua], cv * h[ub]
                corners.append(p)
            corners = np.array(corners)
            if np.dot(np.cross(corners[1] - corners[0], corners[2] - corners[0]), n) < 0:
                corners = corners[::-1]
            uv = np.column_stack([corners[:, ua] + h[ua], corners[:, ub] + h[ub]])
            quads.append(_quad(corners, uv, n))
    return concatenate(quads)


def _sections(radius_m: float) -> int:
    """Facets around a circle: about 4 cm chords, between 16 and 64."""
    return int(np.clip(round(2 * math.pi * radius_m / 0.04), 16, 64))


def cylinder_mesh(radius_m: float, height_m: float, sections: int | None = None) -> UVMesh:
    """A cylinder about z centred on the origin; side UVs are (arc length, height), caps (x, y), in metres."""
    n = sections or _sections(radius_m)
    theta = np.linspace(0.0, 2 * math.pi, n + 1)  # the seam is duplicated so u runs 0..circumference
    c, s = np.cos(theta), np.sin(theta)
    hz = height_m / 2
    ring = np.stack([radius_m * c, radius_m * s], axis=1)
    side_v = np.concatenate([np.column_stack([ring, np.full(n + 1, -hz)]), np.column_stack([ring, np.full(n + 1, hz)])])
    side_uv = np.concatenate([np.column_stack([theta * radius_m, np.zeros(n + 1)]),
                              np.column_stack([theta * radius_m, np.full(n + 1, height_m)])])
    side_n = np.concatenate([np.column_stack([c, s, np.zeros(n + 1)])] * 2)
    i = np.arange(n)
    side_f = np.concatenate([np.stack([i, i + 1, i + n + 2], 1), np.stack([i, i + n + 2, i + n + 1], 1)])
    parts = [UVMesh(side_v, side_f, side_uv, side_n)]
    for sign in (1.0, -1.0):
        centre = np.array([[0.0, 0.0, sign * hz]])
        rim = np.column_stack([ring[:-1], np.full(n, sign * hz)])
        v = np.concatenate([centre, rim])
        uv = v[:, :2] + radius_m
        f = np.stack([np.zeros(n, int), 1 + i, 1 + (i + 1) % n], 1)
        if sign < 0:
            f = f[:, [0, 2, 1]]
        parts.append(UVMesh(v, f, uv, np.tile([0.0, 0.0, sign], (n + 1, 1))))
    return concatenate(parts)


def sphere_mesh(radius_m: float) -> UVMesh:
    """A latitude-longitude sphere centred on the origin; UVs are (longitude arc, latitude arc) in metres."""
    n_lon = _sections(radius_m)
    n_lat = max(8, n_lon // 2)
    lon = np.linspace(0.0, 2 * math.pi, n_lon + 1)
    lat = np.linspace(-math.pi / 2, math.pi / 2, n_lat + 1)
    LON, LAT = np.meshgrid(lon, lat)  # (n_lat+1, n_lon+1)
    normals = np.stack([np.cos(LAT) * np.cos(LON), np.cos(LAT) * np.sin(LON), np.sin(LAT)], -1).reshape(-1, 3)
    uv = np.stack([LON * radius_m, (LAT + math.pi / 2) * radius_m], -1).reshape(-1, 2)
    j, i = np.meshgrid(np.arange(n_lon), np.arange(n_lat))
    a = (i * (n_lon + 1) + j).ravel()
    b, c, d = a + 1, a + n_lon + 2, a + n_lon + 1
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return UVMesh(normals * radius_m, faces, uv, normals)


def ground_mesh(bounds_xy: tuple[float, float, float, float], tile_m: float = 2.0) -> UVMesh:
    """A flat grid at z = 0 over `bounds_xy` (xmin, ymin, xmax, ymax), facing +z, UVs = (x, y) in metres.

    The ground is split into tiles of about `tile_m` so no triangle is huge: a software rasteriser clips large
    triangles that cross the near plane coarsely.
    """
    xmin, ymin, xmax, ymax = bounds_xy
    nx, ny = max(1, math.ceil((xmax - xmin) / tile_m)), max(1, math.ceil((ymax - ymin) / tile_m))
    xs, ys = np.linspace(xmin, xmax, nx + 1), np.linspace(ymin, ymax, ny + 1)
    X, Y = np.meshgrid(xs, ys)  # (ny+1, nx+1)
    v = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    j, i = np.meshgrid(np.arange(nx), np.arange(ny))
    a = (i * (nx + 1) + j).ravel()
    faces = np.concatenate([np.stack([a, a + 1, a + nx + 2], 1), np.stack([a, a + nx + 2, a + nx + 1], 1)])
    # Offset UVs to start at zero: uv = metres from the ground's corner keeps values small and positive.
    return UVMesh(v, faces, v[:, :2] - [xmin, ymin], np.tile([0.0, 0.0, 1.0], (len(v), 1)))


def shelf_mesh(width_m: float = 2.4, depth_m: float = 0.6, height_m: float = 2.0, levels: int = 4,
               post_m: float = 0.06, board_m: float = 0.03) -> UVMesh:
    """Pallet-rack shelving: four posts, `levels` boards and a back brace; origin at the footprint centre, z = 0.

    Each part is a separate closed box (so the shelf's solid is the union of convex parts), and the lowest board
    sits 0.1 m above the floor, so a robot-height camera sees under and through it.
    """
    parts = []
    hx, hy = width_m / 2 - post_m / 2, depth_m / 2 - post_m / 2
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(_placed_box((post_m, post_m, height_m), (sx * hx, sy * hy, height_m / 2)))
    for k in range(levels):
        z = 0.1 + k * (height_m - 0.1 - board_m) / max(levels - 1, 1) + board_m / 2
        parts.append(_placed_box((width_m, depth_m, board_m), (0.0, 0.0, z)))
    # Diagonal-free back brace: a thin panel on the upper back half keeps the shelf from being see-through there.
    parts.append(_placed_box((width_m - 2 * post_m, 0.02, height_m / 2), (0.0, depth_m / 2 - 0.01, 0.75 * height_m)))
    return concatenate(parts)


def table_mesh(width_m: float = 2.4, depth_m: float = 1.0, height_m: float = 0.74, top_m: float = 0.04,
               leg_m: float = 0.06) -> UVMesh:
    """A table: a top and four square legs set 5 cm in from the corners; origin at the footprint centre, z = 0."""
    parts = [_placed_box((width_m, depth_m, top_m), (0.0, 0.0, height_m - top_m / 2))]
    leg_h = height_m - top_m
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(_placed_box((leg_m, leg_m, leg_h), (sx * (width_m / 2 - 0.05 - leg_m / 2),
                                                             sy * (depth_m / 2 - 0.05 - leg_m / 2), leg_h / 2)))
    return concatenate(parts)


def _placed_box(size_m: tuple[float, float, float], centre_m: tuple[float, float, float]) -> UVMesh:
    """A box mesh moved to `centre_m`, UVs offset by the centre so neighbouring boxes do not repeat alike."""
    m = box_mesh(size_m)
    return UVMesh(m.vertices + centre_m, m.faces, m.uv + np.asarray(centre_m)[:2] % 1.0, m.normals)


def write_obj(path: Path, mesh: UVMesh, uv_scale: float = 1.0, scale: tuple[float, float, float] = (1, 1, 1)) -> Path:
    """Write `mesh` as a Wavefront OBJ with one v/vt/vn triple per vertex.

    Args:
        path: destination file.
        mesh: the mesh; its UVs are in metres.
        uv_scale: UVs are divided by this (the surface's scale_m), so one texture image covers uv_scale metres.
        scale: per-axis vertex scale (UVs are scaled with it so the texture keeps its metric density).
    """
    s = np.asarray(scale, dtype=float)
    v = mesh.vertices * s
    # Scaling stretches the surface; a uniform-ish correction keeps the density close to metric.
    uv = mesh.uv * float(np.cbrt(np.prod(s))) / uv_scale
    n = mesh.normals / s
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    f = mesh.faces + 1
    lines = [f"# simnav mesh: UVs in units of {uv_scale:.6g} m"]
    lines += [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in v]
    lines += [f"vt {a:.6f} {b:.6f}" for a, b in uv]
    lines += [f"vn {a:.5f} {b:.5f} {c:.5f}" for a, b, c in n]
    lines += [f"f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}" for a, b, c in f]
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path


def load_uv_mesh(path: Path | str) -> UVMesh:
    """Read a mesh file (OBJ, GLB, GLTF, PLY...) with UV coordinates, flattening a scene into one mesh.

    Raises:
        WorldError: the file is missing, unreadable, or has no per-vertex UV coordinates.
    """
    import trimesh  # imported here: only worlds with meshes pay for trimesh's import time

    path = Path(path)
    if not path.is_file():
        raise WorldError(f"mesh file {path} not found; check the path (relative paths are relative to the YAML)")
    is_obj = path.suffix.lower() == ".obj"
    if is_obj:
        check_obj_text(path)
    try:
        loaded = trimesh.load(str(path), process=False, maintain_order=True)
    except Exception as exc:  # trimesh raises many exception types for bad files
        if is_obj:
            raise WorldError(f"mesh file {path} is not a valid OBJ mesh ({exc}); export it again as OBJ with "
                             "UVs") from None
        raise WorldError(f"mesh file {path}: cannot be read ({exc}); export it as OBJ with UVs") from None
    geometries = list(loaded.dump() if isinstance(loaded, trimesh.Scene) else [loaded])
    parts = []
    for geom in geometries:
        uv = getattr(geom.visual, "uv", None)
        if not isinstance(geom, trimesh.Trimesh) or uv is None or len(uv) != len(geom.vertices):
            raise WorldError(f"mesh file {path} has no UV coordinates; export it with UVs (e.g. Blender: "
                             "UV > Smart UV Project, then export OBJ with 'Include UVs')")
        parts.append(UVMesh(np.asarray(geom.vertices, float), np.asarray(geom.faces, np.int64),
                            np.asarray(uv, float), np.asarray(geom.vertex_normals, float)))
    if not parts:
        what = "is not a valid OBJ mesh (no faces)" if is_obj else "holds no triangles"
        raise WorldError(f"mesh file {path} {what}; export it as OBJ with UVs")
    return concatenate(parts)


def check_obj_text(path: Path) -> None:
    """Refuse an OBJ file that is not UTF-8 text before a mesh reader guesses its encoding.

    OBJ is a text format; trimesh hands bytes it cannot decode to an optional charset detector, so a binary or
    garbage file would otherwise fail with a message about that package (or about a missing one).

    Raises:
        WorldError: naming the file and the first byte that is not UTF-8.
    """
    data = path.read_bytes()
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise WorldError(f"mesh file {path} is not a valid OBJ mesh: not text (byte 0x{data[exc.start]:02x} at "
                         f"offset {exc.start} is not UTF-8); export it as OBJ with UVs") from None
