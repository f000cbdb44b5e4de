"""The stereo rig: projection from intrinsics, metric depth, disparity consistency with real OpenCV SGBM."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pybullet as p
import pytest

from simnav.config import CameraMountConfig, SensorConfig
from simnav.errors import SimnavError
from simnav.sim.client import connect, disconnect
from simnav.sim.sensor_model import SensorModel
from simnav.sim.stereo import StereoRig, depth_from_buffer, mount_transform, projection_matrix, view_matrix
from simnav.types import CameraModel, Lighting

# A free-flying rig: the left optical frame is the pose passed to render_world.
FREE = CameraMountConfig(x_m=0.0, y_m=0.0, z_m=1.0, pitch_rad=0.0)


def world_T_optical(position: tuple[float, float, float]) -> np.ndarray:
    """A camera looking along world +x (image right = world -y, image down = world -z) at `position`."""
    T = np.eye(4)
    T[:3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    T[:3, 3] = position
    return T


@pytest.fixture()
def client():
    c = connect()
    yield c
    disconnect(c)


def noise_texture(rng: np.random.Generator, px: int = 256) -> np.ndarray:
    """(px, px, 3) uint8 multi-scale noise: features at every scale so matching works near and far."""
    img = np.zeros((px, px), np.float32)
    for s in (8, 16, 32, 64, 128):
        layer = rng.standard_normal((s, s)).astype(np.float32)
        img += cv2.resize(layer, (px, px), interpolation=cv2.INTER_CUBIC) * s ** -0.3
    img = (img - img.min()) / (img.max() - img.min()) * 255.0
    return np.repeat(img[..., None], 3, axis=2).astype(np.uint8)


def textured_box(client: int, texture: int, centre: tuple[float, float, float],
                 half: tuple[float, float, float]) -> int:
    visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    body = p.createMultiBody(0, -1, visual, basePosition=centre, physicsClientId=client)
    p.changeVisualShape(body, -1, textureUniqueId=texture, rgbaColor=(1, 1, 1, 1), physicsClientId=client)
    return body


# ---------------------------------------------------------------------------------------------------------------
# Matrices
# ---------------------------------------------------------------------------------------------------------------


def test_projection_matches_pybullet_fov_for_a_centred_camera():
    cam = CameraModel(640, 360, 320.0, 320.0, 319.5, 179.5, 0.12, 0.1, 30.0)
    fov_deg = math.degrees(2 * math.atan(cam.height_px / 2 / cam.fy_px))
    expected = p.computeProjectionMatrixFOV(fov_deg, cam.width_px / cam.height_px, cam.near_m, cam.far_m)
    # OpenGL samples pixel centres, so a centred principal point gives the symmetric frustum.
    np.testing.assert_allclose(projection_matrix(cam, "egl"), expected, atol=1e-6)
    # TinyRenderer samples pixel corners: the same frustum shifted by half a pixel.
    tiny = np.array(projection_matrix(cam, "tiny")).reshape(4, 4, order="F")
    assert tiny[0, 2] == pytest.approx(1.0 / cam.width_px) and tiny[1, 2] == pytest.approx(1.0 / cam.height_px)


def test_depth_from_buffer_inverts_the_opengl_depth():
    near, far = 0.05, 20.0
    z = np.array([[0.05, 0.3, 1.0], [2.5, 10.0, 20.0]])
    ndc = (far + near) / (far - near) - 2 * far * near / ((far - near) * z)
    buf = (ndc + 1) / 2
    depth = depth_from_buffer(buf, near, far)
    assert depth.dtype == np.float32
    np.testing.assert_allclose(depth, z, rtol=2e-5)


def test_view_matrix_maps_optical_frame_to_opengl_eye():
    T = world_T_optical((1.0, 2.0, 0.5))
    V = np.array(view_matrix(T)).reshape(4, 4, order="F")
    ahead = V @ np.array([4.0, 2.0, 0.5, 1.0])        # 3 m along the optical axis
    right_down = V @ np.array([1.0, 1.0, -0.5, 1.0])  # 1 m to the image right (world -y), 1 m down
    np.testing.assert_allclose(ahead, [0.0, 0.0, -3.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(right_down, [1.0, -1.0, 0.0, 1.0], atol=1e-12)


def test_mount_transform_places_left_eye_and_pitch():
    cam = CameraModel(64, 48, 50.0, 50.0, 31.5, 23.5, 0.12, 0.05, 20.0)
    mount = CameraMountConfig(x_m=0.2, y_m=0.0, z_m=0.3, pitch_rad=0.3)
    T = mount_transform(cam, mount)
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [0.2, 0.06, 0.3], atol=1e-12)   # left eye on the robot's left (+y)
    axis = T[:3, 2]                                                      # optical z in the robot frame
    np.testing.assert_allclose(axis, [math.cos(0.3), 0.0, -math.sin(0.3)], atol=1e-12)   # pitched down
    np.testing.assert_allclose(T[:3, 0], [0.0, -1.0, 0.0], atol=1e-12)   # image right = robot right


@pytest.mark.parametrize("bad", [{"fx_px": 0.0}, {"fy_px": -1.0}, {"near_m": 0.0}, {"far_m": 0.01}])
def test_invalid_intrinsics_raise(client, bad):
    fields = {"width_px": 64, "height_px": 48, "fx_px": 50.0, "fy_px": 50.0, "cx_px": 31.5, "cy_px": 23.5,
              "baseline_m": 0.12, "near_m": 0.05, "far_m": 20.0} | bad
    with pytest.raises(SimnavError):
        StereoRig(client, CameraModel(**fields), FREE)


# ---------------------------------------------------------------------------------------------------------------
# Rendering
# ---------------------------------------------------------------------------------------------------------------


def test_asymmetric_intrinsics_put_a_point_at_its_pixel(client):
    # Non-square image, fx != fy and a principal point well off the centre.
    cam = CameraModel(240, 150, 180.0, 140.0, 97.3, 88.6, 0.12, 0.05, 20.0)
    rig = StereoRig(client, cam, FREE)
    T = world_T_optical((0.0, 0.0, 1.0))
    rng = np.random.default_rng(3)
    errors = []
    for _ in range(8):
        z = rng.uniform(2.0, 4.0)
        u, v = rng.uniform(25, cam.width_px - 25), rng.uniform(20, cam.height_px - 20)
        point_cam = np.array([(u - cam.cx_px) * z / cam.fx_px, (v - cam.cy_px) * z / cam.fy_px, z, 1.0])
        centre = (T @ point_cam)[:3]
        sphere = p.createMultiBody(0, -1, p.createVisualShape(p.GEOM_SPHERE, radius=0.06, physicsClientId=client),
                                   basePosition=centre.tolist(), physicsClientId=client)
        frame = rig.render_world(T)
        rows, cols = np.nonzero(frame.segmentation == sphere)
        assert len(rows) > 10
        errors.append((cols.mean() - u, rows.mean() - v))
        # Depth at the sphere's nearest pixel is about its centre depth minus the radius.
        assert frame.depth_m[rows, cols].min() == pytest.approx(z - 0.06, abs=0.02)
        p.removeBody(sphere, physicsClientId=client)
    errors = np.array(errors)
    assert np.abs(errors.mean(axis=0)).max() < 0.2, errors     # no systematic half-pixel shift
    assert np.abs(errors).max() < 0.5, errors


def test_frame_contents_and_depth(client):
    cam = CameraModel(96, 64, 70.0, 70.0, 47.5, 31.5, 0.12, 0.05, 20.0)
    wall = p.createMultiBody(0, -1, p.createVisualShape(p.GEOM_BOX, halfExtents=(0.05, 1.0, 3.0),
                                                        physicsClientId=client),
                             basePosition=(3.05, -1.0, 1.0), physicsClientId=client)   # face at x = 3, world y < 0
    rig = StereoRig(client, cam, FREE)
    world_T_robot = np.eye(4)
    frame = rig.render(world_T_robot, time_s=1.25)
    assert frame.left_rgb.shape == frame.right_rgb.shape == (64, 96, 3)
    assert frame.left_rgb.dtype == frame.right_rgb.dtype == np.uint8
    assert frame.depth_m.dtype == np.float32 and frame.depth_m.shape == (64, 96)
    assert frame.segmentation.dtype == np.int32 and frame.time_s == 1.25
    np.testing.assert_allclose(frame.world_T_cam, world_T_robot @ rig.robot_T_cam)
    np.testing.assert_allclose(frame.robot_T_cam, rig.robot_T_cam)
    # The wall fills the image right of the left eye's centre column; the left half sees nothing.
    hit = frame.segmentation == wall
    assert hit[:, -5:].all() and not hit[:, :20].any()
    np.testing.assert_allclose(frame.depth_m[hit], 3.0, atol=2e-3)           # z-depth, not ray length
    assert np.all(frame.depth_m[frame.segmentation == -1] == np.float32(cam.far_m))
    # The right eye sits 0.12 m further right, so it sees the wall start further left in its image.
    eyes = rig.eye_positions()
    np.testing.assert_allclose(eyes[1] - eyes[0], [0.0, -0.12, 0.0], atol=1e-12)


def test_lighting_is_passed_to_the_renderer(client):
    cam = CameraModel(64, 48, 50.0, 50.0, 31.5, 23.5, 0.12, 0.05, 20.0)
    p.createMultiBody(0, -1, p.createVisualShape(p.GEOM_BOX, halfExtents=(0.05, 2.0, 2.0), physicsClientId=client),
                      basePosition=(2.0, 0.0, 1.0), physicsClientId=client)
    rig = StereoRig(client, cam, FREE, lighting=Lighting(ambient=0.9, diffuse=0.1))
    bright = rig.render(np.eye(4)).left_rgb.astype(float).mean()
    rig.set_lighting(Lighting(ambient=0.2, diffuse=0.1))
    dark = rig.render(np.eye(4)).left_rgb.astype(float).mean()
    assert bright > dark + 20


@pytest.mark.parametrize("sensor_cfg", [None, SensorConfig()], ids=["ideal", "zed2"])
def test_sgbm_disparity_matches_fx_b_over_z(client, tmp_path, sensor_cfg):
    rng = np.random.default_rng(0)
    png = tmp_path / "noise.png"
    cv2.imwrite(str(png), noise_texture(rng))
    texture = p.loadTexture(str(png), physicsClientId=client)
    # A textured back wall at 6 m and boxes at 1.7, 2.7 and 3.7 m (front faces).
    textured_box(client, texture, (6.5, 0.0, 1.0), (0.5, 6.0, 4.0))
    textured_box(client, texture, (2.0, -0.6, 1.2), (0.3, 0.3, 0.3))
    textured_box(client, texture, (3.0, 0.7, 0.7), (0.3, 0.4, 0.4))
    textured_box(client, texture, (4.0, -0.3, 1.5), (0.3, 0.5, 0.3))
    cam = CameraModel(320, 192, 200.0, 200.0, 159.5, 95.5, 0.12, 0.05, 20.0)
    sensor = None if sensor_cfg is None else SensorModel(sensor_cfg, np.random.default_rng(1))
    rig = StereoRig(client, cam, FREE, sensor=sensor)
    frame = rig.render_world(world_T_optical((0.0, 0.0, 1.0)))

    n_disp = 48
    sgbm = cv2.StereoSGBM_create(minDisparity=0, numDisparities=n_disp, blockSize=5, P1=8 * 25, P2=32 * 25,
                                 uniquenessRatio=10, speckleWindowSize=50, speckleRange=2, disp12MaxDiff=1,
                                 mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    grey = [cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) for img in (frame.left_rgb, frame.right_rgb)]
    disparity = sgbm.compute(*grey).astype(np.float32) / 16.0
    truth = cam.disparity_px(frame.depth_m)
    valid = (disparity > 0) & (frame.segmentation >= 0)
    valid[:, :n_disp] = False          # SGBM has no match candidates in the left border
    assert valid.mean() > 0.6
    error = np.abs(disparity - truth)[valid]
    assert np.median(error) < 1.0
    # In practice the pair is pixel exact: the median error is a small fraction of a pixel, with no bias.
    assert np.median(error) < 0.3
    assert abs(np.median((disparity - truth)[valid])) < 0.1
    # Every range of depths contributes (the boxes are not lost in the wall).
    for lo, hi in ((1.5, 2.0), (2.5, 3.0), (3.5, 4.0), (5.9, 6.1)):
        assert np.count_nonzero(valid & (frame.depth_m > lo) & (frame.depth_m < hi)) > 200


def test_egl_renderer_agrees_with_tiny_when_available():
    try:
        egl = connect("egl")
    except SimnavError as exc:
        pytest.skip(f"EGL renderer not available: {exc}")
    # The renderer is a property of the client: once the EGL plugin is loaded pybullet renders with it whatever
    # flag is passed, so compare two clients holding the same scene.
    tiny = connect("tiny")
    try:
        cam = CameraModel(160, 96, 120.0, 100.0, 70.2, 55.1, 0.12, 0.05, 20.0)
        T = world_T_optical((0.0, 0.0, 1.0))
        centroids = {}
        for renderer, c in (("tiny", tiny), ("egl", egl)):
            sphere = p.createMultiBody(0, -1, p.createVisualShape(p.GEOM_SPHERE, radius=0.2, physicsClientId=c),
                                       basePosition=(3.0, -0.4, 1.3), physicsClientId=c)
            frame = StereoRig(c, cam, FREE, renderer=renderer).render_world(T)
            centroids[renderer] = np.argwhere(frame.segmentation == sphere).mean(axis=0)
        np.testing.assert_allclose(centroids["tiny"], centroids["egl"], atol=0.25)
    finally:
        disconnect(tiny)
        disconnect(egl)
