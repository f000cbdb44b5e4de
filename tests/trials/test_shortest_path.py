"""Geodesic distances on the true map: the SPL path length and the stuck rule's measure of progress."""

import math

import numpy as np
import pytest
from trial_worlds import wall_world

from simnav.agents.base import AgentStep
from simnav.sim.world_spec import ObstacleSpec, SurfaceSpec, WorldSpec
from simnav.trials.runner import run_trial
from simnav.trials.shortest_path import goal_distance_field, shortest_path_length
from simnav.types import ComputeRecord, Pose2D, Twist

RESOLUTION_M = 0.05


def grid_with_wall(wall_x_m: float, wall_top_m: float) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """A 6 x 6 m grid (x and y in [-3, 3]) with a 0.2 m thick wall at x = wall_x_m from y = -3 up to wall_top_m."""
    n = round(6.0 / RESOLUTION_M)
    centres = -3.0 + (np.arange(n) + 0.5) * RESOLUTION_M
    x, y = np.meshgrid(centres, centres)
    return (np.abs(x - wall_x_m) <= 0.1) & (y <= wall_top_m), (-3.0, 3.0, -3.0, 3.0)


def test_the_distance_behind_a_wall_is_the_way_round_it_and_equals_the_spl_path():
    obstacles, extent = grid_with_wall(wall_x_m=1.0, wall_top_m=1.0)
    field = goal_distance_field(obstacles, extent, goal_xy=(2.0, 0.0), goal_tolerance_m=0.3)
    # Round the wall's end (its corners at x = 0.9 and 1.1, y = 1, passed the robot's half width above) to the goal
    # disc: 2 x sqrt(0.9^2 + 1.215^2) + 0.2 - 0.3 = 2.9 m, where the straight line is 1.7 m; the 8-connected grid
    # adds at most 8.3 %.
    round_the_wall = 2 * math.hypot(0.9, 1.0 + field.clearance_m) + 0.2 - 0.3
    assert round_the_wall <= field.at(0.0, 0.0) <= 1.083 * round_the_wall
    # Near the goal, in the open, it is the straight line to the goal disc.
    assert field.at(2.0, 1.5) == pytest.approx(1.5 - 0.3, abs=0.1)
    # Inside the wall the robot does not fit: still finite (the nearest free cell's distance, plus the way to it).
    assert np.isfinite(field.at(1.0, 0.0))
    start = Pose2D(0.0, 0.0, 0.0)
    assert shortest_path_length(obstacles, extent, start, (2.0, 0.0), 0.3) == pytest.approx(field.at(0.0, 0.0))


def test_a_goal_walled_off_for_the_robot_falls_back_to_a_point_robot_and_then_to_none():
    # A 0.2 m gap between the wall's end and the grid's edge: too narrow for the robot (0.43 m wide), wide enough
    # for a point.
    obstacles, extent = grid_with_wall(wall_x_m=1.0, wall_top_m=2.8)
    field = goal_distance_field(obstacles, extent, (2.0, 0.0), 0.3, start=Pose2D(0.0, 0.0, 0.0))
    assert field is not None and field.clearance_m == 0.0
    closed, _ = grid_with_wall(wall_x_m=1.0, wall_top_m=3.0)
    assert goal_distance_field(closed, extent, (2.0, 0.0), 0.3, start=Pose2D(0.0, 0.0, 0.0)) is None


class DriveAhead:
    """Drives straight ahead at 0.4 m/s, whatever it sees."""

    name = "drive-ahead"

    def reset(self, start, goal_xy):
        pass

    def act(self, frame, odometry):
        return AgentStep(twist=Twist(0.4, 0.0), perception=ComputeRecord(level=4))


def detour_world() -> WorldSpec:
    """The goal 3 m behind a wall across x = 1.5 that ends at y = 2.5; the robot faces along the wall (+y)."""
    wall = ObstacleSpec(name="wall", shape="box", position_m=(1.5, -0.5, 0.5), size_m=(0.2, 6.0, 1.0),
                        surface=SurfaceSpec(pattern="brick", colors=((0.6, 0.3, 0.2), (0.8, 0.8, 0.75))))
    return WorldSpec(name="detour", obstacles=(wall,), ground=SurfaceSpec(), start=Pose2D(0.0, 0.0, math.pi / 2),
                     goal_xy=(3.0, 0.0), goal_tolerance_m=0.4, timeout_s=7.0, bounds_xy=(-2.0, -4.0, 5.0, 5.0))


@pytest.mark.parametrize(("progress", "outcome"), [("geodesic", "timeout"), ("euclidean", "stuck")])
def test_driving_round_a_wall_towards_its_end_is_progress_only_when_measured_along_the_way(
        tmp_path, fast_config, progress, outcome):
    # Facing along the wall: the straight-line distance to the goal grows all the way (3 m -> 3.9 m in the 7 s);
    # the way round the wall's end shrinks.
    cfg = fast_config("trial.latency=none", "trial.stuck_time_s=3", f"trial.stuck_progress={progress}")
    metrics = run_trial(detour_world(), cfg, tmp_path / progress, agent=DriveAhead()).metrics
    assert metrics.outcome == outcome
    assert metrics.collisions == 0


def test_a_robot_pushing_into_a_wall_is_still_stuck_on_the_geodesic_measure(tmp_path, fast_config):
    # The goal is behind the wall, 1 m ahead: the robot drives into it and stays there.
    cfg = fast_config("trial.latency=none", "trial.stuck_time_s=3", "trial.stuck_progress=geodesic")
    metrics = run_trial(wall_world(wall_x_m=1.0), cfg, tmp_path / "t", agent=DriveAhead()).metrics
    assert metrics.outcome == "stuck"
