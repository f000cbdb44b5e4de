"""The ZED2-like stereo rig: OpenGL matrices from pinhole intrinsics, off-screen rendering, metric depth.

Conventions:
- pixels follow OpenCV: u right, v down, the centre of the top-left pixel at (0, 0); pybullet returns image rows
  top first, so a camera-frame point (x, y, z) lands at u = fx x / z + cx, v = fy y / z + cy;
- camera frames are OpenCV optical (x right, y down, z forward); OpenGL's eye frame is x right, y up, z backward,
  so the view matrix is diag(1, -1, -1, 1) @ cam_T_world;
- the right eye is the left eye moved `baseline_m` along its +x, so disparity = fx * baseline / z exactly.
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import pybullet as p

from simnav.config import CameraMountConfig
from simnav.errors import SimnavError
from simnav.sim.client import renderer_flag
from simnav.sim.culling import ViewCuller
from simnav.sim.eye_process import RightEyeProcess
from simnav.sim.parity import match_tiny
from simnav.sim.sensor_model import SensorModel
from simnav.types import CameraModel, Lighting, StereoFrame

log = logging.getLogger(__name__)

# OpenCV optical -> OpenGL eye: flip y (down -> up) and z (forward -> backward).
_CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])
# Optical axes expressed in the robot frame (x fwd, y left, z up): x_opt = -y, y_opt = -z, z_opt = +x.
_ROBOT_R_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def check_camera(camera: CameraModel) -> None:
    """Raise SimnavError for intrinsics pybullet cannot render (non-positive focal length, near plane 0...)."""
    if camera.width_px < 1 or camera.height_px < 1:
        raise SimnavError(f"camera: image size must be positive, got {camera.width_px}x{camera.height_px}")
    if not (camera.fx_px > 0 and camera.fy_px > 0):
        raise SimnavError(f"camera: focal lengths must be positive, got fx={camera.fx_px}, fy={camera.fy_px}")
    if not camera.near_m > 0:
        raise SimnavError(f"camera: near_m must be > 0 (0 gives NaN depth in pybullet), got {camera.near_m}")
    if not camera.far_m > camera.near_m:
        raise SimnavError(f"camera: far_m ({camera.far_m}) must be greater than near_m ({camera.near_m})")
    if not camera.baseline_m > 0:
        raise SimnavError(f"camera: baseline_m must be positive, got {camera.baseline_m}")


def _pixel_offsets(renderer: str) -> tuple[float, float]:
    """Where the rasteriser samples pixel (u, v): (ox, oy) with the sample u + ox columns and v + oy rows in.

    Offsets count from the viewport's left and top edges. OpenGL (EGL) samples pixel centres (0.5, 0.5).
    TinyRenderer samples integer screen coordinates and flips the image rows, which measures as (0, 1):
    without this a rendered point sits half a pixel right of and above its OpenCV projection.
    """
    renderer_flag(renderer)
    return (0.5, 0.5) if renderer == "egl" else (0.0, 1.0)


def projection_matrix(camera: CameraModel, renderer: str = "tiny") -> tuple[float, ...]:
    """OpenGL projection matrix (16 floats, column-major) equivalent to the pinhole intrinsics.

    A camera-frame point (x, y, z) renders at the OpenCV pixel u = fx x / z + cx, v = fy y / z + cy, also for an
    asymmetric principal point and fx != fy (computeProjectionMatrixFOV cannot express them), and depth follows
    `depth_from_buffer` with the camera's near/far planes.

    Args:
        camera: intrinsics and clip planes.
        renderer: "tiny" or "egl"; the two rasterisers sample pixels half a pixel apart (see `_pixel_offsets`).
    """
    check_camera(camera)
    ox, oy = _pixel_offsets(renderer)
    w, h = camera.width_px, camera.height_px
    n, f = camera.near_m, camera.far_m
    # NDC x = 2 (u + ox) / W - 1 and NDC y = 1 - 2 (v + oy) / H, divided through by w_clip = z.
    P = np.zeros((4, 4))
    P[0, 0] = 2.0 * camera.fx_px / w
    P[0, 2] = 1.0 - 2.0 * (camera.cx_px + ox) / w
    P[1, 1] = 2.0 * camera.fy_px / h
    P[1, 2] = 2.0 * (camera.cy_px + oy) / h - 1.0
    P[2, 2] = -(f + n) / (f - n)
    P[2, 3] = -2.0 * f * n / (f - n)
    P[3, 2] = -1.0
    return tuple(float(x) for x in P.flatten(order="F"))


def view_matrix(world_T_cam: np.ndarray) -> tuple[float, ...]:
    """OpenGL view matrix (16 floats, column-major) of a camera whose OpenCV optical frame is `world_T_cam`.

    Args:
        world_T_cam: (4, 4) pose of the optical frame in the world (rigid).
    """
    T = np.asarray(world_T_cam, dtype=np.float64)
    cam_T_world = np.eye(4)
    cam_T_world[:3, :3] = T[:3, :3].T
    cam_T_world[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return tuple(float(x) for x in (_CV_TO_GL @ cam_T_world).flatten(order="F"))


def depth_from_buffer(buf: np.ndarray, near_m: float, far_m: float) -> np.ndarray:
    """Metric z-depth (m, float32) from pybullet's non-linear depth buffer in [0, 1] (1 = far plane).

    Args:
        buf: (H, W) depth buffer as returned by getCameraImage.
        near_m: near clip plane of the projection (m).
        far_m: far clip plane of the projection (m).
    """
    n, f = np.float32(near_m), np.float32(far_m)
    # In place on one float32 temporary: this runs on every frame.
    depth = np.multiply(np.asarray(buf, dtype=np.float32), -(f - n))
    depth += f
    np.divide(f * n, depth, out=depth)
    return depth


def mount_transform(camera: CameraModel, mount: CameraMountConfig) -> np.ndarray:
    """robot_T_cam: (4, 4) pose of the left optical frame in the robot frame.

    The mount position is the midpoint of the two eyes; the left eye sits baseline/2 to its left (camera -x).
    A positive pitch tilts the optical axis down (a rotation about robot +y).
    """
    c, s = math.cos(mount.pitch_rad), math.sin(mount.pitch_rad)
    R_pitch = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    R = R_pitch @ _ROBOT_R_OPTICAL
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.array([mount.x_m, mount.y_m, mount.z_m]) + R @ np.array([-camera.baseline_m / 2, 0.0, 0.0])
    return T


@dataclass(frozen=True)
class RawImage:
    """One eye's renderer output: RGBA (H, W, 4) uint8, depth buffer (H, W) float32, segmentation (H, W) int32."""

    rgba: np.ndarray
    depth_buffer: np.ndarray
    segmentation: np.ndarray


