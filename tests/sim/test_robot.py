"""The Jackal-like robot: URDF dimensions and mass, (v, w) tracking within the limits, camera mount clearance."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from simnav.config import CameraConfig, CameraMountConfig, RobotConfig
from simnav.sim.robot import JACKAL, JACKAL_URDF, JackalRobot, jackal_urdf
from simnav.sim.stereo import StereoRig
from simnav.types import Pose2D, Twist

RATE_HZ = 240


@pytest.fixture()
def client(flat_ground):
    return flat_ground[0]


def drive(robot: JackalRobot, client: int, twist: Twist, seconds: float) -> list[Twist]:
    """Command `twist` and step; returns the measured twist after every physics step."""
    robot.set_command(twist)
    out = []
    for _ in range(round(seconds * RATE_HZ)):
        robot.apply_control()
        p.stepSimulation(physicsClientId=client)
        out.append(robot.odometry(0.0).twist)
    return out


def test_shipped_urdf_matches_generator():
    assert JACKAL_URDF.read_text() == jackal_urdf(), "run `python -m simnav.sim.robot` to regenerate the URDF"


def test_urdf_dimensions_and_mass(client):
    robot = JackalRobot(client, RobotConfig(), RATE_HZ, Pose2D(0.0, 0.0))
    body = robot.body_id
    masses = [p.getDynamicsInfo(body, link, physicsClientId=client)[0] for link in range(-1, 4)]
    assert masses[0] == pytest.approx(16.523)
    assert masses[1:] == pytest.approx([0.477] * 4)
    assert sum(masses) == pytest.approx(18.431, abs=1e-3)
    assert p.getDynamicsInfo(body, -1, physicsClientId=client)[2] == pytest.approx((0.3136, 0.3922, 0.4485))

    chassis = p.getCollisionShapeData(body, -1, physicsClientId=client)
    assert len(chassis) == 1 and chassis[0][2] == p.GEOM_BOX
    assert chassis[0][3] == pytest.approx((0.42, 0.31, 0.184))
    for link in range(4):
        (wheel,) = p.getCollisionShapeData(body, link, physicsClientId=client)
        assert wheel[2] == p.GEOM_CYLINDER
        assert wheel[3][:2] == pytest.approx((0.04, 0.098))      # (length, radius)

    # Wheel centres: wheelbase 0.262, track 0.376, axle height = radius above the ground.
    centres = np.array([p.getLinkState(body, j, physicsClientId=client)[4] for j in robot.wheel_joint_ids])
    assert sorted(np.unique(np.round(centres[:, 0], 4))) == pytest.approx([-0.131, 0.131])
    assert sorted(np.unique(np.round(centres[:, 1], 4))) == pytest.approx([-0.188, 0.188])
    assert centres[:, 2] == pytest.approx([0.098] * 4, abs=1e-6)

    # Visual outer size (fenders) about 0.51 x 0.43 m; the chassis box sits 0.0635 m above the ground.
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for shape in p.getVisualShapeData(body, physicsClientId=client):
        if shape[1] == -1 and shape[2] == p.GEOM_BOX:
            centre, half = np.array(shape[5]), np.array(shape[3]) / 2
            lo, hi = np.minimum(lo, centre - half), np.maximum(hi, centre + half)
    size = hi - lo
    assert size[0] == pytest.approx(0.511, abs=0.005) and size[1] == pytest.approx(0.430, abs=0.005)
    # pybullet's AABBs include a collision margin of about 1 mm.
    aabb_lo, aabb_hi = p.getAABB(body, -1, physicsClientId=client)
    assert aabb_lo[2] == pytest.approx(JACKAL.base_height_m, abs=2e-3)
    assert aabb_hi[2] - aabb_lo[2] == pytest.approx(0.184, abs=3e-3)


def test_pose_round_trip_and_wheels_on_ground(client):
    pose = Pose2D(1.5, -2.0, 2.5)
    robot = JackalRobot(client, RobotConfig(), RATE_HZ, pose)
    T = robot.world_T_robot()
    np.testing.assert_allclose(T, pose.matrix(), atol=1e-9)
    for _ in range(RATE_HZ // 2):
        robot.apply_control()
        p.stepSimulation(physicsClientId=client)
    odo = robot.odometry(0.5)
    # Settling on the ground moves the robot by at most a millimetre: the wheels started on the ground.
    assert odo.pose.x_m == pytest.approx(1.5, abs=2e-3) and odo.pose.y_m == pytest.approx(-2.0, abs=2e-3)
    assert odo.pose.yaw_rad == pytest.approx(2.5, abs=2e-3)
    assert abs(robot.world_T_robot()[2, 3]) < 2e-3
    assert odo.time_s == 0.5


def test_linear_speed_reached_within_acceleration_limit(client):
    cfg = RobotConfig(max_acc_mps2=2.0)
    robot = JackalRobot(client, cfg, RATE_HZ, Pose2D(0.0, 0.0))
    v = np.array([t.v_mps for t in drive(robot, client, Twist(1.0, 0.0), 1.5)])
    t = np.arange(1, len(v) + 1) / RATE_HZ
    # Never faster than the ramp allows (small slack for the one-step lag of the motors and contact bounce).
    assert np.all(v <= cfg.max_acc_mps2 * t + 0.03)
    # Reaches the commanded speed: 1.0 m/s at 2 m/s^2 takes 0.5 s.
    assert np.all(np.abs(v[t >= 0.7] - 1.0) < 0.05)
    assert v[round(0.25 * RATE_HZ)] == pytest.approx(0.5, abs=0.08)


def test_velocity_command_clipped_to_limits(client):
    cfg = RobotConfig(max_v_mps=1.0, max_w_radps=1.5)
    robot = JackalRobot(client, cfg, RATE_HZ, Pose2D(0.0, 0.0))
    robot.set_command(Twist(5.0, -9.0))
    assert robot.command == Twist(1.0, -1.5)
    v = [t.v_mps for t in drive(robot, client, Twist(5.0, 0.0), 1.0)]
    assert max(v) < 1.05 and v[-1] == pytest.approx(1.0, abs=0.05)


@pytest.mark.parametrize("yaw0", [0.0, 0.7])
def test_turn_in_place_reaches_yaw_rate(client, yaw0):
    cfg = RobotConfig(max_alpha_radps2=10.0)
    robot = JackalRobot(client, cfg, RATE_HZ, Pose2D(0.0, 0.0, yaw0))
    twists = drive(robot, client, Twist(0.0, 1.5), 3.0)
    w = np.array([t.w_radps for t in twists])
    t = np.arange(1, len(w) + 1) / RATE_HZ
    assert np.all(w <= cfg.max_alpha_radps2 * t + 0.1)
    settled = w[t >= 0.5]
    assert settled.mean() == pytest.approx(1.5, rel=0.08)
    assert np.all(np.abs(settled - 1.5) < 0.35)
    odo = robot.odometry(3.0)
    # Turning in place: the centre stays within a small orbit (the centre of mass sits 12 mm ahead of it, so the
    # front wheels carry more load and the rotation centre wanders by about a decimetre, as a real skid-steer does).
    assert math.hypot(odo.pose.x_m, odo.pose.y_m) < 0.2
    assert abs(np.mean([tw.v_mps for tw in twists])) < 0.05


def test_arc_follows_unicycle_model(client):
    robot = JackalRobot(client, RobotConfig(), RATE_HZ, Pose2D(0.0, 0.0))
    twists = drive(robot, client, Twist(0.8, 0.8), 2.0)
    tail = twists[RATE_HZ // 2:]
    assert np.mean([tw.v_mps for tw in tail]) == pytest.approx(0.8, rel=0.05)
    assert np.mean([tw.w_radps for tw in tail]) == pytest.approx(0.8, rel=0.08)


def test_reset_stops_the_robot(client):
    robot = JackalRobot(client, RobotConfig(), RATE_HZ, Pose2D(0.0, 0.0))
    drive(robot, client, Twist(1.0, 1.0), 0.5)
    robot.reset(Pose2D(3.0, 1.0, -1.0))
    assert robot.setpoint == Twist() and robot.command == Twist()
    odo = robot.odometry(0.0)
    assert (odo.pose.x_m, odo.pose.y_m, odo.pose.yaw_rad) == pytest.approx((3.0, 1.0, -1.0), abs=1e-9)
    assert abs(odo.twist.v_mps) < 1e-9 and abs(odo.twist.w_radps) < 1e-9


def _link_boxes(client: int, body: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """World AABBs of every collision shape (pybullet) and every visual shape (from its box/cylinder size)."""
    boxes = [tuple(np.array(b) for b in p.getAABB(body, link, physicsClientId=client))
             for link in range(-1, p.getNumJoints(body, physicsClientId=client))]
    base_pos, base_orn = p.getBasePositionAndOrientation(body, physicsClientId=client)
    for shape in p.getVisualShapeData(body, physicsClientId=client):
        link, geom, dims, pos, orn = shape[1], shape[2], shape[3], shape[5], shape[6]
        if link == -1:
            # Base visual frames are relative to the URDF link frame; pybullet's base pose is the inertial frame.
            info = p.getDynamicsInfo(body, -1, physicsClientId=client)
            inv_pos, inv_orn = p.invertTransform(info[3], info[4])
            frame = p.multiplyTransforms(base_pos, base_orn, inv_pos, inv_orn)
        else:
            state = p.getLinkState(body, link, physicsClientId=client)
            frame = (state[4], state[5])
        if geom == p.GEOM_BOX:
            half = np.array(dims) / 2
        elif geom == p.GEOM_CYLINDER:
            half = np.array([dims[1], dims[1], dims[0] / 2])
        else:
            raise AssertionError(f"unexpected visual geometry {geom}")
        world_pos, world_orn = p.multiplyTransforms(frame[0], frame[1], pos, orn)
        R = np.array(p.getMatrixFromQuaternion(world_orn)).reshape(3, 3)
        extent = np.abs(R) @ half
        boxes.append((np.array(world_pos) - extent, np.array(world_pos) + extent))
    return boxes


def test_camera_eyes_outside_every_link(client):
    robot = JackalRobot(client, RobotConfig(), RATE_HZ, Pose2D(0.0, 0.0))
    camera = CameraConfig().model()
    rig = StereoRig(client, camera, CameraMountConfig())
    eyes = rig.eye_positions()
    boxes = _link_boxes(client, robot.body_id)
    assert len(boxes) == 5 + 6 + 8          # 5 collision AABBs, 6 chassis visuals, 2 visuals per wheel
    for eye in eyes:
        for lo, hi in boxes:
            inside = np.all(eye >= lo - 0.01) and np.all(eye <= hi + 0.01)
            assert not inside, f"eye {eye} within 1 cm of a link box {lo}..{hi}"
    # The default eye height and reach: 0.30 m above the ground, 0.20 m ahead of the chassis centre.
    assert eyes[:, 2] == pytest.approx([0.30, 0.30]) and eyes[:, 0] == pytest.approx([0.20, 0.20])
    assert eyes[0, 1] - eyes[1, 1] == pytest.approx(camera.baseline_m)


@pytest.mark.parametrize("pitch_rad", [0.0, 0.3])
def test_camera_does_not_see_the_robot(client, pitch_rad):
    robot = JackalRobot(client, RobotConfig(), RATE_HZ, Pose2D(0.5, -0.2, 0.4))
    camera = CameraConfig(width_px=112, height_px=64, fx_px=47.0, fy_px=47.0).model()
    rig = StereoRig(client, camera, CameraMountConfig(pitch_rad=pitch_rad))
    frame = rig.render(robot.world_T_robot())
    assert not np.any(frame.segmentation == robot.body_id)
    # The ground is in view below the horizon (it is the only other body).
    assert np.any(frame.segmentation[-1] >= 0)
