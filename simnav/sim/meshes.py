"""Triangle meshes with UV coordinates in metres: primitives, the ground, shelves, OBJ reading and writing.

pybullet's own primitive UVs stretch one texture copy over a whole face, so a 4 m wall and a 0.2 m box would carry
textures at very different densities; stereo matching wants the same metric density everywhere. Every mesh made
here therefore has UVs equal to metres along its surface, and `write_obj` divides them by the surface's scale_m.
Frames: a mesh is in its obstacle's own frame (centred on the obstacle's centre; z up along a cylinder's axis).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from simnav.errors import WorldError

log = logging.getLogger(__name__)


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


# ---------------------------------------------------------------------------------------------------------------
# Solid geometry of a world's obstacles: inside tests and planar clearance, straight from the spec
# ---------------------------------------------------------------------------------------------------------------

_POLYTOPE, _CYLINDER, _SPHERE, _VOXELS = 0, 1, 2, 3


@dataclass(frozen=True)
class _VoxelSolid:
    """A non-convex closed part, voxelised: occupancy[i, j, k] covers origin + pitch * ([i, j, k] + 0.5)."""

    occupancy: np.ndarray
    origin: np.ndarray
    pitch: float


def _hull_2d(points_xy: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull vertices (K, 2) of a planar point set."""
    from scipy.spatial import ConvexHull, QhullError

    pts = np.unique(np.round(points_xy, 9), axis=0)
    try:
        return pts[ConvexHull(pts).vertices]  # scipy orders 2-D hull vertices counter-clockwise
    except (QhullError, ValueError):
        # A degenerate (flat, vertical) part: its footprint is a segment; keep its two extreme points.
        d = pts - pts.mean(0)
        axis = np.linalg.svd(d, full_matrices=False)[2][0] if len(pts) > 1 else np.array([1.0, 0.0])
        t = d @ axis
        return pts[[int(np.argmin(t)), int(np.argmax(t))]]


