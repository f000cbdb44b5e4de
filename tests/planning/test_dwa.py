import math

import numpy as np
import pytest
from nav_helpers import drive, local_costmap, step_unicycle

from simnav.body import JACKAL
from simnav.config import DwaConfig, RobotConfig, load_config
from simnav.errors import ConfigError
from simnav.mapping import COST_LETHAL
from simnav.planning import DriveLimits, DwaPlanner, dynamic_window, rollout, sample_velocities
from simnav.types import Pose2D, Twist

DT = 0.1
EPS = 1e-9
ROBOT = RobotConfig()


def wall(cmap, x: float, y_lo: float = -5.0, y_hi: float = 5.0) -> None:
    ys = np.arange(y_lo, y_hi, 0.02)
    cmap.mark_obstacles_world(np.stack([np.full_like(ys, x), ys], axis=1))


def touches_wall(pose: Pose2D, wall_x: float) -> bool:
    """Whether the robot's outline (no padding) reaches the wall's cell (x in [wall_x, wall_x + 0.05))."""
    hl, hw = JACKAL.length_m / 2, JACKAL.width_m / 2
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    corners_x = [pose.x_m + c * dx - s * dy for dx in (-hl, hl) for dy in (-hw, hw)]
    return max(corners_x) >= wall_x


# ----------------------------------------------------------------------------------------- the dynamic window


def test_window_and_samples_respect_limits_and_include_stop_and_straight():
    cfg = DwaConfig()
    window = dynamic_window(Twist(0.3, 0.2), DT, DriveLimits.of(cfg, ROBOT))
    v_lo, v_hi, w_lo, w_hi = window
    assert v_lo == 0.0 and v_hi == cfg.max_v_mps  # acc 10 m/s^2 x 0.1 s spans the whole range
    assert w_lo == -cfg.max_w_radps and w_hi == cfg.max_w_radps
    samples = sample_velocities(window, cfg)
    assert np.any((samples[:, 0] == 0) & (samples[:, 1] == 0))
    assert np.any((samples[:, 0] > 0) & (samples[:, 1] == 0))
    in_place = (samples[:, 0] == 0) & (samples[:, 1] != 0)
    assert np.all(np.abs(samples[in_place, 1]) >= cfg.min_in_place_w_radps)
    moving = samples[:, 0] > 0
    assert samples[moving, 0].min() >= cfg.min_v_mps - EPS


def test_narrow_window_with_low_acceleration():
    cfg = DwaConfig()
    robot = RobotConfig(max_acc_mps2=0.5, max_alpha_radps2=1.0)
    v_lo, v_hi, w_lo, w_hi = dynamic_window(Twist(0.3, 0.0), DT, DriveLimits.of(cfg, robot))
    assert (v_lo, v_hi) == pytest.approx((0.25, 0.35))
    assert (w_lo, w_hi) == pytest.approx((-0.1, 0.1))
    samples = sample_velocities((v_lo, v_hi, w_lo, w_hi), cfg)
    assert not np.any(samples[:, 0] == 0)  # stopping is out of reach in one period


def test_rollout_is_an_exact_arc():
    traj = rollout(np.array([1.0, 2.0, 0.5]), np.array([[0.5, 0.0], [0.5, 1.0], [0.0, 1.0]]), 2.0, 40)
    assert traj.shape == (3, 41, 3)
    assert np.allclose(traj[:, 0], [1.0, 2.0, 0.5])
    assert np.allclose(traj[0, -1, :2], [1.0 + math.cos(0.5), 2.0 + math.sin(0.5)])
    # A circle of radius v / w = 0.5 m: every pose stays 0.5 m from the centre.
    centre = np.array([1.0, 2.0]) + 0.5 * np.array([-math.sin(0.5), math.cos(0.5)])
    assert np.allclose(np.hypot(*(traj[1, :, :2] - centre).T), 0.5)
    assert np.allclose(traj[2, :, :2], [1.0, 2.0]) and traj[2, -1, 2] == pytest.approx(2.5)


# Velocity and acceleration limits over random states and costmaps: test_safety_property.py.


# ----------------------------------------------------------------------------------------- closed loop


