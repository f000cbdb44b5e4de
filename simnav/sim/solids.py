"""Solid geometry of a world's obstacles, straight from the spec: inside tests and planar clearance.

The ground-truth queries of simnav: `SolidIndex.contains` (is a point inside an obstacle: geometry occupancy,
free-space checks of procedural worlds) and `SolidIndex.distance_xy` (planar distance to the nearest obstacle
footprint in a height band: the trial's clearance metric, pose sampling of datasets). Frames: world, metres.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from simnav.sim.meshes import UVMesh, cylinder_mesh

log = logging.getLogger(__name__)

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
        # Per band: each padded polygon's centroid (P, 2) and bounding radius (P,), for `_candidates`.
        self._bounds_cache: dict[tuple[float, float], tuple[np.ndarray, np.ndarray]] = {}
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
        bounds = self._polygon_bounds(z_min, z_max)
        out = np.full(len(pts), np.inf)
        # Bound the (points, polygons, vertices, 2) temporaries to about 16 MB.
        chunk = int(max(64, min(chunk, 1_000_000 // max(1, polys.shape[0] * polys.shape[1]))))
        for s in range(0, len(pts), chunk):
            q = pts[s:s + chunk]
            near_circles, near_polys = self._candidates(q, circles, polys, bounds)
            best = np.full(len(q), np.inf)
            if len(near_circles):
                d = np.linalg.norm(q[:, None, :] - near_circles[None, :, :2], axis=2) - near_circles[None, :, 2]
                best = np.minimum(best, np.maximum(d, 0.0).min(1))
            if len(near_polys):
                best = np.minimum(best, _polygon_distance(q, near_polys).min(1))
            out[s:s + chunk] = best
        return out

    def _polygon_bounds(self, z_min: float, z_max: float) -> tuple[np.ndarray, np.ndarray]:
        """The band's polygons' centroids (P, 2) and bounding radii (P,) about them (m), computed once."""
        key = (float(z_min), float(z_max))
        if key not in self._bounds_cache:
            polys = self._band(z_min, z_max)[1]
            centroid = polys.mean(1)
            radius = np.linalg.norm(polys - centroid[:, None], axis=2).max(1) if len(polys) else np.zeros(0)
            self._bounds_cache[key] = (centroid, radius)
        return self._bounds_cache[key]

    @staticmethod
    def _candidates(q: np.ndarray, circles: np.ndarray, polys: np.ndarray,
                    bounds: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """The footprints that can be nearest to some point of `q` (N, 2): the exact answer from far fewer.

        All points lie within h of their bounding box's centre c. A footprint at distance D from c is at least
        D - h and at most D + h from every point, so no point's nearest footprint is farther from c than
        min(D) + 2h: the others are dropped. D is bounded from below for a polygon by its bounding circle, and
        from above by its first vertex. A clearance check (one footprint outline among 240 BARN cylinders) keeps
        a handful.
        """
        lo, hi = q.min(0), q.max(0)
        centre, h = (lo + hi) / 2, float(np.linalg.norm(hi - lo)) / 2
        upper, lower = [], []
        if len(circles):
            d_circle = np.maximum(np.linalg.norm(circles[:, :2] - centre, axis=1) - circles[:, 2], 0.0)
            upper.append(d_circle)
            lower.append(d_circle)
        if len(polys):
            centroid, radius = bounds
            lower.append(np.maximum(np.linalg.norm(centroid - centre, axis=1) - radius, 0.0))
            upper.append(np.linalg.norm(polys[:, 0] - centre, axis=1))
        if not upper:
            return circles, polys
        reach = min(float(u.min()) for u in upper) + 2 * h
        keep_circles = circles[lower[0] <= reach] if len(circles) else circles
        keep_polys = polys[lower[-1] <= reach] if len(polys) else polys
        return keep_circles, keep_polys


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
