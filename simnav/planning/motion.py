"""The motions the DWA planner and its recovery share: command limits, turning in place, aiming along the path.

Frames and units: poses are (x_m, y_m, yaw_rad) in the world (odometry) frame; commands are robot-frame twists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simnav.config import DwaConfig, RobotConfig
from simnav.mapping.costmap import Costmap
from simnav.types import Twist

# An in-place turn is checked for collisions every 0.05 rad of its sweep: a corner of the padded footprint
# (about 0.37 m from the centre) moves under 2 cm per step, less than half a cell of the 5 cm local map.
TURN_CHECK_STEP_RAD = 0.05


def wrap_angle(angle: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped to [-pi, pi) (rad)."""
    return (np.asarray(angle) + math.pi) % (2 * math.pi) - math.pi


def window_1d(current: float, step: float, lo_limit: float, hi_limit: float) -> tuple[float, float]:
    """[current - step, current + step] intersected with [lo_limit, hi_limit].

    When the two do not overlap (the measured velocity is outside the limits and cannot get back in one period),
    the window collapses onto the reachable value nearest the limits when that is below them, and onto the limit
    when above: the velocity limits win over the acceleration limit.
    """
    lo, hi = max(current - step, lo_limit), min(current + step, hi_limit)
    if lo <= hi:
        return lo, hi
    nearest = current + step if current + step < lo_limit else hi_limit
    return nearest, nearest


@dataclass(frozen=True)
class DriveLimits:
    """What a command may ask of the robot: the planner's speed limits and the robot's accelerations.

    Attributes:
        max_v_mps: fastest forward speed the planner drives (m/s).
        escape_v_mps: the backing-up speed, the most negative speed it commands (m/s, < 0).
        max_w_radps: fastest yaw rate (rad/s).
        min_in_place_w_radps: slowest in-place rotation worth commanding (rad/s).
        acc_mps2: the robot's linear acceleration limit (m/s^2).
        alpha_radps2: the robot's angular acceleration limit (rad/s^2).
        brake_acc_mps2: the deceleration the braking tests assume (m/s^2).
    """

    max_v_mps: float
    escape_v_mps: float
    max_w_radps: float
    min_in_place_w_radps: float
    acc_mps2: float
    alpha_radps2: float
    brake_acc_mps2: float

    @classmethod
    def of(cls, dwa: DwaConfig, robot: RobotConfig) -> DriveLimits:
        """The planner's speed limits with the robot's acceleration limits (and `dwa.brake_acc_mps2` if set)."""
        brake = robot.max_acc_mps2 if dwa.brake_acc_mps2 is None else dwa.brake_acc_mps2
        return cls(dwa.max_v_mps, dwa.escape_v_mps, dwa.max_w_radps, dwa.min_in_place_w_radps, robot.max_acc_mps2,
                   robot.max_alpha_radps2, brake)

    def toward(self, twist: Twist, v: float, w: float, dt_s: float) -> Twist:
        """Command (v, w) limited to the acceleration and velocity limits from the measured `twist` over `dt_s`.

        From a measured twist beyond the velocity limits that one period cannot bring back inside, the velocity
        limit wins: a command never leaves [escape_v_mps, max_v_mps] x [-max_w_radps, max_w_radps].
        """
        v_lo, v_hi = window_1d(twist.v_mps, self.acc_mps2 * dt_s, self.escape_v_mps, self.max_v_mps)
        w_lo, w_hi = window_1d(twist.w_radps, self.alpha_radps2 * dt_s, -self.max_w_radps, self.max_w_radps)
        v = min(max(min(max(v, v_lo), v_hi), self.escape_v_mps), self.max_v_mps)
        w = min(max(min(max(w, w_lo), w_hi), -self.max_w_radps), self.max_w_radps)
        return Twist(float(v), float(w))


def target_heading(p0: np.ndarray, waypoints: np.ndarray, goal: np.ndarray, distance_m: float) -> float:
    """Bearing (rad, world) from the robot to the first path point at least `distance_m` away (the goal if none).

    Args:
        p0: (3,) robot pose.
        waypoints: (M, 2) path points ahead of the robot (m, world).
        goal: (2,) goal position (m, world).
        distance_m: how far ahead the aim point must be (m).
    """
    d = np.hypot(*(waypoints - p0[:2]).T)
    ahead = np.flatnonzero(d >= distance_m)
    target = waypoints[ahead[0]] if len(ahead) else goal
    return float(math.atan2(target[1] - p0[1], target[0] - p0[0]))


def turn_in_place(p0: np.ndarray, twist: Twist, err: float, costmap: Costmap, limits: DriveLimits,
                  unknown_cost: int, dt_s: float) -> tuple[Twist | None, np.ndarray]:
    """Turn by `err` (rad) the short way round, or the long way if that is blocked.

    Args:
        p0: (3,) robot pose.
        twist: measured velocity.
        err: heading change wanted (rad), in [-pi, pi).
        costmap: the local costmap the sweep is checked on.
        limits: command limits.
        unknown_cost: the cost unknown cells count as.
        dt_s: control period (s).

    Returns:
        (the command, (K, 3) poses of the checked sweep), or (None, (1, 3) the pose) when both ways are blocked.
    """
    for sweep in (err, err - math.copysign(2 * math.pi, err)):
        # Rotations the whole remaining sweep would hit are no use; test the sweep in small steps.
        n = max(2, math.ceil(abs(sweep) / TURN_CHECK_STEP_RAD))
        poses = np.repeat(p0[None, :], n + 1, axis=0)
        poses[:, 2] = p0[2] + np.linspace(0.0, sweep, n + 1)
        collides = costmap.footprint_check(poses, unknown_cost)[1]
        if collides[0] or not collides[1:].any():
            # Slow down so the rotation can stop at the target heading at the angular deceleration limit.
            speed = min(limits.max_w_radps, math.sqrt(2.0 * limits.alpha_radps2 * abs(sweep)))
            speed = max(speed, limits.min_in_place_w_radps)
            return limits.toward(twist, 0.0, math.copysign(speed, sweep), dt_s), poses
    return None, p0[None, :]