@pytest.mark.parametrize("goal", [(4.0, 2.0), (-3.0, 0.5), (0.0, -3.0)])
def test_reaches_a_goal_in_an_empty_world(goal):
    run = drive(local_costmap(), Pose2D(0.0, 0.0, 0.0), goal, max_time_s=30.0)
    assert run.reached
    end = run.poses[-1]
    assert math.hypot(end.x_m - goal[0], end.y_m - goal[1]) <= DwaConfig().xy_goal_tolerance_m + 0.05


def test_follows_a_path_around_an_obstacle():
    cmap = local_costmap()
    wall(cmap, 1.5, -0.6, 0.6)
    path = np.array([[0.0, 0.0], [0.8, 0.0], [1.5, -1.1], [2.2, 0.0], [3.0, 0.0]])
    from simnav.planning import densify

    run = drive(cmap, Pose2D(0.0, 0.0, 0.0), (3.0, 0.0), path=densify(path, 0.1), max_time_s=30.0)
    assert run.reached
    traj = np.array([[p.x_m, p.y_m, p.yaw_rad] for p in run.poses])
    assert not cmap.footprint_collides(traj).any()


def test_stops_before_a_wall_with_the_goal_behind_it():
    cmap = local_costmap()
    wall_x = 2.0
    wall(cmap, wall_x)  # spans the whole local window: no way around
    run = drive(cmap, Pose2D(0.0, 0.0, 0.0), (4.0, 0.0), max_time_s=20.0)
    assert not run.reached
    assert not any(touches_wall(p, wall_x) for p in run.poses)
    traj = np.array([[p.x_m, p.y_m, p.yaw_rad] for p in run.poses])
    assert not cmap.footprint_collides(traj).any()
    # It did drive up to the wall rather than refusing to move.
    assert max(p.x_m for p in run.poses) > 1.0
    # It ends up stopped or in a recovery, never pushing on into the wall.
    assert any(r.recovery for r in run.results)


def test_braking_test_rejects_what_cannot_stop_in_time():
    # Slow deceleration: 0.5 m/s needs 0.25 m to stop at 0.5 m/s^2, the wall is closer than that.
    cfg = DwaConfig(brake_acc_mps2=0.5, reject_any_collision=False, sim_time_s=4.0)
    robot = RobotConfig(max_acc_mps2=0.5)
    cmap = local_costmap()
    wall(cmap, 0.5)
    planner = DwaPlanner(cfg, robot)
    res = planner.plan(Pose2D(0.0, 0.0, 0.0), Twist(0.45, 0.0), None, (4.0, 0.0), cmap, DT)
    costs = res.sample_costs
    straight = res.samples[:, 1] == 0.0
    # The padded front edge is 0.215 m from the wall: stopping takes v^2 / (2 a) = 0.2025 m at 0.45 m/s.
    gap = 0.5 - (cmap.footprint.length_m / 2)
    v = res.samples[:, 0]
    too_fast = straight & (v ** 2 > 2 * 0.5 * gap)
    slow_enough = straight & (v ** 2 < 2 * 0.5 * (gap - cfg.sim_granularity_m))
    assert too_fast.any() and slow_enough.any()
    assert np.all(~np.isfinite(costs[too_fast]))
    assert np.all(np.isfinite(costs[slow_enough]))
    # Without the wall they are all fine.
    res = DwaPlanner(cfg, robot).plan(Pose2D(0.0, 0.0, 0.0), Twist(0.45, 0.0), None, (4.0, 0.0), local_costmap(), DT)
    assert np.all(np.isfinite(res.sample_costs[res.samples[:, 1] == 0.0]))


def test_recovery_rotates_toward_the_path_then_backs_up():
    cfg = DwaConfig()
    cmap = local_costmap()
    # Boxed in front and on both sides, open behind; the path goes through the front wall.
    wall(cmap, 0.45, -0.6, 0.6)
    ys = np.arange(-0.2, 0.6, 0.02)
    for y in (-0.45, 0.45):
        cmap.mark_obstacles_world(np.stack([ys, np.full_like(ys, y)], axis=1))
    planner = DwaPlanner(cfg, ROBOT)
    pose, twist = Pose2D(0.0, 0.0, 0.0), Twist()
    phases = []
    for _ in range(40):
        res = planner.plan(pose, twist, None, (3.0, 0.0), cmap, DT)
        phases.append(res.recovery)
        pose, twist = step_unicycle(pose, twist, res.cmd, DT, ROBOT.max_acc_mps2, ROBOT.max_alpha_radps2)
        fp = cmap.footprint_collides(np.array([pose.x_m, pose.y_m, pose.yaw_rad]))
        assert not fp
    assert "backup" in phases
    assert pose.x_m < -0.05  # it backed out


