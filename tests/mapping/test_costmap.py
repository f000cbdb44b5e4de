import math

import numpy as np
import pytest
from cmap_helpers import CAMERA, SPEC, box_points, empty_pyramid, pyramid_of, world_T_cam

from simnav.body import JACKAL
from simnav.config import CostmapConfig
from simnav.mapping import (
    COST_FREE,
    COST_INSCRIBED,
    COST_LETHAL,
    COST_UNKNOWN,
    STATE_FREE,
    STATE_OCCUPIED,
    STATE_UNKNOWN,
    Costmap,
    Footprint,
    Observation,
)
from simnav.types import Pose2D

CFG = CostmapConfig()
POSE = Pose2D(0.0, 0.0, 0.0)
W_T_C = world_T_cam(POSE)


def state_at(cmap: Costmap, xy: tuple[float, float]) -> int:
    c = cmap.world_to_cell(np.array(xy))
    return int(cmap.state[c[0], c[1]])


def box_state(cmap: Costmap, lo: tuple[float, float], hi: tuple[float, float]) -> np.ndarray:
    """States of the cells whose centres lie in a world-frame rectangle."""
    centres = cmap.cell_centres()
    inside = ((centres[..., 0] >= lo[0]) & (centres[..., 0] <= hi[0])
              & (centres[..., 1] >= lo[1]) & (centres[..., 1] <= hi[1]))
    return cmap.state[inside]


def observe(cmap: Costmap, points_world: np.ndarray | None, times: int = 1, pose: Pose2D = POSE) -> None:
    w_T_c = world_T_cam(pose)
    pyr = empty_pyramid() if points_world is None else pyramid_of(points_world, w_T_c)
    for _ in range(times):
        cmap.update(pyr, w_T_c, CAMERA, robot_xy=(pose.x_m, pose.y_m))


def test_geometry_round_trip_and_snapped_origin():
    cmap = Costmap.local(CFG, (1.23, -4.56))
    assert cmap.shape == (200, 200)
    assert np.allclose(cmap.origin_xy / CFG.resolution_m, np.round(cmap.origin_xy / CFG.resolution_m))
    pts = np.array([[1.23, -4.56], [0.0, -2.0], [5.0, -8.0]])
    cells = cmap.world_to_cell(pts)
    assert np.all(cmap.in_bounds(cells))
    assert np.all(np.abs(cmap.cell_to_world(cells) - pts) <= CFG.resolution_m / 2 + 1e-9)
    # The robot sits in the middle of the window.
    assert np.all(np.abs(cells[0] - 100) <= 1)


def test_everything_starts_unknown_and_cost_at_reports_it():
    cmap = Costmap.local(CFG)
    assert np.all(cmap.state == STATE_UNKNOWN)
    assert np.all(cmap.cost == COST_UNKNOWN)
    assert np.all(cmap.cost_at(np.array([[0.0, 0.0], [100.0, 0.0]])) == COST_UNKNOWN)
    assert np.all(cmap.cost_at(np.array([[0.0, 0.0]]), unknown_cost=COST_FREE) == COST_FREE)


def test_seen_obstacle_is_lethal_and_inflated_with_costmap2d_values():
    cmap = Costmap.local(CFG)
    observe(cmap, box_points((2.0, -0.5, 0.1), (2.1, 0.5, 0.4)))
    assert state_at(cmap, (2.05, 0.0)) == STATE_OCCUPIED
    assert cmap.cost_at(np.array([[2.05, 0.0]]))[0] == COST_LETHAL
    # Just in front of it: within the inscribed radius, then decaying inflation, then free seen space.
    r_ins = cmap.inscribed_radius_m
    assert r_ins == pytest.approx((JACKAL.width_m + 2 * CFG.footprint_padding_m) / 2)
    assert cmap.cost_at(np.array([[2.0 - r_ins + 0.06, 0.0]]))[0] == COST_INSCRIBED
    mid = cmap.cost_at(np.array([[2.0 - 0.27, 0.0]]))[0]
    assert 0 < mid < COST_INSCRIBED
    assert cmap.cost_at(np.array([[1.2, 0.0]]))[0] == COST_FREE


