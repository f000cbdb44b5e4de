"""View-frustum culling: the rig hides only bodies no eye can see, and the images stay bit-identical."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from simnav.config import CameraMountConfig, load_config, replace
from simnav.sim.client import connect, disconnect
from simnav.sim.scene import open_scene
from simnav.sim.stereo import StereoRig
from simnav.types import CameraModel, Lighting, Pose2D

# A free-flying rig: the left optical frame is the pose passed to render_world.
FREE = CameraMountConfig(x_m=0.0, y_m=0.0, z_m=1.0, pitch_rad=0.0)
CAMERA = CameraModel(96, 64, 60.0, 60.0, 47.5, 31.5, 0.12, 0.05, 20.0)
# Camera at the origin looking along world +x (image right = world -y, image down = world -z).
WORLD_T_CAM = np.array([[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.5], [0.0, 0.0, 0.0, 1.0]])


def frames_equal(a, b) -> bool:
    return all(np.array_equal(x, y) for x, y in ((a.left_rgb, b.left_rgb), (a.right_rgb, b.right_rgb),
                                                 (a.depth_m, b.depth_m), (a.segmentation, b.segmentation)))


def solid_box(client: int, centre: tuple[float, float, float], rgba: tuple[float, ...],
              collision: bool = True) -> int:
    half = (0.3, 0.3, 0.3)
    visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=client)
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client) if collision else -1
    return p.createMultiBody(0, shape, visual, basePosition=centre, physicsClientId=client)


@pytest.fixture()
def client():
    c = connect()
    yield c
    disconnect(c)


def test_culling_hides_only_unseen_bodies_and_restores_them(client: int) -> None:
    in_view = solid_box(client, (3.0, 0.0, 0.5), (0.8, 0.2, 0.2, 1.0))
    # Just inside the right eye's view at the image's left edge: the right eye sits 0.12 m to the left eye's
    # right, so this box is in the pair's view only through the union of both frustums.
    edge = solid_box(client, (3.0, 2.9, 0.5), (0.2, 0.8, 0.2, 1.0))
    behind = solid_box(client, (-3.0, 0.0, 0.5), (0.2, 0.2, 0.8, 1.0))
    beside = solid_box(client, (0.0, 6.0, 0.5), (0.5, 0.5, 0.5, 1.0))
    # No collision shape, so no AABB to bound it: never hidden, even behind the camera.
    visual_only = solid_box(client, (-4.0, 1.0, 0.5), (0.9, 0.9, 0.1, 1.0), collision=False)
    bodies = [in_view, edge, behind, beside, visual_only]
    rig = StereoRig(client, CAMERA, FREE, static_bodies=bodies)
    assert rig.culler is not None
    eyes = [WORLD_T_CAM, WORLD_T_CAM @ rig.left_T_right]
    hidden = dict(zip(bodies, rig.culler.outside(eyes), strict=True))
    assert hidden == {in_view: False, edge: False, behind: True, beside: True, visual_only: False}
    before = {b: p.getVisualShapeData(b, physicsClientId=client)[0][7] for b in bodies}

    culled = rig.render_world(WORLD_T_CAM)
    assert {b: p.getVisualShapeData(b, physicsClientId=client)[0][7] for b in bodies} == before
    rig.culler = None
    full = rig.render_world(WORLD_T_CAM)
    assert frames_equal(culled, full)
    assert (full.segmentation == in_view).any()


def test_shadows_turn_culling_off(client: int) -> None:
    behind = solid_box(client, (-3.0, 0.0, 0.5), (0.2, 0.2, 0.8, 1.0))
    rig = StereoRig(client, CAMERA, FREE, static_bodies=[behind], lighting=Lighting(shadows=True))
    with rig.culled([WORLD_T_CAM]) as hidden:
        assert hidden is None
        assert p.getVisualShapeData(behind, physicsClientId=client)[0][7][3] == 1.0


def test_barn_world_renders_identically_with_culling() -> None:
    cfg = replace(load_config(), camera={"width_px": 112, "height_px": 64, "fx_px": 47.0, "fy_px": 47.0})
    with open_scene("barn:1", cfg) as scene:
        scene.rig.sensor = None  # its noise draws would differ between the two renders
        assert scene.rig.culler is not None
        rng = np.random.default_rng(3)
        xmin, ymin, xmax, ymax = scene.world.spec.bounds_xy
        for _ in range(3):
            pose = Pose2D(rng.uniform(xmin, xmax), rng.uniform(ymin, ymax), rng.uniform(-np.pi, np.pi))
            world_T_robot = pose.matrix()
            world_T_cam = world_T_robot @ scene.rig.robot_T_cam
            n_hidden = int(scene.rig.culler.outside([world_T_cam, world_T_cam @ scene.rig.left_T_right]).sum())
            assert n_hidden > 0
            culled = scene.rig.render(world_T_robot)
            culler, scene.rig.culler = scene.rig.culler, None
            full = scene.rig.render(world_T_robot)
            scene.rig.culler = culler
            assert frames_equal(culled, full)
