"""Collision detection: contact points between the robot and anything but the ground.

A collision event is the *start* of contact with a body: a robot that scrapes along a wall for a second makes one
event, not 240. Contact is judged per body, from the contact manifold pybullet keeps after each physics step. A robot
that keeps driving into an obstacle bounces: contact breaks for a few steps and forms again. Such a break shorter
than `release_s` continues the same contact instead of starting a new event.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping

import pybullet as p

from simnav.types import CollisionEvent

log = logging.getLogger(__name__)

# getContactPoints / getClosestPoints tuple layout: index of bodyUniqueIdB and of contactDistance.
_BODY_B = 2
_DISTANCE = 8


class CollisionMonitor:
    """Turns the robot's contact points into collision events, one per contact start per body.

    Attributes:
        in_contact: whether the robot touched any non-ignored body at the last `update`.
        contact_bodies: ids of the bodies touched at the last `update`.
    """

    def __init__(self, client: int, robot_id: int, ignore_ids: Iterable[int], body_names: Mapping[int, str],
                 contact_distance_m: float = 1e-3, release_s: float = 0.5) -> None:
        """Watch `robot_id` in `client`.

        Args:
            client: pybullet client id.
            robot_id: the robot's body id.
            ignore_ids: bodies whose contact is not a collision (the ground, the floor tiles).
            body_names: name of each body for the events; unnamed bodies are called "body<id>".
            contact_distance_m: manifold points farther apart than this (m) do not count as touching; pybullet
                keeps points a little beyond zero distance, which would otherwise report near misses.
            release_s: a body must be out of contact for longer than this (s) before touching it again counts as
                a new collision; 0 makes every re-contact an event.
        """
        self._client = client
        self._robot_id = robot_id
        self._ignore = frozenset(int(i) for i in ignore_ids)
        self._names = dict(body_names)
        self._contact_distance_m = contact_distance_m
        self._release_s = release_s
        self._last_seen_s: dict[int, float] = {}
        self.contact_bodies: frozenset[int] = frozenset()

    @property
    def in_contact(self) -> bool:
        """Whether the robot touched any non-ignored body at the last `update`."""
        return bool(self.contact_bodies)

    def current_contacts(self) -> frozenset[int]:
        """Bodies (not ignored) in contact with the robot after the last physics step."""
        points = p.getContactPoints(bodyA=self._robot_id, physicsClientId=self._client)
        return frozenset(pt[_BODY_B] for pt in points
                         if pt[_BODY_B] not in self._ignore and pt[_BODY_B] != self._robot_id
                         and pt[_DISTANCE] <= self._contact_distance_m)

    def update(self, time_s: float) -> list[CollisionEvent]:
        """Call after each physics step; returns one event for each body whose contact began since the last call.

        Args:
            time_s: simulated time of the step just taken (s).

        Returns:
            The new collision events, sorted by body id (empty when nothing new touched the robot).
        """
        now = self.current_contacts()
        started = sorted(b for b in now
                         if b not in self.contact_bodies
                         and (b not in self._last_seen_s or time_s - self._last_seen_s[b] > self._release_s))
        for b in now:
            self._last_seen_s[b] = float(time_s)
        self.contact_bodies = now
        events = [CollisionEvent(float(time_s), b, self._names.get(b, f"body{b}")) for b in started]
        for e in events:
            log.debug("collision at t=%.3f s with %s (id %d)", e.time_s, e.body_name, e.body_id)
        return events

    def reset(self) -> None:
        """Forget the current contacts (after teleporting the robot), so the next contact is a new event."""
        self.contact_bodies = frozenset()
        self._last_seen_s.clear()


def bodies_touching(client: int, robot_id: int, ignore_ids: Iterable[int], margin_m: float = 0.0) -> list[int]:
    """Bodies whose geometry lies within `margin_m` of the robot's, without stepping the simulation.

    Use it to check a pose after `JackalRobot.reset`: a non-empty result means the robot stands inside (or,
    with a margin, too close to) an obstacle.

    Args:
        client: pybullet client id.
        robot_id: the robot's body id.
        ignore_ids: bodies not to check (the ground).
        margin_m: clearance that still counts as touching (m); 0 means overlapping or touching.

    Returns:
        Sorted ids of the touching bodies.
    """
    ignore = frozenset(int(i) for i in ignore_ids) | {robot_id}
    # Broadphase first: only bodies whose bounding boxes overlap the robot's (grown by the margin) can touch it,
    # which keeps the check cheap in worlds with hundreds of obstacles.
    # performCollisionDetection refreshes the broadphase after resetBasePositionAndOrientation (no stepping).
    p.performCollisionDetection(physicsClientId=client)
    boxes = [p.getAABB(robot_id, link, physicsClientId=client)
             for link in range(-1, p.getNumJoints(robot_id, physicsClientId=client))]
    lo = [min(b[0][k] for b in boxes) - margin_m for k in range(3)]
    hi = [max(b[1][k] for b in boxes) + margin_m for k in range(3)]
    overlapping = p.getOverlappingObjects(lo, hi, physicsClientId=client) or ()
    touching = []
    for body in sorted({int(o[0]) for o in overlapping} - ignore):
        points = p.getClosestPoints(robot_id, body, distance=margin_m, physicsClientId=client)
        if any(pt[_DISTANCE] <= margin_m for pt in points):
            touching.append(body)
    return sorted(touching)