def test_recovery_turns_in_place_when_facing_away_and_blocked():
    cmap = local_costmap()
    wall(cmap, 0.5, -1.0, 1.0)  # right in front; the goal is behind
    res = DwaPlanner(DwaConfig(), ROBOT).plan(Pose2D(0.0, 0.0, 0.0), Twist(), None, (-3.0, 0.0), cmap, DT)
    assert res.cmd.v_mps == 0.0 and abs(res.cmd.w_radps) > 0.0


def test_goal_reached_brakes_to_a_stop():
    cfg = DwaConfig()
    res = DwaPlanner(cfg, ROBOT).plan(Pose2D(0.0, 0.0, 0.0), Twist(0.5, 0.3), None, (0.1, 0.0), local_costmap(), DT)
    assert res.goal_reached and res.cmd == Twist(0.0, 0.0)


def test_deterministic():
    cmap = local_costmap()
    wall(cmap, 1.2, -0.3, 0.3)
    a = DwaPlanner(DwaConfig(), ROBOT).plan(Pose2D(0, 0, 0.1), Twist(0.2, 0.1), None, (3.0, 0.5), cmap, DT)
    b = DwaPlanner(DwaConfig(), ROBOT).plan(Pose2D(0, 0, 0.1), Twist(0.2, 0.1), None, (3.0, 0.5), cmap, DT)
    assert a.cmd == b.cmd and np.array_equal(a.trajectory, b.trajectory)


def test_unknown_can_be_treated_as_an_obstacle():
    cfg = DwaConfig(unknown_is_obstacle=True)
    res = DwaPlanner(cfg, ROBOT).plan(Pose2D(0, 0, 0), Twist(), None, (3.0, 0.0), local_costmap(), DT)
    assert res.n_admissible == 0 or res.cmd.v_mps <= 0.0
    cmap = local_costmap()
    cmap.mark_free_world(cmap.cell_centres().reshape(-1, 2))
    res = DwaPlanner(cfg, ROBOT).plan(Pose2D(0, 0, 0), Twist(), None, (3.0, 0.0), cmap, DT)
    assert res.cmd.v_mps > 0.0
    assert COST_LETHAL == 254


# ----------------------------------------------------------------------------------------- config


@pytest.mark.parametrize("override", ["dwa.max_v_mps=2.5", "dwa.max_w_radps=4.5", "dwa.min_v_mps=0.8",
                                      "robot.max_acc_mps2=0", "dwa.escape_v_mps=0.2", "dwa.sim_time_s=-1",
                                      "costmap.obstacle_max_height_m=0.01", "costmap.resolution_m=0",
                                      "global_planner.replan_period_s=0"])
def test_config_rejects_bad_limits(override):
    with pytest.raises(ConfigError):
        load_config(overrides=[override])


def test_config_accepts_jackal_hardware_limits():
    cfg = load_config(overrides=["dwa.max_v_mps=2.0", "dwa.max_w_radps=4.0", "robot.max_acc_mps2=20"])
    assert cfg.dwa.max_v_mps == 2.0 and cfg.dwa.max_w_radps == 4.0 and cfg.robot.max_acc_mps2 == 20.0
    assert cfg.costmap.resolution_m == 0.05 and cfg.costmap.inflation_radius_m == 0.30


def test_turns_in_place_first_when_the_path_is_behind():
    res = DwaPlanner(DwaConfig(), ROBOT).plan(Pose2D(0.0, 0.0, 0.0), Twist(), None, (-3.0, 0.2), local_costmap(), DT)
    assert res.mode == "turn" and res.cmd.v_mps == 0.0 and res.cmd.w_radps > 0.0  # the short way round


def test_rollouts_stop_after_half_a_turn_but_cover_the_stopping_time():
    from simnav.planning import rollout_horizons

    samples = np.array([[0.5, 0.0], [0.0, 4.0], [0.2, 1.0], [2.0, 4.0]])
    h = rollout_horizons(samples, 2.0)
    assert h == pytest.approx([2.0, math.pi / 4, 2.0, math.pi / 4])
    h = rollout_horizons(samples, 2.0, brake_acc_mps2=1.0)
    assert h[3] == pytest.approx(2.0)  # 2 m/s needs 2 s to stop at 1 m/s^2
