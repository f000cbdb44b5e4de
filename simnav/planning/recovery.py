"""The DWA planner's recovery behaviour, like move_base's: a stuck timer, then rotate in place, then back up.

A recovery starts when the planner finds no admissible rollout, when standing still is the best it can do, or when
the robot has not moved `progress_dist_m` for `stuck_timeout_s`. It rotates in place toward the path (until
aligned, after `recovery_rotate_max_s`, or when blocked both ways), then backs up straight at `escape_v_mps` for
`recovery_backup_dist_m` (unless that is blocked too), then hands back to the planner.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from simnav.config import DwaConfig
from simnav.mapping.costmap import Costmap
from simnav.planning.motion import DriveLimits, target_heading, turn_in_place, wrap_angle
from simnav.types import Twist

log = logging.getLogger(__name__)

# Backing up is checked for collisions every 2.5 cm: half a cell of the 5 cm local map, so no lethal cell can lie
# between two checked poses.
BACKUP_CHECK_STEP_M = 0.025

ROTATE = "rotate"
BACKUP = "backup"


class Recovery:
    """The stuck timer and the rotate / back-up state machine; the planner calls it once per tick.

    Attributes:
        phase: "" when not recovering, else ROTATE or BACKUP.
        recoveries: recoveries started since the last `reset`.
    """

    def __init__(self, cfg: DwaConfig, limits: DriveLimits, unknown_cost: int) -> None:
        """A recovery for a planner with settings `cfg`, commands within `limits`, unknown cells at `unknown_cost`."""
        self.cfg = cfg
        self.limits = limits
        self.unknown_cost = unknown_cost
        self.reset()

    def reset(self) -> None:
        """Forget progress tracking and any recovery in progress."""
        self._progress_xy: np.ndarray | None = None
        self._since_progress_s = 0.0
        self.phase = ""
        self._stage = 0
        self._phase_s = 0.0
        self._backup_from: np.ndarray | None = None
        self.recoveries = 0

    @property
    def active(self) -> bool:
        """Whether a recovery is in progress."""
        return bool(self.phase)

    @property
    def stuck(self) -> bool:
        """Whether the robot has made no progress for `stuck_timeout_s`."""
        return self._since_progress_s >= self.cfg.stuck_timeout_s

    def track_progress(self, xy: np.ndarray, dt_s: float) -> None:
        """Restart the stuck timer whenever the robot has moved `progress_dist_m` (turning alone is no progress).

        Args:
            xy: (2,) robot position (m, world).
            dt_s: time since the last call (s).
        """
        if self._progress_xy is None or np.hypot(*(xy - self._progress_xy)) >= self.cfg.progress_dist_m:
            self._progress_xy = xy.copy()
            self._since_progress_s = 0.0
            if not self.phase:
                # Moving under the planner's own steam: the next recovery starts again with a rotation.
                self._stage = 0
        else:
            self._since_progress_s += dt_s

    def start(self, xy: np.ndarray) -> None:
        """Begin the next recovery phase at robot position `xy` (2,) (m, world)."""
        self._stage += 1
        self.phase = ROTATE if self._stage % 2 == 1 else BACKUP
        self._phase_s = 0.0
        self._backup_from = xy.copy()
        self._since_progress_s = 0.0
        self.recoveries += 1

    def step(self, p0: np.ndarray, twist: Twist, waypoints: np.ndarray, goal: np.ndarray, costmap: Costmap,
             dt_s: float) -> tuple[Twist, np.ndarray, str]:
        """One tick of the active phase; may move on to the next phase or end the recovery.

        Args:
            p0: (3,) robot pose (x_m, y_m, yaw_rad), world.
            twist: measured velocity.
            waypoints: (M, 2) the local path ahead (m, world).
            goal: (2,) goal position (m, world).
            costmap: the local costmap.
            dt_s: control period (s).

        Returns:
            (command, (K, 3) world poses of the intended motion, the phase that produced the command or "" when
            the recovery just ended and the robot brakes).
        """
        self._phase_s += dt_s
        if self.phase == ROTATE:
            cmd, traj = self._rotate_step(p0, twist, waypoints, goal, costmap, dt_s)
            if cmd is not None:
                return cmd, traj, ROTATE
            self.phase, self._phase_s, self._backup_from = BACKUP, 0.0, p0[:2].copy()
            self._stage += 1
        cmd, traj = self._backup_step(p0, twist, costmap, dt_s)
        if cmd is not None:
            return cmd, traj, BACKUP
        self.phase = ""
        self._since_progress_s = 0.0
        return self.limits.toward(twist, 0.0, 0.0, dt_s), p0[None, :], ""

    def _rotate_step(self, p0: np.ndarray, twist: Twist, waypoints: np.ndarray, goal: np.ndarray, costmap: Costmap,
                     dt_s: float) -> tuple[Twist | None, np.ndarray]:
        """Rotate in place toward the path; None when aligned, timed out or blocked both ways (phase over)."""
        cfg = self.cfg
        err = float(wrap_angle(target_heading(p0, waypoints, goal, cfg.turn_target_m) - p0[2]))
        if abs(err) <= cfg.recovery_heading_tolerance_rad or self._phase_s > cfg.recovery_rotate_max_s:
            return None, p0[None, :]
        return turn_in_place(p0, twist, err, costmap, self.limits, self.unknown_cost, dt_s)

    def _backup_step(self, p0: np.ndarray, twist: Twist, costmap: Costmap,
                     dt_s: float) -> tuple[Twist | None, np.ndarray]:
        """Back up straight at `escape_v_mps`; None when done or blocked (the recovery ends)."""
        cfg, limits = self.cfg, self.limits
        start = self._backup_from if self._backup_from is not None else p0[:2]
        remaining = cfg.recovery_backup_dist_m - float(np.hypot(*(p0[:2] - start)))
        if remaining <= 0.0:
            return None, p0[None, :]
        # The stretch still to go plus the braking distance at escape speed must be clear.
        reach = remaining + limits.escape_v_mps ** 2 / (2.0 * limits.brake_acc_mps2)
        n = max(2, math.ceil(reach / BACKUP_CHECK_STEP_M))
        s = -np.linspace(0.0, reach, n + 1)
        poses = np.stack([p0[0] + s * math.cos(p0[2]), p0[1] + s * math.sin(p0[2]), np.full(n + 1, p0[2])], axis=1)
        collides = costmap.footprint_check(poses, self.unknown_cost)[1]
        if collides[1:].any() and not collides[0]:
            log.info("dwa: backing up is blocked too")
            return None, p0[None, :]
        return limits.toward(twist, limits.escape_v_mps, 0.0, dt_s), poses
