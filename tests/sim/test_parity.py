"""Renderer parity: the light models of simnav.sim.parity, the reshading of EGL images, and `camera.renderer: auto`.

The pybullet tests render small frames with both renderers in two clients (the EGL plugin, once loaded, renders
everything its client draws) and skip when the EGL plugin does not load here.
"""

from __future__ import annotations

import logging
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pybullet as p
import pytest

from simnav.config import (
    RENDER_PARITY,
    RENDER_PARITY_TOLERANCE_GREY,
    CameraConfig,
    SimnavConfig,
    renderers_agree,
    replace,
)
from simnav.errors import SimnavError
from simnav.sim.client import RENDERERS, auto_renderer, connect, disconnect, resolve_renderer
from simnav.sim.meshes import sphere_mesh, write_obj
from simnav.sim.parity import (
    TINY_BACKGROUND_RGB,
    camera_normals,
    egl_shading,
    normals_from_depth,
    tiny_shading,
    unit_light,
)
from simnav.sim.scene import open_scene
from simnav.sim.stereo import depth_from_buffer, projection_matrix, renderer_flag, view_matrix
from simnav.types import CameraModel, Lighting, StereoFrame

# The small frame of the parity test: 224x128 with the default camera's 100 degree field of view.
SMALL = {"width_px": 224, "height_px": 128, "fx_px": 94.0, "fy_px": 94.0}


@pytest.fixture(scope="module")
def egl_available() -> None:
    try:
        disconnect(connect("egl"))
    except SimnavError as exc:
        pytest.skip(f"EGL renderer not available: {exc}")


