"""Collision events: one per contact start with a non-ground body; none in free space; pose-overlap checks."""

from __future__ import annotations

import pybullet as p
import pytest

from simnav.config import RobotConfig
from simnav.sim.contacts import CollisionMonitor, bodies_touching
from simnav.sim.robot import JackalRobot
from simnav.types import Pose2D, Twist

RATE_HZ = 240


@pytest.fixture()
def world(flat_ground):
    c, ground = flat_ground
    box = p.createMultiBody(0, p.createCollisionShape(p.GEOM_BOX, halfExtents=(0.25, 0.5, 0.4), physicsClientId=c),
                            basePosition=(2.0, 0.0, 0.4), physicsClientId=c)
    return c, ground, box


def run(robot: JackalRobot, monitor: CollisionMonitor, client: int, twist: Twist, seconds: float,
        t0: float = 0.0) -> list:
    robot.set_command(twist)
    events = []
    for k in range(round(seconds * RATE_HZ)):
        robot.apply_control()
        p.stepSimulation(physicsClientId=client)
        events += monitor.update(t0 + (k + 1) / RATE_HZ)
    return events


def test_driving_into_a_box_is_one_collision(world):
    client, ground, box = world
    robot = JackalRobot(client, RobotConfig(), RATE_HZ, Pose2D(0.0, 0.0))
    monitor = CollisionMonitor(client, robot.body_id, [ground], {box: "crate", ground: "ground"})
    # The box's near face is at x = 1.75; the front tyres (x = +0.229) reach it after 1.52 m at 1 m/s.
    events = run(robot, monitor, client, Twist(1.0, 0.0), 3.0)
    assert len(events) == 1
    (event,) = events
    assert event.body_id == box and event.body_name == "crate"
    assert 1.4 < event.time_s < 2.2
    assert monitor.in_contact and monitor.contact_bodies == frozenset({box})
    # Backing away ends the contact; driving in again (after more than release_s) is a second event.
    events = run(robot, monitor, client, Twist(-1.0, 0.0), 1.0, t0=3.0)
    assert events == [] and not monitor.in_contact
    events = run(robot, monitor, client, Twist(1.0, 0.0), 2.0, t0=4.0)
    assert [e.body_id for e in events] == [box] and events[0].time_s > 4.0


def test_every_recontact_counts_without_release_time(world):
    client, ground, box = world
    robot = JackalRobot(client, RobotConfig(), RATE_HZ, Pose2D(0.0, 0.0))
    monitor = CollisionMonitor(client, robot.body_id, [ground], {box: "crate"}, release_s=0.0)
    events = run(robot, monitor, client, Twist(1.0, 0.0), 3.0)
    # Pushing into the box bounces: contact breaks and forms again, and each start is its own event.
    assert len(events) >= 1 and {e.body_id for e in events} == {box}
    times = [e.time_s for e in events]
    assert times == sorted(times) and 1.4 < times[0] < 2.2


def test_free_space_has_no_collision(world):
    client, ground, box = world
    robot = JackalRobot(client, RobotConfig(), RATE_HZ, Pose2D(0.0, 0.0, 3.14159))   # facing away from the box
    monitor = CollisionMonitor(client, robot.body_id, [ground], {box: "crate"})
    events = run(robot, monitor, client, Twist(1.0, 0.8), 3.0)
    assert events == [] and not monitor.in_contact


def test_ground_contact_is_not_a_collision_unless_watched(world):
    client, ground, box = world
    robot = JackalRobot(client, RobotConfig(), RATE_HZ, Pose2D(0.0, 0.0))
    monitor = CollisionMonitor(client, robot.body_id, [], {})
    events = run(robot, monitor, client, Twist(), 0.1)
    assert [e.body_id for e in events] == [ground] and events[0].body_name == f"body{ground}"


def test_bodies_touching_detects_overlap_without_stepping(world):
    client, ground, box = world
    robot = JackalRobot(client, RobotConfig(), RATE_HZ, Pose2D(0.0, 0.0))
    assert bodies_touching(client, robot.body_id, [ground]) == []
    assert bodies_touching(client, robot.body_id, []) == [ground]
    robot.reset(Pose2D(1.9, 0.0, 0.5))                          # inside the box
    assert bodies_touching(client, robot.body_id, [ground]) == [box]
    robot.reset(Pose2D(1.4, 0.0))                               # front tyres at 1.629: 0.12 m short of the box
    assert bodies_touching(client, robot.body_id, [ground]) == []
    assert bodies_touching(client, robot.body_id, [ground], margin_m=0.2) == [box]
    assert p.getBasePositionAndOrientation(robot.body_id, physicsClientId=client)[0][0] == pytest.approx(1.412)