class SolidIndex:
    """Inside tests and footprint distances for a set of obstacles, vectorised over query points.

    Boxes and convex mesh parts are half-space polytopes, cylinders and spheres are analytic, non-convex closed mesh
    parts are voxelised at 1 cm. Footprints (for `distance_xy`) are exact for upright boxes, cylinders and spheres,
    and the convex hull of the projected part for tilted primitives and mesh parts (conservative: never too far).
    Candidate (point, solid) pairs come from a uniform grid over x, y, so the cost grows with the points, not with
    points x obstacles.
    """

    def __init__(self, obstacles: tuple, meshes: dict[str, UVMesh]) -> None:
        """Index `obstacles` (ObstacleSpec); `meshes` maps each mesh obstacle's file to its loaded UVMesh."""
        planes, cyl, sph, vox = [], [], [], []
        kinds, kind_index, aabbs = [], [], []
        circles, polygons = [], []  # footprints: (cx, cy, r, zlo, zhi, sphere_cz or nan); (verts, zlo, zhi)

        def add(kind: int, index: int, lo: np.ndarray, hi: np.ndarray) -> None:
            kinds.append(kind)
            kind_index.append(index)
            aabbs.append(np.concatenate([lo, hi]))

        for o in obstacles:
            R, c = o.rotation(), np.asarray(o.position_m, float)
            if o.shape == "box":
                h = np.asarray(o.size_m, float) / 2
                corners = (np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * h) @ R.T + c
                normals = np.concatenate([R.T, -R.T])  # rows: world directions of the box's +-x, +-y, +-z
                d = -(normals @ c) - np.concatenate([h, h])
                planes.append(np.column_stack([normals, d]))
                add(_POLYTOPE, len(planes) - 1, corners.min(0), corners.max(0))
                polygons.append((_hull_2d(corners[:, :2]), corners[:, 2].min(), corners[:, 2].max()))
            elif o.shape == "cylinder":
                axis, r, hh = R[:, 2], o.radius_m, o.height_m / 2
                ext = hh * np.abs(axis) + r * np.sqrt(np.clip(1 - axis**2, 0, 1))
                cyl.append(np.concatenate([c, axis, [r, hh]]))
                add(_CYLINDER, len(cyl) - 1, c - ext, c + ext)
                if o.upright:
                    circles.append((c[0], c[1], r, c[2] - hh, c[2] + hh, np.nan))
                else:
                    rim = cylinder_mesh(r, o.height_m, 32).vertices @ R.T + c
                    polygons.append((_hull_2d(rim[:, :2]), rim[:, 2].min(), rim[:, 2].max()))
            elif o.shape == "sphere":
                r = o.radius_m
                sph.append(np.concatenate([c, [r]]))
                add(_SPHERE, len(sph) - 1, c - r, c + r)
                circles.append((c[0], c[1], r, c[2] - r, c[2] + r, c[2]))
            else:
                T = o.world_T_obstacle()
                m = meshes[o.mesh_file]
                for part in _mesh_parts(m.vertices * np.asarray(o.mesh_scale), m.faces, o.name):
                    v = part.vertices @ T[:3, :3].T + T[:3, 3]
                    lo, hi = v.min(0), v.max(0)
                    if part.is_convex_solid:
                        planes.append(_hull_planes(v))
                        add(_POLYTOPE, len(planes) - 1, lo, hi)
                    else:
                        vox.append((_voxelise(part.trimesh, 0.01), np.linalg.inv(T)))
                        add(_VOXELS, len(vox) - 1, lo, hi)
                    polygons.append((_hull_2d(v[:, :2]), lo[2], hi[2]))

        self._kinds = np.asarray(kinds, np.int64)
        self._kind_index = np.asarray(kind_index, np.int64)
        self._aabbs = np.asarray(aabbs, float).reshape(-1, 6)
        n_faces = max([len(pl) for pl in planes], default=1)
        # Padding planes (0, 0, 0, -1) are always satisfied, so every polytope can have the same face count.
        self._planes = np.tile([0.0, 0.0, 0.0, -1.0], (len(planes), n_faces, 1))
        for i, pl in enumerate(planes):
            self._planes[i, :len(pl)] = pl
        self._cyl = np.asarray(cyl, float).reshape(-1, 8)
        self._sph = np.asarray(sph, float).reshape(-1, 4)
        self._vox = vox
        self._circles = np.asarray(circles, float).reshape(-1, 6)
        self._polygons = polygons
        self._band_cache: dict[tuple[float, float], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._build_grid()

    def bounds_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi): the (2,) x, y corners of the box around every solid (m); inf/-inf when there is none."""
        if len(self._aabbs) == 0:
            return np.full(2, np.inf), np.full(2, -np.inf)
        return self._aabbs[:, :2].min(0), self._aabbs[:, 3:5].max(0)

    # -- inside tests ---------------------------------------------------------------------------------------

    def _build_grid(self) -> None:
        """Bucket solids by the x, y grid cells their bounding boxes overlap (CSR lists per cell)."""
        if len(self._aabbs) == 0:
            self._cell = 1.0
            self._grid_lo, self._grid_n = np.zeros(2), np.zeros(2, np.int64)
            self._cell_start = np.zeros(1, np.int64)
            self._cell_solids = np.zeros(0, np.int64)
            return
        sizes = self._aabbs[:, 3:5] - self._aabbs[:, 0:2]
        self._cell = float(np.clip(2.0 * np.median(sizes.max(1)), 0.2, 2.0))
        self._grid_lo = self._aabbs[:, 0:2].min(0)
        self._grid_n = np.floor((self._aabbs[:, 3:5].max(0) - self._grid_lo) / self._cell).astype(np.int64) + 1
        lo = np.floor((self._aabbs[:, 0:2] - self._grid_lo) / self._cell).astype(np.int64)
        hi = np.floor((self._aabbs[:, 3:5] - self._grid_lo) / self._cell).astype(np.int64)
        keys, solids = [], []
        for s, ((x0, y0), (x1, y1)) in enumerate(zip(lo, hi, strict=True)):
            ix, iy = np.meshgrid(np.arange(x0, x1 + 1), np.arange(y0, y1 + 1), indexing="ij")
            keys.append((ix * self._grid_n[1] + iy).ravel())
            solids.append(np.full(ix.size, s))
        keys, solids = np.concatenate(keys), np.concatenate(solids)
        order = np.argsort(keys, kind="stable")
        self._cell_solids = solids[order]
        counts = np.bincount(keys, minlength=int(np.prod(self._grid_n)))
        self._cell_start = np.concatenate([[0], np.cumsum(counts)])

    def _candidate_pairs(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(point index, solid index) pairs whose grid cell and z range agree."""
        ij = np.floor((pts[:, :2] - self._grid_lo) / self._cell).astype(np.int64)
        ok = np.all((ij >= 0) & (ij < self._grid_n), axis=1)
        point_idx = np.nonzero(ok)[0]
        key = ij[ok, 0] * self._grid_n[1] + ij[ok, 1]
        start, count = self._cell_start[key], self._cell_start[key + 1] - self._cell_start[key]
        point_idx = np.repeat(point_idx, count)
        offsets = np.arange(len(point_idx)) - np.repeat(np.cumsum(count) - count, count)
        solid_idx = self._cell_solids[np.repeat(start, count) + offsets]
        z = pts[point_idx, 2]
        keep = (z >= self._aabbs[solid_idx, 2]) & (z <= self._aabbs[solid_idx, 5])
        return point_idx[keep], solid_idx[keep]

    def contains(self, points: np.ndarray, chunk: int = 1 << 18) -> np.ndarray:
        """(N, 3) world points (m) -> (N,) bool: inside any solid."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        inside = np.zeros(len(pts), dtype=bool)
        if len(self._kinds) == 0:
            return inside
        for s in range(0, len(pts), chunk):
            block = pts[s:s + chunk]
            pi, si = self._candidate_pairs(block)
            hit = np.zeros(len(pi), dtype=bool)
            kinds, idx, q = self._kinds[si], self._kind_index[si], block[pi]
            m = kinds == _POLYTOPE
            if m.any():
                pl = self._planes[idx[m]]
                hit[m] = np.all(np.einsum("nfk,nk->nf", pl[:, :, :3], q[m]) + pl[:, :, 3] <= 1e-9, axis=1)
            m = kinds == _CYLINDER
            if m.any():
                cy = self._cyl[idx[m]]
                d = q[m] - cy[:, 0:3]
                t = np.einsum("nk,nk->n", d, cy[:, 3:6])
                radial = np.linalg.norm(d - t[:, None] * cy[:, 3:6], axis=1)
                hit[m] = (np.abs(t) <= cy[:, 7]) & (radial <= cy[:, 6])
            m = kinds == _SPHERE
            if m.any():
                sp = self._sph[idx[m]]
                hit[m] = np.linalg.norm(q[m] - sp[:, :3], axis=1) <= sp[:, 3]
            for v in np.unique(idx[kinds == _VOXELS]):
                m = (kinds == _VOXELS) & (idx == v)
                hit[m] = _voxel_lookup(self._vox[v], q[m])
            inside[s:s + chunk][pi[hit]] = True
        return inside

    # -- planar clearance ------------------------------------------------------------------------------------

    def _band(self, z_min: float, z_max: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Footprints reaching into [z_min, z_max]: circles (C, 3) and padded CCW polygons (P, K, 2) + counts."""
        key = (float(z_min), float(z_max))
        if key not in self._band_cache:
            c = self._circles
            c = c[(c[:, 3] <= z_max) & (c[:, 4] >= z_min)] if len(c) else c
            radius = c[:, 2].copy()
            sphere = ~np.isnan(c[:, 5])
            # A sphere's footprint in the band is its widest slice inside the band.
            dz = np.clip(c[sphere, 5], z_min, z_max) - c[sphere, 5]
            radius[sphere] = np.sqrt(np.maximum(c[sphere, 2] ** 2 - dz**2, 0.0))
            polys = [v for v, lo, hi in self._polygons if lo <= z_max and hi >= z_min]
            k = max([len(v) for v in polys], default=1)
            padded = np.zeros((len(polys), k, 2))
            for i, v in enumerate(polys):
                padded[i, :len(v)] = v
                padded[i, len(v):] = v[0]  # repeated vertices add zero-length edges, harmless below
            self._band_cache[key] = (np.column_stack([c[:, :2], radius]), padded,
                                     np.array([len(v) for v in polys], np.int64))
        return self._band_cache[key]

    def distance_xy(self, points_xy: np.ndarray, z_min: float = 0.0, z_max: float = 0.5,
                    chunk: int = 4096) -> np.ndarray:
        """(N, 2) world points (m) -> (N,) planar distance (m) to the nearest footprint in the band; 0 inside."""
        pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
        circles, polys, _ = self._band(z_min, z_max)
        out = np.full(len(pts), np.inf)
        # Bound the (points, polygons, vertices, 2) temporaries to about 16 MB.
        chunk = int(max(64, min(chunk, 1_000_000 // max(1, polys.shape[0] * polys.shape[1]))))
        for s in range(0, len(pts), chunk):
            q = pts[s:s + chunk]
            best = np.full(len(q), np.inf)
            if len(circles):
                d = np.linalg.norm(q[:, None, :] - circles[None, :, :2], axis=2) - circles[None, :, 2]
                best = np.minimum(best, np.maximum(d, 0.0).min(1))
            if len(polys):
                best = np.minimum(best, _polygon_distance(q, polys).min(1))
            out[s:s + chunk] = best
        return out


def _polygon_distance(q: np.ndarray, polys: np.ndarray) -> np.ndarray:
    """(N, 2) points, (P, K, 2) CCW polygons -> (N, P) distance to each polygon (0 inside)."""
    a = polys
    b = np.roll(polys, -1, axis=1)
    e = b - a  # (P, K, 2)
    w = q[:, None, None, :] - a[None]  # (N, P, K, 2)
    ee = np.maximum((e**2).sum(-1), 1e-18)
    t = np.clip((w * e[None]).sum(-1) / ee[None], 0.0, 1.0)
    d = np.linalg.norm(w - t[..., None] * e[None], axis=-1).min(-1)
    cross = e[None, ..., 0] * w[..., 1] - e[None, ..., 1] * w[..., 0]
    # Degenerate polygons (segments) have no interior: the cross test alone would call the whole line inside.
    area = 0.5 * (a[..., 0] * b[..., 1] - b[..., 0] * a[..., 1]).sum(-1)
    inside = np.all(cross >= -1e-12, axis=-1) & (area[None] > 1e-12)
    return np.where(inside, 0.0, d)


@dataclass(frozen=True)
class _Part:
    vertices: np.ndarray
    trimesh: object
    is_convex_solid: bool


def _mesh_parts(vertices: np.ndarray, faces: np.ndarray, name: str) -> list[_Part]:
    """Split a mesh (obstacle frame) into connected closed parts; flag the convex ones."""
    import trimesh
    from scipy.spatial import ConvexHull

    # Merging by position joins the faces that UV seams had split.
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=True)
    parts = []
    for comp in mesh.split(only_watertight=False):
        v = np.asarray(comp.vertices)
        try:
            hull_volume = ConvexHull(v).volume
        except Exception:  # flat or degenerate part: treat as its (zero-volume) hull
            hull_volume = 0.0
        convex = not comp.is_watertight or abs(abs(comp.volume) - hull_volume) <= 0.01 * max(hull_volume, 1e-12)
        if not comp.is_watertight:
            log.warning("mesh obstacle %s: a part is not closed; its convex hull stands in for it", name)
        parts.append(_Part(v, comp, convex))
    return parts


def _hull_planes(v: np.ndarray) -> np.ndarray:
    """(F, 4) outward half-spaces n.x + d <= 0 of the convex hull of points `v` (a flat hull gets thickness 1 mm)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        return ConvexHull(v).equations
    except QhullError:
        lo, hi = v.min(0) - 5e-4, v.max(0) + 5e-4
        eye = np.eye(3)
        return np.concatenate([np.column_stack([eye, -hi]), np.column_stack([-eye, lo])])


def _voxelise(mesh: object, pitch: float) -> _VoxelSolid:
    """Fill a closed non-convex part at `pitch` (m) in the obstacle frame."""
    grid = mesh.voxelized(pitch).fill()
    occupancy = np.asarray(grid.matrix, dtype=bool)
    origin = np.asarray(grid.translation, float) - pitch / 2  # translation is the centre of voxel (0, 0, 0)
    return _VoxelSolid(occupancy, origin, pitch)


def _voxel_lookup(entry: tuple[_VoxelSolid, np.ndarray], q_world: np.ndarray) -> np.ndarray:
    solid, obstacle_T_world = entry
    q = q_world @ obstacle_T_world[:3, :3].T + obstacle_T_world[:3, 3]
    ijk = np.floor((q - solid.origin) / solid.pitch).astype(np.int64)
    ok = np.all((ijk >= 0) & (ijk < solid.occupancy.shape), axis=1)
    out = np.zeros(len(q), dtype=bool)
    out[ok] = solid.occupancy[ijk[ok, 0], ijk[ok, 1], ijk[ok, 2]]
    return out