class StereoRig:
    """A rectified stereo pair on the robot, rendered with pybullet's off-screen renderer.

    Attributes:
        camera: intrinsics and baseline of both eyes.
        robot_T_cam: (4, 4) left optical frame in the robot frame.
        left_T_right: (4, 4) right optical frame in the left one (a pure +x translation by the baseline).
        projection: the OpenGL projection matrix both eyes use.
    """

    def __init__(self, client: int, camera: CameraModel, mount: CameraMountConfig, sensor: SensorModel | None = None,
                 renderer: str = "tiny", lighting: Lighting | None = None, match_tiny_renderer: bool = True,
                 static_bodies: Sequence[int] = ()) -> None:
        """Set up the rig.

        Args:
            client: pybullet client id (for "egl", `connect(renderer="egl")` must have loaded the plugin).
            camera: intrinsics, baseline and clip planes.
            mount: where the pair sits on the robot.
            sensor: photometric sensor model applied to both images; None renders ideal images.
            renderer: "tiny" (TinyRenderer) or "egl" (hardware OpenGL through the EGL plugin). It must match the
                client's: once `connect(renderer="egl")` has loaded the plugin, pybullet renders with it whatever
                flag is passed, and the two rasterisers sample pixels half a pixel apart.
            lighting: light direction and shading; None uses `Lighting()`.
            match_tiny_renderer: for "egl", reshade each image to TinyRenderer's light model and background
                (`simnav.sim.parity.match_tiny`) so the two renderers give the same images within the tolerance
                of docs/results/renderers.md; False returns the plugin's raw images. No effect for "tiny".
            static_bodies: bodies that never move; with "tiny", those outside both eyes' view are hidden while a
                pair renders (`simnav.sim.culling`: the same images, fewer bodies drawn). `culler` is None
                without them or with "egl"; set it to None to draw every body.

        Raises:
            SimnavError: for invalid intrinsics or an unknown renderer.
        """
        check_camera(camera)
        self._client = client
        self.camera = camera
        self.mount = mount
        self.sensor = sensor
        self.renderer = renderer
        self._renderer_flag = renderer_flag(renderer)
        self.lighting = lighting or Lighting()
        self.robot_T_cam = mount_transform(camera, mount)
        self.left_T_right = np.eye(4)
        self.left_T_right[0, 3] = camera.baseline_m
        self.projection = projection_matrix(camera, renderer)
        self.match_tiny_renderer = bool(match_tiny_renderer) and renderer == "egl"
        self.culler = ViewCuller(client, static_bodies, camera) if static_bodies and renderer == "tiny" else None
        #: Renders the right eye in a second process (`simnav.sim.eye_process`); set by `open_scene` with
        #: `camera.parallel_eyes`, None to render both eyes here.
        self.right_eye: RightEyeProcess | None = None

    def close(self) -> None:
        """Stop the right-eye process, if any."""
        if self.right_eye is not None:
            self.right_eye.close()
            self.right_eye = None

    def set_lighting(self, lighting: Lighting) -> None:
        """Use `lighting` for the following renders (the lighting randomisation hook)."""
        self.lighting = lighting

    def eye_positions(self) -> np.ndarray:
        """(2, 3) left and right optical centres in the robot frame (m)."""
        right = self.robot_T_cam @ self.left_T_right
        return np.stack([self.robot_T_cam[:3, 3], right[:3, 3]])

    def _light_kwargs(self) -> dict[str, object]:
        li = self.lighting
        return {"lightDirection": li.direction, "lightColor": li.color, "lightAmbientCoeff": li.ambient,
                "lightDiffuseCoeff": li.diffuse, "lightSpecularCoeff": li.specular, "shadow": int(li.shadows)}

    def culled(self, world_T_eyes: Sequence[np.ndarray]) -> contextlib.AbstractContextManager:
        """A block in which the static bodies none of the eyes at `world_T_eyes` (4, 4 each) can see are hidden.

        Nothing is hidden when culling is off, or when the lighting casts shadows: a body outside the view can cast
        a shadow into it.
        """
        if self.culler is None or self.lighting.shadows:
            return contextlib.nullcontext()
        return self.culler.hidden(world_T_eyes)

    def _both_eyes(self, world_T_cam: np.ndarray) -> list[np.ndarray]:
        return [world_T_cam, world_T_cam @ self.left_T_right]

    def raw_image(self, world_T_cam: np.ndarray, segmentation: bool) -> RawImage:
        """One getCameraImage call from the optical frame `world_T_cam` (4, 4); no culling, no post-processing."""
        flags = 0 if segmentation else p.ER_NO_SEGMENTATION_MASK
        _, _, rgba, depth, seg = p.getCameraImage(
            self.camera.width_px, self.camera.height_px, viewMatrix=view_matrix(world_T_cam),
            projectionMatrix=self.projection, renderer=self._renderer_flag, flags=flags,
            physicsClientId=self._client, **self._light_kwargs())
        h, w = self.camera.height_px, self.camera.width_px
        # pybullet returns numpy arrays when built with numpy (the PyPI wheels are); reshape covers both layouts.
        return RawImage(np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4),
                        np.asarray(depth, dtype=np.float32).reshape(h, w),
                        np.asarray(seg, dtype=np.int32).reshape(h, w))

    def render_world(self, world_T_cam: np.ndarray, time_s: float = 0.0) -> StereoFrame:
        """Render the pair with the left optical frame at `world_T_cam` (4, 4), e.g. for a free-flying camera."""
        world_T_cam = np.asarray(world_T_cam, dtype=np.float64)
        if self.right_eye is not None:
            # The copy draws the right eye while this process draws the left.
            self.right_eye.request(world_T_cam @ self.left_T_right, self.lighting)
            with self.culled([world_T_cam]):
                left = self.raw_image(world_T_cam, segmentation=True)
            rgba, depth_buffer = self.right_eye.receive()
            right = RawImage(rgba, depth_buffer, np.empty((0, 0), np.int32))
        else:
            with self.culled(self._both_eyes(world_T_cam)):
                left = self.raw_image(world_T_cam, segmentation=True)
                right = self.raw_image(world_T_cam @ self.left_T_right, segmentation=False)
        # cv2 drops the alpha channel about 5x faster than a numpy slice-and-copy.
        left_rgb = cv2.cvtColor(left.rgba, cv2.COLOR_RGBA2RGB)
        right_rgb = cv2.cvtColor(right.rgba, cv2.COLOR_RGBA2RGB)
        depth = depth_from_buffer(left.depth_buffer, self.camera.near_m, self.camera.far_m)
        if self.match_tiny_renderer:
            # Before the sensor model: it stands for the camera, which sees the scene TinyRenderer would draw.
            left_rgb = match_tiny(left_rgb, depth, left.segmentation >= 0, self.camera, world_T_cam, self.lighting)
            right_depth = depth_from_buffer(right.depth_buffer, self.camera.near_m, self.camera.far_m)
            # The right eye has no segmentation mask; EGL leaves the depth buffer at exactly 1 where nothing was hit.
            right_rgb = match_tiny(right_rgb, right_depth, right.depth_buffer < 1.0, self.camera,
                                   world_T_cam @ self.left_T_right, self.lighting)
        if self.sensor is not None:
            left_rgb, right_rgb = self.sensor.apply(left_rgb, right_rgb)
        # Pixels that hit nothing read the far plane exactly (the buffer is 1 there; rounding can leave it a hair
        # off), so the "far where nothing was hit" contract holds bit-exactly.
        np.copyto(depth, np.float32(self.camera.far_m), where=left.segmentation < 0)
        return StereoFrame(left_rgb, right_rgb, depth, left.segmentation, self.camera, world_T_cam,
                           self.robot_T_cam, float(time_s))

    def render(self, world_T_robot: np.ndarray, time_s: float = 0.0) -> StereoFrame:
        """Render the pair from the robot pose.

        Args:
            world_T_robot: (4, 4) pose of the robot frame in the world.
            time_s: simulated time to stamp the frame with (s).

        Returns:
            The StereoFrame: left/right RGB uint8 (after the sensor model), left metric z-depth float32 (far_m
            where nothing was hit), left segmentation int32 (body id, -1 background).
        """
        return self.render_world(np.asarray(world_T_robot, dtype=np.float64) @ self.robot_T_cam, time_s)

    def render_bare_pair_for_benchmark(self, world_T_robot: np.ndarray) -> float:
        """Time two bare getCameraImage calls (left with segmentation, right without) from the robot pose.

        This is the floor `render` is measured against: the same renderer calls (culled alike) with no
        post-processing.

        Returns:
            Wall time of the two calls (s).
        """
        world_T_cam = np.asarray(world_T_robot, dtype=np.float64) @ self.robot_T_cam
        view_l = view_matrix(world_T_cam)
        view_r = view_matrix(world_T_cam @ self.left_T_right)
        light = self._light_kwargs()
        w, h = self.camera.width_px, self.camera.height_px
        t0 = time.perf_counter()
        with self.culled(self._both_eyes(world_T_cam)):
            p.getCameraImage(w, h, viewMatrix=view_l, projectionMatrix=self.projection,
                             renderer=self._renderer_flag, physicsClientId=self._client, **light)
            p.getCameraImage(w, h, viewMatrix=view_r, projectionMatrix=self.projection,
                             renderer=self._renderer_flag, flags=p.ER_NO_SEGMENTATION_MASK,
                             physicsClientId=self._client, **light)
        return time.perf_counter() - t0
