"""View-frustum culling of static bodies for TinyRenderer: the same images, fewer bodies drawn.

TinyRenderer has no culling of its own: every visual shape of every body is transformed and rasterised on every
`getCameraImage`, also the ones behind the camera or beside its field of view. In a BARN world (about 240
cylinders) the camera sees about a third of them, and the rest cost time without a single pixel. A body whose
colour has alpha 0 is skipped by TinyRenderer, so the culler hides the static bodies that no eye can see for the
duration of one stereo pair and restores their colours afterwards (2 us a body per change).

The test is conservative: a body is hidden only when its bounding sphere (the centre and half diagonal of its
axis-aligned bounding box, plus `MARGIN_M`) lies wholly outside the view frustum of every eye, the frustum widened
by `MARGIN_PX` on each side of the image. A hidden body therefore never covers a pixel, and the images, depth and
segmentation are bit-identical to an unculled render (tests/sim/test_culling.py). Shadows are the exception: a body
outside the view can cast a shadow into it, so nothing is culled when the lighting casts shadows.

Frames: eye poses are OpenCV optical frames in the world (x right, y down, z forward), bounding spheres are in the
world frame, in metres.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence

import numpy as np
import pybullet as p

from simnav.types import CameraModel

#: Added to every bounding sphere's radius (m): covers the collision margin and mesh rounding of the AABB.
MARGIN_M = 0.05
#: The frustum is widened by this many pixels on every side of the image.
MARGIN_PX = 2.0


class ViewCuller:
    """Hides the static bodies outside every eye's view frustum while a stereo pair renders.

    Args:
        client: pybullet client id.
        body_ids: bodies that may be hidden. They must not move (their bounding spheres are computed once here),
            and their visual shape must lie inside their collision shape's AABB, as simnav's obstacles do (one
            mesh or primitive for both). A body without a collision shape has no AABB and is never hidden.
        camera: intrinsics and clip planes shared by the eyes.
    """

    def __init__(self, client: int, body_ids: Sequence[int], camera: CameraModel) -> None:
        self._client = client
        self.body_ids = np.asarray(list(body_ids), dtype=np.int64)
        centres, radii, colours = [], [], []
        for body in self.body_ids:
            lo, hi = (np.asarray(c, dtype=np.float64) for c in p.getAABB(int(body), physicsClientId=client))
            centres.append((lo + hi) / 2)
            has_collision = bool(p.getCollisionShapeData(int(body), -1, physicsClientId=client))
            radii.append(np.linalg.norm(hi - lo) / 2 + MARGIN_M if has_collision else np.inf)
            shapes = p.getVisualShapeData(int(body), physicsClientId=client)
            # The base link's colour (index 7 of a visual shape record); hiding only the base suits simnav's
            # obstacles, which are single-link bodies.
            colours.append(next((tuple(s[7]) for s in shapes if s[1] == -1), (1.0, 1.0, 1.0, 1.0)))
        self._centres = np.reshape(np.asarray(centres, dtype=np.float64), (-1, 3))
        self._radii = np.asarray(radii, dtype=np.float64)
        self._colours = colours
        self._planes = _frustum_planes(camera)

    def outside(self, world_T_eyes: Sequence[np.ndarray]) -> np.ndarray:
        """Which bodies no eye can see.

        Args:
            world_T_eyes: (4, 4) optical-frame poses of the eyes in the world.

        Returns:
            (N,) bool over `body_ids`, True where the bounding sphere lies wholly outside every eye's frustum.
        """
        outside = np.ones(len(self.body_ids), dtype=bool)
        for world_T_eye in world_T_eyes:
            T = np.asarray(world_T_eye, dtype=np.float64)
            # World -> eye: R^T (x - t), for all centres at once.
            local = (self._centres - T[:3, 3]) @ T[:3, :3]
            distance = local @ self._planes[:, :3].T + self._planes[:, 3]
            outside &= (distance < -self._radii[:, None]).any(axis=1)
        return outside

    @contextlib.contextmanager
    def hidden(self, world_T_eyes: Sequence[np.ndarray]) -> Iterator[int]:
        """Hide the bodies no eye can see for the duration of the block; yields how many were hidden."""
        hide = np.flatnonzero(self.outside(world_T_eyes))
        for i in hide:
            p.changeVisualShape(int(self.body_ids[i]), -1, rgbaColor=[1.0, 1.0, 1.0, 0.0],
                                physicsClientId=self._client)
        try:
            yield len(hide)
        finally:
            for i in hide:
                p.changeVisualShape(int(self.body_ids[i]), -1, rgbaColor=list(self._colours[i]),
                                    physicsClientId=self._client)


def _frustum_planes(camera: CameraModel) -> np.ndarray:
    """(6, 4) inward planes (unit normal n, offset d) of the widened view frustum in the optical frame.

    A point x is inside when n . x + d >= 0 for every plane. The side planes pass through the optical centre and
    the image edges widened by `MARGIN_PX`: u >= u_min means fx x - (u_min - cx) z >= 0, and likewise for the rest.
    """
    u_min, u_max = -0.5 - MARGIN_PX, camera.width_px - 0.5 + MARGIN_PX
    v_min, v_max = -0.5 - MARGIN_PX, camera.height_px - 0.5 + MARGIN_PX
    fx, fy, cx, cy = camera.fx_px, camera.fy_px, camera.cx_px, camera.cy_px
    planes = np.array([
        [fx, 0.0, -(u_min - cx), 0.0],    # left edge
        [-fx, 0.0, u_max - cx, 0.0],      # right edge
        [0.0, fy, -(v_min - cy), 0.0],    # top edge
        [0.0, -fy, v_max - cy, 0.0],      # bottom edge
        [0.0, 0.0, 1.0, -camera.near_m],  # near plane
        [0.0, 0.0, -1.0, camera.far_m],   # far plane
    ])
    planes /= np.linalg.norm(planes[:, :3], axis=1, keepdims=True)
    return planes