def test_clears_a_removed_obstacle_in_view_and_keeps_one_outside_it():
    cmap = Costmap.local(CFG)
    # Something the camera sees ahead, and something behind the robot, out of view (e.g. seen earlier).
    observe(cmap, box_points((2.0, -0.3, 0.1), (2.1, 0.3, 0.4)), times=3)
    cmap.mark_obstacles_world(np.array([[-2.0, 0.0], [-2.0, 0.05]]))
    assert state_at(cmap, (2.05, 0.0)) == STATE_OCCUPIED
    # The obstacle ahead is taken away; the camera now sees free space there.
    observe(cmap, None, times=8)
    assert state_at(cmap, (2.05, 0.0)) == STATE_FREE
    assert cmap.cost_at(np.array([[2.05, 0.0]]))[0] == COST_FREE
    # Behind the robot nothing was seen: the obstacle stays, and unknown space stays unknown (not free).
    assert state_at(cmap, (-2.0, 0.0)) == STATE_OCCUPIED
    assert state_at(cmap, (-3.0, 2.0)) == STATE_UNKNOWN
    assert cmap.cost_at(np.array([[-3.0, 2.0]]))[0] == COST_UNKNOWN
    # Beside the robot, outside the horizontal field of view: unknown too.
    assert state_at(cmap, (0.3, 2.5)) == STATE_UNKNOWN


def test_occluded_cells_keep_what_they_had():
    cmap = Costmap.local(CFG)
    hidden = np.array([[3.5, 0.0]])
    cmap.mark_obstacles_world(hidden)
    # A wall in front hides the marked cell; the camera sees the wall, not what is behind it.
    observe(cmap, box_points((2.0, -1.0, 0.0), (2.1, 1.0, 0.5)), times=10)
    assert state_at(cmap, (3.5, 0.0)) == STATE_OCCUPIED
    # Behind the wall, never seen: unknown rather than free.
    assert state_at(cmap, (3.0, 0.5)) == STATE_UNKNOWN
    # In front of the wall: seen free.
    assert np.all(box_state(cmap, (1.0, -0.3), (1.8, 0.3)) == STATE_FREE)


def test_clearing_to_the_farthest_hit_removes_a_phantom_that_the_first_hit_rule_keeps():
    # A wall at 3 m; a phantom blob at 2 m was marked by earlier frames. This frame sees the wall and, on the same
    # bearings nearer the camera, a new smear at 1.2 m (a stereo streak along the line of sight), not the blob.
    wall = box_points((3.0, -1.0, 0.1), (3.1, 1.0, 0.4))
    smear = box_points((1.2, -0.3, 0.1), (1.3, 0.3, 0.4))
    phantom = np.array([[2.0, y] for y in np.arange(-0.2, 0.21, 0.05)])
    kept = {}
    for rule in ("first", "farthest"):
        cmap = Costmap.local(CostmapConfig(clear_to=rule))
        cmap.mark_obstacles_world(phantom)
        observe(cmap, np.concatenate([wall, smear]), times=10)
        kept[rule] = np.array([state_at(cmap, tuple(xy)) for xy in phantom])
        # Either way the surfaces this frame hits stay obstacles.
        assert state_at(cmap, (3.05, 0.0)) == STATE_OCCUPIED
        assert state_at(cmap, (1.25, 0.0)) == STATE_OCCUPIED
    # Behind the smear the first-hit rule calls the blob occluded and keeps it; the farthest-hit rule clears it.
    assert np.all(kept["first"] == STATE_OCCUPIED)
    assert np.all(kept["farthest"] == STATE_FREE)


def test_the_farthest_hit_rule_still_keeps_what_lies_behind_the_last_surface():
    cmap = Costmap.local(CostmapConfig(clear_to="farthest"))
    cmap.mark_obstacles_world(np.array([[3.5, 0.0]]))
    observe(cmap, box_points((2.0, -1.0, 0.0), (2.1, 1.0, 0.5)), times=10)
    assert state_at(cmap, (3.5, 0.0)) == STATE_OCCUPIED
    assert state_at(cmap, (3.0, 0.5)) == STATE_UNKNOWN


def test_near_field_below_the_vertical_fov_is_not_cleared():
    cmap = Costmap.local(CFG)
    # A low obstacle right in front of the camera (0.25 m ahead): the band there is below the image.
    cmap.mark_obstacles_world(np.array([[0.45, 0.0]]))
    observe(cmap, None, times=10)
    assert state_at(cmap, (0.45, 0.0)) == STATE_OCCUPIED
    # The same obstacle farther away is in view and gets cleared.
    cmap.mark_obstacles_world(np.array([[2.5, 0.0]]))
    observe(cmap, None, times=10)
    assert state_at(cmap, (2.5, 0.0)) == STATE_FREE