def _optical_looking_along_x(position: tuple[float, float, float]) -> np.ndarray:
    """world_T_cam of a level camera at `position` looking along world +x."""
    T = np.eye(4)
    T[:3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    T[:3, 3] = position
    return T


# ---------------------------------------------------------------------------------------------------------------
# The formulas (no rendering)
# ---------------------------------------------------------------------------------------------------------------


def test_camera_normals_of_a_tilted_plane():
    cam = CameraModel(64, 48, 50.0, 55.0, 31.5, 23.5, 0.12, 0.05, 20.0)
    normal = np.array([0.3, -0.5, -0.8])
    normal /= np.linalg.norm(normal)
    # The plane n . P = -2 (in front of the camera, facing it): z = -2 / (n . (x, y, 1)).
    v, u = np.mgrid[0:48, 0:64]
    rays = np.stack([(u - cam.cx_px) / cam.fx_px, (v - cam.cy_px) / cam.fy_px, np.ones(u.shape)], -1)
    depth = (-2.0 / (rays @ normal)).astype(np.float32)
    got = np.stack(camera_normals(depth, cam), -1)
    got /= np.linalg.norm(got, axis=-1, keepdims=True)
    # One-sided differences are first-order accurate on a slanted plane.
    np.testing.assert_allclose(got, np.broadcast_to(normal, got.shape), atol=1e-2)
    # Rotated into the world with world_R_cam.
    R = _optical_looking_along_x((0, 0, 1))[:3, :3]
    np.testing.assert_allclose(normals_from_depth(depth, cam, R)[10, 10], R @ normal, atol=1e-2)


def test_camera_normals_stay_on_their_surface_next_to_an_edge():
    cam = CameraModel(32, 32, 30.0, 30.0, 15.5, 15.5, 0.12, 0.05, 20.0)
    depth = np.full((32, 32), 2.0, np.float32)
    depth[:, 16:] = 6.0  # a wall far behind the right half
    nx, ny, nz = camera_normals(depth, cam)
    n = np.stack([nx, ny, nz], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    # Both pixels beside the step see their own fronto-parallel surface.
    np.testing.assert_allclose(n[:, 15], np.broadcast_to([0, 0, -1], (32, 3)), atol=1e-6)
    np.testing.assert_allclose(n[:, 16], np.broadcast_to([0, 0, -1], (32, 3)), atol=1e-6)


def test_shading_formulas():
    light = Lighting(direction=(0.0, 0.0, 2.0), ambient=0.6, diffuse=0.35, specular=0.05, color=(1.0, 0.5, 1.0))
    d = np.array([1.0, 0.0, -1.0], np.float32)
    n_z = np.array([1.0, 0.0, -1.0], np.float32)
    # Facing the light: ambient + diffuse + specular (r = n, r_z = 1); the light colour scales the lit part.
    np.testing.assert_allclose(tiny_shading(d, n_z, light)[0], [1.0, 0.8, 1.0], atol=1e-6)
    np.testing.assert_allclose(tiny_shading(d, n_z, light)[1], [0.6] * 3, atol=1e-6)
    # TinyRenderer's quirk: facing straight away from the light, r = l, so the specular term is full again.
    np.testing.assert_allclose(tiny_shading(d, n_z, light)[2], [0.65, 0.625, 0.65], atol=1e-6)
    # EGL: 0.5 + 0.5 i, i = 0.5 + 0.5 d, times 0.7 where d < 0.
    np.testing.assert_allclose(egl_shading(d), [1.0, 0.75, 0.5], atol=1e-6)
    np.testing.assert_allclose(egl_shading(np.float32(-0.5)), 0.5 + 0.5 * 0.7 * 0.25, atol=1e-6)
    np.testing.assert_allclose(unit_light(light), [0, 0, 1])


def test_renderers_agree_under_the_parity_contract_only():
    assert renderers_agree("tiny", None, "tiny", None)
    assert renderers_agree("egl", None, "egl", None)
    assert renderers_agree("tiny", RENDER_PARITY, "egl", RENDER_PARITY)
    # Old TinyRenderer records already had the reference look; old EGL records were raw plugin images.
    assert renderers_agree("tiny", None, "egl", RENDER_PARITY)
    assert not renderers_agree("tiny", None, "egl", None)
    assert not renderers_agree("tiny", RENDER_PARITY, "egl", "tiny-look/0")


def test_the_renderer_setting_accepts_auto_and_the_old_names():
    for name in ("auto", "tiny", "egl"):
        assert replace(SimnavConfig(), camera={"renderer": name}).camera.renderer == name
    assert SimnavConfig().camera.renderer == "tiny"  # the default and every saved config keep loading
    with pytest.raises(SimnavError):
        resolve_renderer("opengl")
    assert resolve_renderer("tiny") == "tiny"
    assert resolve_renderer("auto") in RENDERERS


# ---------------------------------------------------------------------------------------------------------------
# Against pybullet
# ---------------------------------------------------------------------------------------------------------------


def _white_sphere_shades(renderer: str, light: Lighting) -> tuple[np.ndarray, np.ndarray]:
    """(world normals, red channel 0..255) of every pixel of a white unit sphere, rendered by `renderer`."""
    client = connect(renderer)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            white = Path(tmp) / "white.png"
            cv2.imwrite(str(white), np.full((8, 8, 3), 255, np.uint8))
            texture = p.loadTexture(str(white), physicsClientId=client)
            obj = write_obj(Path(tmp) / "sphere.obj", sphere_mesh(1.0))
            visual = p.createVisualShape(p.GEOM_MESH, fileName=str(obj), rgbaColor=[1, 1, 1, 1],
                                         specularColor=[0, 0, 0], physicsClientId=client)
            # The renderers read the mesh file when the body is created.
            centre = np.array([4.0, 0.0, 0.0])
            body = p.createMultiBody(0, -1, visual, basePosition=list(centre), physicsClientId=client)
        p.changeVisualShape(body, -1, textureUniqueId=texture, physicsClientId=client)
        cam = CameraModel(96, 96, 120.0, 120.0, 47.5, 47.5, 0.12, 0.05, 20.0)
        T = _optical_looking_along_x((0.0, 0.0, 0.0))
        _, _, rgba, buf, seg = p.getCameraImage(
            96, 96, viewMatrix=view_matrix(T), projectionMatrix=projection_matrix(cam, renderer),
            renderer=renderer_flag(renderer), lightDirection=light.direction, lightColor=light.color,
            lightAmbientCoeff=light.ambient, lightDiffuseCoeff=light.diffuse, lightSpecularCoeff=light.specular,
            shadow=0, physicsClientId=client)
    finally:
        disconnect(client)
    z = depth_from_buffer(np.asarray(buf).reshape(96, 96), cam.near_m, cam.far_m)
    v, u = np.mgrid[0:96, 0:96]
    points_cam = np.stack([(u - cam.cx_px) / cam.fx_px * z, (v - cam.cy_px) / cam.fy_px * z, z], -1)
    normals = points_cam @ T[:3, :3].T + T[:3, 3] - centre
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    mask = np.asarray(seg).reshape(96, 96) == body
    # Leave out the silhouette, where a pixel may mix the sphere and the background.
    mask &= cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    return normals[mask], np.asarray(rgba, np.uint8).reshape(96, 96, 4)[mask][:, 0].astype(float)


@pytest.mark.parametrize("direction", [(0.4, -0.3, 1.0), (-1.0, 0.5, 0.3)])
def test_light_models_match_pybullet(egl_available, direction):
    light = Lighting(direction=direction, ambient=0.55, diffuse=0.4, specular=0.05)
    to_light = unit_light(light)
    n, shade = _white_sphere_shades("tiny", light)
    d, n_z = (n @ to_light).astype(np.float32), n[:, 2].astype(np.float32)
    # TinyRenderer: exact up to its truncation to 8 bits (the normals here are the sphere's, not its facets').
    assert np.abs(shade - np.floor(255 * tiny_shading(d, n_z, light)[:, 0])).mean() < 1.0
    n, shade = _white_sphere_shades("egl", light)
    d = (n @ to_light).astype(np.float32)
    assert np.abs(shade - 255 * egl_shading(d)).mean() < 2.0


def _left_images(world: str, renderer: str) -> tuple[StereoFrame, StereoFrame]:
    """(frame, raw frame) from the start pose of `world` at the small size, sensor model off.

    The raw frame skips the EGL reshading (the same as the frame for "tiny").
    """
    cfg = replace(SimnavConfig(), camera={**SMALL, "renderer": renderer})
    with open_scene(world, cfg) as scene:
        scene.rig.sensor = None
        frames = {}
        for match in (True, False):
            scene.rig.match_tiny_renderer = match and renderer == "egl"
            frames[match] = scene.render()
        return frames[True], frames[False]


@pytest.mark.parametrize("world", ["barn:1", "random:cluttered:0"])
def test_egl_images_match_tiny_within_the_parity_tolerance(egl_available, world):
    tiny, _ = _left_images(world, "tiny")
    egl, egl_raw = _left_images(world, "egl")
    background = tiny.segmentation < 0
    # The same scene: depth, segmentation and pixel positions agree (the projection compensates the half-pixel
    # sampling difference between the rasterisers).
    hit = ~background & (egl.segmentation >= 0)
    assert np.median(np.abs(tiny.depth_m - egl.depth_m)[hit]) < 1e-3
    assert (tiny.segmentation == egl.segmentation).mean() > 0.995
    mad = np.abs(tiny.left_rgb.astype(int) - egl.left_rgb.astype(int)).mean()
    raw_mad = np.abs(tiny.left_rgb.astype(int) - egl_raw.left_rgb.astype(int)).mean()
    assert mad <= RENDER_PARITY_TOLERANCE_GREY, f"{world}: mean |tiny - egl| {mad:.2f} grey levels"
    assert raw_mad > 2 * mad  # the reshading is what closes the gap
    assert (egl.left_rgb[background] == TINY_BACKGROUND_RGB).all()
    right_mad = np.abs(tiny.right_rgb.astype(int) - egl.right_rgb.astype(int)).mean()
    assert right_mad <= RENDER_PARITY_TOLERANCE_GREY, f"{world}: right eye {right_mad:.2f} grey levels"
    # Brightness and contrast agree, not only the pixel-wise error.
    assert abs(tiny.left_rgb.mean() - egl.left_rgb.mean()) < 2.0
    assert abs(tiny.left_rgb.std() - egl.left_rgb.std()) < 0.05 * tiny.left_rgb.std()


def test_egl_shading_matches_tiny_on_untextured_surfaces(egl_available):
    # With textures at strength 0 only the light model and geometry remain: within a grey level on average.
    cfg = replace(SimnavConfig(), camera={**SMALL, "renderer": "tiny"}, world={"texture_strength": 0.0})
    frames = {}
    for renderer in ("tiny", "egl"):
        with open_scene("barn:1", replace(cfg, camera={"renderer": renderer})) as scene:
            scene.rig.sensor = None
            frames[renderer] = scene.render()
    mad = np.abs(frames["tiny"].left_rgb.astype(int) - frames["egl"].left_rgb.astype(int)).mean()
    assert mad < 1.0


def test_auto_renderer_is_resolved_logged_and_recorded(caplog):
    auto_renderer.cache_clear()
    with caplog.at_level(logging.INFO, logger="simnav.sim.client"):
        picked = resolve_renderer("auto")
        resolve_renderer("auto")
    said = [r.getMessage() for r in caplog.records if "camera.renderer auto" in r.getMessage()]
    assert len(said) == 1 and f"using {picked}" in said[0]
    cfg = replace(SimnavConfig(), camera={**SMALL, "renderer": "auto"})
    with open_scene("barn:1", cfg) as scene:
        assert scene.config.camera.renderer == picked
        assert scene.rig.renderer == picked
    assert CameraConfig(renderer="auto").renderer == "auto"  # the setting itself stays as written
