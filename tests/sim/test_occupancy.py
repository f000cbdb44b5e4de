"""Ground-truth occupancy from a real render: axes, bounds and the two kinds agree."""

import numpy as np
import pybullet as p
import pytest

from simnav.config import CameraMountConfig
from simnav.sim.client import connect, disconnect
from simnav.sim.occupancy import geometry_occupancy, visible_occupancy
from simnav.sim.stereo import StereoRig
from simnav.types import CameraModel, Pose2D
from simnav.voxels import VoxelGridSpec

# Asymmetric principal point, fx != fy and a non-square image: a mix-up of axes or of u/v shows up here.
CAMERA = CameraModel(width_px=160, height_px=96, fx_px=70.0, fy_px=64.0, cx_px=70.0, cy_px=52.0,
                     baseline_m=0.12, near_m=0.05, far_m=12.0)
SPEC = VoxelGridSpec(n_voxels=32, voxel_size_m=0.2, x_min_m=-3.2, y_min_m=-3.0, z_min_m=0.0)
MOUNT = CameraMountConfig(x_m=0.0, y_m=0.0, z_m=1.0, pitch_rad=0.0)


class Box:
    """Analytic solid: an axis-aligned box in the world frame."""

    def __init__(self, centre, half):
        self.centre, self.half = np.asarray(centre), np.asarray(half)

    def contains(self, points_world):
        return np.all(np.abs(points_world - self.centre) <= self.half, axis=1)


@pytest.fixture
def client():
    cid = connect("tiny")
    yield cid
    disconnect(cid)


def _place_box(client, centre, half):
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.8, 0.3, 0.2, 1], physicsClientId=client)
    return p.createMultiBody(0, col, vis, basePosition=centre, physicsClientId=client)


def test_obstacle_to_the_right_lands_at_plus_x(client):
    # Robot at the origin facing world +x; world -y is the robot's right, i.e. camera +x.
    centre, half = [3.0, -1.2, 1.0], [0.3, 0.3, 0.3]
    _place_box(client, centre, half)
    rig = StereoRig(client, CAMERA, MOUNT)
    frame = rig.render(Pose2D(0.0, 0.0, 0.0).matrix())
    visible = visible_occupancy(frame, SPEC)
    occupied = np.argwhere(visible.binary(4))
    assert len(occupied) > 5
    points = SPEC.indices_to_points(occupied)
    # Camera frame: x right = 1.2 m, y down = 0 (box centre at camera height), z forward = 3.0 - 0.3 (near face).
    assert np.all(points[:, 0] > 0.5) and np.all(points[:, 0] < 1.8)
    assert np.all(np.abs(points[:, 1]) < 0.6)
    assert np.all(points[:, 2] > 2.4) and np.all(points[:, 2] < 3.5)

    geometry = geometry_occupancy(Box(centre, half), frame.world_T_cam, SPEC)
    seen = visible.binary(4)
    solid = geometry.binary(4)
    # What the eye sees lies on the obstacle: nearly every visible voxel is a geometry voxel.
    assert (seen & solid).sum() >= 0.9 * seen.sum()
    # The geometry also holds the hidden back of the box.
    assert solid.sum() > seen.sum()
    # Geometry voxels sit where the box is: x in [0.9, 1.5], z in [2.7, 3.3] (camera frame).
    geo_points = SPEC.indices_to_points(np.argwhere(solid))
    assert geo_points[:, 0].min() > 0.6 and geo_points[:, 0].max() < 1.8
    assert geo_points[:, 2].min() > 2.4 and geo_points[:, 2].max() < 3.6


def test_obstacle_above_lands_at_small_y(client):
    # Camera y points down, so something above the camera has negative y: low grid index.
    _place_box(client, [3.0, 0.0, 2.2], [0.3, 0.3, 0.3])
    rig = StereoRig(client, CAMERA, MOUNT)
    frame = rig.render(Pose2D(0.0, 0.0, 0.0).matrix())
    points = SPEC.indices_to_points(np.argwhere(visible_occupancy(frame, SPEC).binary(4)))
    assert len(points) > 0
    assert np.all(points[:, 1] < -0.7)


def test_pyramid_levels_are_consistent(client):
    _place_box(client, [2.5, 0.5, 1.0], [0.4, 0.4, 0.4])
    frame = StereoRig(client, CAMERA, MOUNT).render(Pose2D(0.0, 0.0, 0.0).matrix())
    pyramid = visible_occupancy(frame, SPEC)
    for level in (1, 2, 3):
        g = pyramid.binary(level).shape[0]
        finer = pyramid.binary(level + 1)
        pooled = finer.reshape(g, 2, g, 2, g, 2).any(axis=(1, 3, 5))
        np.testing.assert_array_equal(pyramid.binary(level), pooled)