def test_one_noisy_frame_neither_creates_nor_erases_a_lasting_obstacle():
    cmap = Costmap.local(CFG)
    blob = box_points((2.0, -0.1, 0.1), (2.1, 0.1, 0.3))
    # A single false positive is gone after one clean frame.
    observe(cmap, blob, times=1)
    observe(cmap, None, times=1)
    assert state_at(cmap, (2.05, 0.0)) == STATE_FREE
    # An obstacle seen many times survives one frame that misses it.
    observe(cmap, blob, times=6)
    observe(cmap, None, times=1)
    assert state_at(cmap, (2.05, 0.0)) == STATE_OCCUPIED
    # Space seen free many times needs more than one hit to become an obstacle.
    cmap2 = Costmap.local(CFG)
    observe(cmap2, None, times=10)
    observe(cmap2, blob, times=1)
    assert state_at(cmap2, (2.05, 0.0)) == STATE_FREE
    observe(cmap2, blob, times=1)
    assert state_at(cmap2, (2.05, 0.0)) == STATE_OCCUPIED


def test_height_band_ignores_ground_and_overhangs():
    cmap = Costmap.local(CFG)
    ground = box_points((1.0, -1.0, -0.05), (3.0, 1.0, 0.02))  # below the ground clearance
    overhang = box_points((1.5, -0.5, 0.6), (1.7, 0.5, 0.8))  # above the robot
    post = box_points((2.5, 0.5, 0.1), (2.6, 0.6, 0.4))  # in the band
    obs = Observation.from_occupancy(pyramid_of(np.vstack([ground, overhang, post]), W_T_C), W_T_C, CAMERA, CFG)
    z = obs.obstacles_world[:, 2]
    assert np.all((z >= CFG.obstacle_min_height_m) & (z <= CFG.obstacle_max_height_m))
    cmap.integrate(obs, robot_xy=(0.0, 0.0))
    occupied = cmap.cell_centres()[cmap.state == STATE_OCCUPIED]
    assert len(occupied) > 0
    assert np.all(np.hypot(occupied[:, 0] - 2.55, occupied[:, 1] - 0.55) < 0.2)
    # Under the overhang and on the ground the camera saw free space.
    assert state_at(cmap, (1.6, 0.0)) == STATE_FREE
    assert state_at(cmap, (2.0, -0.5)) == STATE_FREE


def test_coarse_levels_mark_their_whole_voxel():
    cmap = Costmap.local(CFG)
    pyr = pyramid_of(box_points((2.0, -0.05, 0.1), (2.05, 0.0, 0.3)), W_T_C)
    cmap.update(pyr, W_T_C, CAMERA, level=2, robot_xy=(0.0, 0.0))
    occupied = cmap.cell_centres()[cmap.state == STATE_OCCUPIED]
    # One 0.4 m voxel: 8 x 8 cells of 5 cm, all of them marked.
    assert len(occupied) == round((SPEC.level_voxel_size_m(2) / CFG.resolution_m) ** 2)


def test_rolling_window_keeps_world_anchored_cells_and_forgets_what_scrolls_out():
    cmap = Costmap.local(CFG, (0.0, 0.0))
    cmap.mark_obstacles_world(np.array([[1.0, 1.0], [-4.0, 0.0]]))
    cmap.recenter((2.0, 0.5))
    assert state_at(cmap, (1.0, 1.0)) == STATE_OCCUPIED
    # (-4, 0) left the window; what scrolled in is unknown.
    assert not cmap.in_bounds(cmap.world_to_cell(np.array([-4.0, 0.0])))
    assert state_at(cmap, (6.5, 0.5)) == STATE_UNKNOWN
    cmap.recenter((0.0, 0.0))
    assert state_at(cmap, (-4.0, 0.0)) == STATE_UNKNOWN
    assert state_at(cmap, (1.0, 1.0)) == STATE_OCCUPIED


