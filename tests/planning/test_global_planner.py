import time

import numpy as np

from simnav.config import CostmapConfig, GlobalPlannerConfig
from simnav.mapping import COST_INSCRIBED, COST_LETHAL, Costmap
from simnav.planning import GlobalPlanner, astar

CFG = CostmapConfig()


def segment(a: tuple[float, float], b: tuple[float, float], step: float = 0.02) -> np.ndarray:
    n = max(2, int(np.hypot(b[0] - a[0], b[1] - a[1]) / step) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - t) * np.array(a) + t * np.array(b)


def fixed_map(size_m: float = 12.0, res: float = 0.1) -> Costmap:
    n = round(size_m / res)
    return Costmap(CFG, (n, n), res, (-size_m / 2, -size_m / 2))


def blocked_along(path: np.ndarray, cmap: Costmap) -> np.ndarray:
    cost = cmap.cost_at(path)
    return (cost == COST_LETHAL) | (cost == COST_INSCRIBED)


def path_length(path: np.ndarray) -> float:
    return float(np.hypot(*np.diff(path, axis=0).T).sum())


def test_astar_on_a_bare_grid_is_octile_optimal():
    blocked = np.zeros((30, 30), dtype=bool)
    cells = astar(blocked, np.ones((30, 30)), (2, 3), (20, 10))
    assert tuple(cells[0]) == (2, 3) and tuple(cells[-1]) == (20, 10)
    steps = np.abs(np.diff(cells, axis=0))
    assert np.all(steps.max(axis=1) == 1)
    length = np.hypot(*steps.T).sum()
    assert length == np.float64(7 * np.sqrt(2) + 11)


def test_astar_does_not_cut_blocked_corners():
    blocked = np.zeros((5, 5), dtype=bool)
    blocked[1, 2] = blocked[2, 1] = True  # a diagonal pair
    cells = astar(blocked, np.ones((5, 5)), (1, 1), (2, 2))
    assert len(cells) > 2  # it must go around, not squeeze between the two


def test_finds_a_way_around_a_wall():
    cmap = fixed_map()
    cmap.mark_obstacles_world(segment((2.0, -3.0), (2.0, 3.0)))
    planner = GlobalPlanner(GlobalPlannerConfig())
    path = planner.plan((0.0, 0.0), (4.0, 0.0), cmap)
    assert path is not None
    assert np.allclose(path[0], [0.0, 0.0]) and np.allclose(path[-1], [4.0, 0.0])
    assert not blocked_along(path, cmap).any()
    # It goes round an end of the wall.
    assert np.abs(path[:, 1]).max() > 3.0
    assert not planner.needs_replan(path, cmap, (0.0, 0.0))


def test_keeps_away_from_obstacles_where_there_is_room():
    cmap = fixed_map()
    cmap.mark_obstacles_world(segment((-3.0, 0.6), (3.0, 0.6)))
    planner = GlobalPlanner(GlobalPlannerConfig(cost_factor=3.0))
    path = planner.plan((-3.0, 0.0), (3.0, 0.0), cmap)
    middle = path[np.abs(path[:, 0]) < 2.0]
    # Plenty of room below the wall: the path leaves the inflated band next to it.
    assert np.all(0.6 - middle[:, 1] > CFG.inflation_radius_m)


def test_returns_none_when_boxed_in():
    cmap = fixed_map()
    for a, b in (((-1, -1), (1, -1)), ((1, -1), (1, 1)), ((1, 1), (-1, 1)), ((-1, 1), (-1, -1))):
        cmap.mark_obstacles_world(segment(a, b))
    planner = GlobalPlanner(GlobalPlannerConfig())
    assert planner.plan((0.0, 0.0), (4.0, 0.0), cmap) is None
    assert planner.plan((4.0, 0.0), (0.0, 0.0), cmap) is None
    assert planner.needs_replan(None, cmap)
    # Outside the map: no path rather than an exception.
    assert planner.plan((0.0, 0.0), (100.0, 0.0), cmap) is None


def test_unknown_space_is_traversable():
    cmap = fixed_map()  # nothing observed at all
    path = GlobalPlanner(GlobalPlannerConfig()).plan((-4.0, -4.0), (4.0, 4.0), cmap)
    assert path is not None
    assert path_length(path) < np.hypot(8.0, 8.0) + 0.2


def test_blocked_goal_moves_to_a_free_cell_nearby():
    cmap = fixed_map()
    cmap.mark_obstacles_world(np.array([[3.0, 0.0]]))
    path = GlobalPlanner(GlobalPlannerConfig(goal_search_radius_m=0.6)).plan((0.0, 0.0), (3.0, 0.0), cmap)
    assert path is not None and not blocked_along(path[-1:], cmap).any()
    assert np.hypot(*(path[-1] - [3.0, 0.0])) <= 0.6


def test_start_next_to_an_obstacle_can_leave():
    cmap = fixed_map()
    cmap.mark_obstacles_world(np.array([[0.15, 0.0]]))  # the robot brushed it: its centre is inscribed
    path = GlobalPlanner(GlobalPlannerConfig()).plan((0.0, 0.0), (-3.0, 0.0), cmap)
    assert path is not None


def test_replans_when_blocked_deviated_or_on_the_timer():
    cmap = fixed_map()
    planner = GlobalPlanner(GlobalPlannerConfig(replan_period_s=2.0, max_deviation_m=0.5))
    first = planner.update((0.0, 0.0), (4.0, 0.0), cmap, time_s=0.0)
    assert first.replanned and first.reason == "first" and first.path is not None
    assert not planner.update((0.1, 0.0), (4.0, 0.0), cmap, time_s=0.5).replanned
    # Something appears on the path.
    cmap.mark_obstacles_world(segment((2.0, -0.3), (2.0, 0.3)))
    assert planner.needs_replan(first.path, cmap, (0.1, 0.0))
    blocked = planner.update((0.1, 0.0), (4.0, 0.0), cmap, time_s=0.6)
    assert blocked.replanned and blocked.reason == "blocked"
    assert not blocked_along(blocked.path, cmap).any()
    # The robot is pushed off the path.
    assert planner.update((0.5, 2.0), (4.0, 0.0), cmap, time_s=0.7).reason == "deviated"
    assert planner.update((0.5, 2.0), (4.0, 0.0), cmap, time_s=3.0).reason == "timer"
    assert planner.update((0.5, 2.0), (-4.0, 0.0), cmap, time_s=3.1).reason == "goal"


def test_fast_enough_on_a_400_by_400_grid():
    cmap = Costmap.global_map(CFG, (0.0, 0.0))
    assert cmap.shape == (400, 400)
    cmap.mark_obstacles_world(segment((2.0, -15.0), (2.0, 12.0)))
    cmap.mark_obstacles_world(segment((-6.0, -12.0), (-6.0, 15.0)))
    planner = GlobalPlanner(GlobalPlannerConfig())
    _ = cmap.cost
    t0 = time.perf_counter()
    path = planner.plan((-15.0, 0.0), (15.0, 0.0), cmap)
    elapsed = time.perf_counter() - t0
    assert path is not None and not blocked_along(path, cmap).any()
    assert elapsed < 2.0  # typically ~0.1 s; generous for a loaded CI machine
