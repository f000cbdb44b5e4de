import numpy as np
import pytest

from simnav.config import EarlyExitConfig
from simnav.perception.early_exit import Region, make_policy
from simnav.types import Pose2D
from simnav.voxels import OccupancyPyramid, VoxelGridSpec

SPEC = VoxelGridSpec(n_voxels=64, voxel_size_m=0.1, x_min_m=-3.2, y_min_m=-6.3, z_min_m=0.0)


def pyramid_with_obstacle_at(z_m: float | None) -> OccupancyPyramid:
    grid = np.zeros((64, 64, 64), dtype=bool)
    if z_m is not None:
        grid[32, 60, int(z_m / 0.1)] = True
    return OccupancyPyramid.from_finest(grid, SPEC)


def test_paper_policy_steps_coarser_when_clear_and_finer_when_not():
    policy = make_policy(EarlyExitConfig(policy="paper"))
    level = policy.reset()
    assert level == 4
    clear, near, far = pyramid_with_obstacle_at(None), pyramid_with_obstacle_at(1.0), pyramid_with_obstacle_at(5.0)
    levels = []
    for _ in range(5):
        level = policy.next_level(clear, level)
        levels.append(level)
    assert levels == [3, 2, 1, 1, 1]  # bounded by min_level
    # an obstacle beyond the near half (3.2 m) does not count
    assert policy.next_level(far, 1) == 1
    levels = []
    for _ in range(4):
        level = policy.next_level(near, level)
        levels.append(level)
    assert levels == [2, 3, 4, 4]


def test_paper_policy_respects_bounds_and_region():
    cfg = EarlyExitConfig(policy="paper", min_level=2, max_level=3, region_z_max_m=6.0, start_level=4)
    policy = make_policy(cfg)
    assert policy.reset() == 3
    assert policy.next_level(pyramid_with_obstacle_at(5.0), 3) == 3
    assert policy.next_level(pyramid_with_obstacle_at(None), 2) == 2


def test_region_mask_holds_the_voxels_whose_centre_is_inside_and_cannot_be_changed():
    region = Region(x_half_width_m=0.5, y_min_m=-1.0, y_max_m=0.05, z_max_m=2.0)
    for level in (1, 4):
        mask = region.mask(SPEC, level)
        centres = SPEC.centres(level)
        x, y, z = centres[..., 0], centres[..., 1], centres[..., 2]
        expected = (np.abs(x) <= 0.5) & (y >= -1.0) & (y <= 0.05) & (z <= 2.0)
        np.testing.assert_array_equal(mask, expected)
        # the mask is built once and shared by every tick's caller, so no caller may edit it
        assert region.mask(SPEC, level) is mask
        with pytest.raises(ValueError, match="read-only"):
            mask[0, 0, 0] = True


def test_always_full_and_fixed():
    assert make_policy(EarlyExitConfig(policy="always-full")).next_level(pyramid_with_obstacle_at(None), 1) == 4
    fixed = make_policy(EarlyExitConfig(policy="fixed", fixed_level=2))
    assert fixed.reset() == 2
    assert fixed.next_level(pyramid_with_obstacle_at(1.0), 2) == 2


def test_hysteresis_jumps_to_finest_and_coarsens_slowly():
    policy = make_policy(EarlyExitConfig(policy="hysteresis", clear_ticks_to_coarsen=3, lookahead_s=1.0,
                                         min_lookahead_m=1.0))
    level = policy.reset()
    clear = pyramid_with_obstacle_at(None)
    levels = []
    for _ in range(7):
        level = policy.next_level(clear, level)
        levels.append(level)
    assert levels == [4, 4, 3, 3, 3, 2, 2]
    # obstacle at 2.5 m: outside the standstill lookahead (1 m), inside it at 2 m/s (3 m)
    obstacle = pyramid_with_obstacle_at(2.5)
    assert policy.next_level(obstacle, 2, speed_mps=0.0) == 2
    assert policy.next_level(obstacle, 2, speed_mps=2.0) == 4


def test_hysteresis_skips_ticks_only_after_a_long_clear_run_and_resumes():
    policy = make_policy(EarlyExitConfig(policy="hysteresis", clear_ticks_to_coarsen=2, skip_ticks_when_clear=3,
                                         min_level=1))
    level = policy.reset()
    clear = pyramid_with_obstacle_at(None)
    levels = []
    for _ in range(14):
        level = policy.next_level(None if level == 0 else clear, level)
        levels.append(level)
    # 4 -> 3 -> 2 -> 1 two clear ticks each, then two clear ticks at level 1, then 3 skipped ticks, and again
    assert levels == [4, 3, 3, 2, 2, 1, 1, 0, 0, 0, 1, 1, 0, 0]
    # an obstacle right after a skip run goes straight to the finest level
    assert policy.next_level(pyramid_with_obstacle_at(1.0), 1) == 4


def test_policies_without_skipping_never_return_zero():
    clear = pyramid_with_obstacle_at(None)
    for name in ("paper", "always-full", "fixed", "hysteresis"):
        policy = make_policy(EarlyExitConfig(policy=name))
        level = policy.reset()
        for _ in range(20):
            level = policy.next_level(clear, level)
            assert 1 <= level <= 4


def drive(policy, poses, pyramid):
    """Feed one pose per tick; return the level chosen for each next tick."""
    level, levels = policy.reset(), []
    for pose in poses:
        level = policy.next_level(None if level == 0 else pyramid, level, 0.0, pose)
        levels.append(level)
    return levels


def test_motion_policy_waits_for_the_view_to_change_or_the_tick_limit():
    cfg = EarlyExitConfig(policy="motion", refresh_distance_m=0.3, refresh_distance_near_m=0.1,
                          refresh_yaw_rad=0.1, max_skip_ticks=4, clear_ticks_to_coarsen=100)
    clear, near = pyramid_with_obstacle_at(None), pyramid_with_obstacle_at(1.0)
    standing = [Pose2D(0.0, 0.0, 0.0)] * 11
    # at a standstill: perceive, skip 4, perceive, ... (the floor on the rate)
    assert drive(make_policy(cfg), standing, clear) == [0, 0, 0, 0, 4, 0, 0, 0, 0, 4, 0]
    # driving 0.12 m per tick: a new view after 0.36 m when clear, after every tick next to an obstacle
    driving = [Pose2D(0.12 * i, 0.0, 0.0) for i in range(7)]
    assert drive(make_policy(cfg), driving, clear) == [0, 0, 4, 0, 0, 4, 0]
    assert drive(make_policy(cfg), driving, near) == [0, 4, 4, 4, 4, 4, 4]
    # turning on the spot 0.04 rad per tick: a new view once 0.1 rad is reached
    turning = [Pose2D(0.0, 0.0, -0.04 * i) for i in range(7)]
    assert drive(make_policy(cfg), turning, clear) == [0, 0, 4, 0, 0, 4, 0]


def test_motion_policy_without_a_pose_perceives_every_tick():
    policy = make_policy(EarlyExitConfig(policy="motion"))
    level = policy.reset()
    assert all(policy.next_level(pyramid_with_obstacle_at(None), level) > 0 for _ in range(5))