def test_fixed_global_map_does_not_roll_and_takes_the_same_observations():
    gmap = Costmap.global_map(CFG, (0.0, 0.0))
    assert gmap.shape == (400, 400) and gmap.resolution_m == CFG.global_resolution_m
    origin = gmap.origin_xy.copy()
    gmap.recenter((10.0, 10.0))
    assert np.allclose(gmap.origin_xy, origin)
    local = Costmap.local(CFG)
    obs = Observation.from_occupancy(pyramid_of(box_points((2.0, -0.3, 0.1), (2.1, 0.3, 0.4)), W_T_C), W_T_C,
                                     CAMERA, CFG)
    local.integrate(obs, (0.0, 0.0))
    gmap.integrate(obs, (0.0, 0.0))
    assert state_at(gmap, (2.05, 0.0)) == STATE_OCCUPIED
    assert state_at(gmap, (1.0, 0.0)) == STATE_FREE
    cover = Costmap.covering(CFG, np.array([[-2.0, 3.0], [-2.0, 13.0]]), margin_m=2.0)
    assert np.all(cover.in_bounds(cover.world_to_cell(np.array([[-4.0, 1.0], [0.0, 15.0]]))))


def test_rotated_camera_clears_along_its_own_bearing():
    pose = Pose2D(1.0, -1.0, math.pi / 2)  # facing +y
    cmap = Costmap.local(CFG, (1.0, -1.0))
    observe(cmap, None, pose=pose)
    assert state_at(cmap, (1.0, 1.0)) == STATE_FREE
    assert state_at(cmap, (3.0, -1.0)) == STATE_UNKNOWN


def test_footprint_samples_cover_outline_and_inside():
    fp = Footprint.rectangle(0.51, 0.43, padding_m=0.0, spacing_m=0.05)
    pts = fp.points
    assert pts[:, 0].min() == pytest.approx(-0.255) and pts[:, 0].max() == pytest.approx(0.255)
    assert pts[:, 1].min() == pytest.approx(-0.215) and pts[:, 1].max() == pytest.approx(0.215)
    outline = pts[:fp.n_outline]
    on_edge = np.isclose(np.abs(outline[:, 0]), 0.255) | np.isclose(np.abs(outline[:, 1]), 0.215)
    assert np.all(on_edge)
    # Consecutive outline samples are at most the spacing apart (closed ring).
    ring = np.vstack([outline, outline[:1]])
    assert np.hypot(*np.diff(ring, axis=0).T).max() <= 0.05 + 1e-9
    assert len(pts) > fp.n_outline  # interior samples too


def test_footprint_check_is_vectorised_and_uses_the_rectangle():
    cmap = Costmap.local(CFG)
    wall_y = np.arange(-1.0, 1.0, 0.02)
    cmap.mark_obstacles_world(np.stack([np.full_like(wall_y, 1.0), wall_y], axis=1))
    half_len = JACKAL.length_m / 2 + CFG.footprint_padding_m
    half_wid = JACKAL.width_m / 2 + CFG.footprint_padding_m
    # (N, T) poses: facing the obstacle, the front edge reaches it at x = 1 - half_len.
    xs = np.linspace(0.0, 1.0, 21)
    poses = np.stack([np.stack([xs, np.zeros_like(xs), np.zeros_like(xs)], axis=-1),
                      np.stack([xs, np.zeros_like(xs), np.full_like(xs, math.pi / 2)], axis=-1)])
    cost, collides = cmap.footprint_check(poses)
    assert cost.shape == collides.shape == (2, 21)
    facing = collides[0]
    assert not facing[xs < 1.0 - half_len - 0.06].any() and facing[xs > 1.0 - half_len + 0.01].all()
    # Turned sideways the robot is narrower along x, so it gets closer before touching.
    sideways = collides[1]
    assert not sideways[xs < 1.0 - half_wid - 0.06].any() and sideways[xs > 1.0 - half_wid + 0.01].all()
    # Cost rises as the footprint nears the wall.
    free = ~facing
    assert np.all(np.diff(cost[0][free].astype(int)) >= 0)
    # Unknown cells may count as obstacles.
    empty = Costmap.local(CFG)
    assert not empty.footprint_collides(poses).any()
    assert empty.footprint_collides(poses, unknown_cost=COST_LETHAL).all()


def test_update_is_fast():
    import time

    cmap = Costmap.local(CFG)
    pyr = pyramid_of(box_points((2.0, -2.0, 0.0), (2.1, 2.0, 0.5)), W_T_C)
    cmap.update(pyr, W_T_C, CAMERA)
    t0 = time.perf_counter()
    for _ in range(5):
        cmap.update(pyr, W_T_C, CAMERA)
        _ = cmap.cost
    assert (time.perf_counter() - t0) / 5 < 0.25  # generous: shared CI machines; typically ~10 ms
