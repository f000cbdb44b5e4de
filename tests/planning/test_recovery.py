"""The DWA recovery's state machine on its own: the stuck timer, rotate, back up, hand back."""

from __future__ import annotations

import numpy as np
from nav_helpers import local_costmap, step_unicycle

from simnav.config import DwaConfig, RobotConfig
from simnav.mapping import COST_FREE
from simnav.planning import DriveLimits, Recovery
from simnav.types import Pose2D, Twist

DT = 0.1
CFG = DwaConfig()
ROBOT = RobotConfig()


def recovery() -> Recovery:
    return Recovery(CFG, DriveLimits.of(CFG, ROBOT), COST_FREE)


def test_the_stuck_timer_counts_time_without_progress_and_restarts_on_motion():
    rec = recovery()
    xy = np.zeros(2)
    for _ in range(round(CFG.stuck_timeout_s / DT)):
        assert not rec.stuck
        rec.track_progress(xy, DT)
    rec.track_progress(xy, DT)
    assert rec.stuck
    rec.track_progress(xy + [CFG.progress_dist_m, 0.0], DT)
    assert not rec.stuck


def test_rotate_then_back_up_then_hand_back():
    rec = recovery()
    cmap = local_costmap()
    waypoints = np.array([[0.0, 1.0], [0.0, 2.0], [0.0, 3.0]])  # the path is to the left: rotate first
    pose, twist = Pose2D(0.0, 0.0, 0.0), Twist()
    rec.start(np.zeros(2))
    assert rec.active and rec.phase == "rotate" and rec.recoveries == 1
    phases = []
    for _ in range(100):
        p0 = np.array([pose.x_m, pose.y_m, pose.yaw_rad])
        cmd, poses, phase = rec.step(p0, twist, waypoints, waypoints[-1], cmap, DT)
        assert poses.ndim == 2 and poses.shape[1] == 3
        phases.append(phase)
        if not phase:
            break
        pose, twist = step_unicycle(pose, twist, cmd, DT, ROBOT.max_acc_mps2, ROBOT.max_alpha_radps2)
    assert phases[0] == "rotate" and "backup" in phases and phases[-1] == ""
    assert phases.index("backup") > phases.index("rotate")
    assert not rec.active
    # It turned toward the path and backed up about recovery_backup_dist_m along its heading.
    assert abs(pose.yaw_rad - np.pi / 2) <= CFG.recovery_heading_tolerance_rad + 0.05
    assert np.hypot(pose.x_m, pose.y_m) >= CFG.recovery_backup_dist_m - 0.05
