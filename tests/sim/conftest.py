"""Shared fixtures of the simulator tests."""

import pybullet as p
import pytest

from simnav.sim.client import connect, disconnect

RATE_HZ = 240


@pytest.fixture()
def flat_ground():
    """A physics client at RATE_HZ with a friction-1 ground plane: yields (client, ground body id)."""
    c = connect(physics_rate_hz=RATE_HZ)
    ground = p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c), physicsClientId=c)
    p.changeDynamics(ground, -1, lateralFriction=1.0, physicsClientId=c)
    yield c, ground
    disconnect(c)
