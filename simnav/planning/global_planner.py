"""Global grid planner: 8-connected A* over a costmap, giving the local planner its path (move_base's navfn role).

Cells that are lethal or inscribed are blocked (the robot centre there puts its footprint on an obstacle);
unknown cells are free, so the robot plans optimistically through what it has not seen yet and replans when it
sees more. A step into a cell costs its length times `1 + cost_factor * cost / 252`, so paths keep away from
obstacles where there is room, as navfn's `neutral + factor * cost` does.

The search is a heapq A* over flat indices of a grid padded by one blocked cell, with the eight neighbour
offsets precomputed, so the inner loop does no bounds tests; diagonal steps may not cut a blocked corner.
"""

from __future__ import annotations

import heapq
import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from simnav.config import GlobalPlannerConfig
from simnav.mapping.costmap import Costmap
from simnav.mapping.inflation import COST_INSCRIBED, COST_LETHAL, COST_UNKNOWN, MAX_INFLATED_COST

log = logging.getLogger(__name__)

_SQRT2 = math.sqrt(2.0)


def astar(blocked: np.ndarray, weight: np.ndarray, start: tuple[int, int], goal: tuple[int, int],
          max_expansions: int = 1_000_000) -> np.ndarray | None:
    """Cheapest 8-connected cell path on a grid.

    Args:
        blocked: (nx, ny) bool cells that may not be entered (the start may be blocked; it is left, not entered).
        weight: (nx, ny) float step-cost multiplier (>= 1) of entering each cell.
        start: (ix, iy) start cell.
        goal: (ix, iy) goal cell.
        max_expansions: give up after expanding this many cells.

    Returns:
        (K, 2) int64 cells from start to goal inclusive, or None if the goal cannot be reached.
    """
    nx, ny = blocked.shape
    w = ny + 2
    pad_blocked = np.ones((nx + 2, ny + 2), dtype=bool)
    pad_blocked[1:-1, 1:-1] = blocked
    pad_weight = np.ones((nx + 2, ny + 2))
    pad_weight[1:-1, 1:-1] = weight
    s = (start[0] + 1) * w + start[1] + 1
    g = (goal[0] + 1) * w + goal[1] + 1
    if pad_blocked.flat[g]:
        return None
    # Octile distance to the goal: admissible because every weight is at least 1.
    ix, iy = np.meshgrid(np.arange(nx + 2), np.arange(ny + 2), indexing="ij")
    dx, dy = np.abs(ix - (goal[0] + 1)), np.abs(iy - (goal[1] + 1))
    h = (np.maximum(dx, dy) + (_SQRT2 - 1.0) * np.minimum(dx, dy)).ravel().tolist()
    blk = pad_blocked.ravel().tolist()
    wt = pad_weight.ravel().tolist()
    # (offset, step length, orthogonal offsets a diagonal must not cut through).
    neighbours = [(w, 1.0, 0, 0), (-w, 1.0, 0, 0), (1, 1.0, 0, 0), (-1, 1.0, 0, 0),
                  (w + 1, _SQRT2, w, 1), (w - 1, _SQRT2, w, -1), (-w + 1, _SQRT2, -w, 1), (-w - 1, _SQRT2, -w, -1)]
    inf = math.inf
    cost_to = {s: 0.0}
    parent = {s: -1}
    closed = bytearray(len(blk))
    heap = [(h[s], s)]
    expansions = 0
    found = False
    while heap:
        _, n = heapq.heappop(heap)
        if closed[n]:
            continue
        if n == g:
            found = True
            break
        closed[n] = 1
        expansions += 1
        if expansions > max_expansions:
            break
        gn = cost_to[n]
        for off, step, o1, o2 in neighbours:
            m = n + off
            if blk[m] or closed[m]:
                continue
            if o1 and (blk[n + o1] or blk[n + o2]):
                continue
            ng = gn + step * wt[m]
            if ng < cost_to.get(m, inf):
                cost_to[m] = ng
                parent[m] = n
                heapq.heappush(heap, (ng + h[m], m))
    if not found:
        return None
    cells = []
    n = g
    while n != -1:
        cells.append(divmod(n, w))
        n = parent[n]
    return np.array(cells[::-1], dtype=np.int64) - 1


@dataclass(frozen=True)
class PlanResult:
    """The global planner's answer for one tick.

    Attributes:
        path: (K, 2) world-frame waypoints (m) from the robot to the goal, or None when no path exists.
        replanned: whether a new search ran this tick.
        plan_ms: wall time of that search (ms); 0 when none ran.
        reason: why it replanned: "first", "timer", "blocked", "deviated", "goal" or "" when it did not.
    """

    path: np.ndarray | None
    replanned: bool
    plan_ms: float
    reason: str


class GlobalPlanner:
    """A* over a costmap, with move_base-like replanning (on a timer, when blocked, when the robot leaves it)."""

    def __init__(self, cfg: GlobalPlannerConfig) -> None:
        """Create a planner with no path yet."""
        self.cfg = cfg
        self.path: np.ndarray | None = None
        self._goal: np.ndarray | None = None
        self._last_plan_s = -math.inf

    def reset(self) -> None:
        """Forget the current path."""
        self.path = None
        self._goal = None
        self._last_plan_s = -math.inf

    def plan(self, start_xy: np.ndarray | tuple[float, float], goal_xy: np.ndarray | tuple[float, float],
             costmap: Costmap) -> np.ndarray | None:
        """Search a path from `start_xy` to `goal_xy` (m, world) over `costmap`.

        A start inside the inscribed zone (the robot brushed an obstacle) may leave through inscribed cells near
        it; a blocked goal moves to the nearest free cell within `goal_search_radius_m`.

        Returns:
            (K, 2) world waypoints: the exact start, the cell centres between, the exact goal (or the free cell
            that replaced a blocked goal). None when no path exists or an end lies outside the map.
        """
        start_xy = np.asarray(start_xy, dtype=np.float64)[:2]
        goal_xy = np.asarray(goal_xy, dtype=np.float64)[:2]
        start = costmap.world_to_cell(start_xy)
        goal = costmap.world_to_cell(goal_xy)
        if not costmap.in_bounds(start) or not costmap.in_bounds(goal):
            log.warning("global planner: start %s or goal %s outside the costmap", start_xy, goal_xy)
            return None
        cost = costmap.cost
        blocked = (cost == COST_LETHAL) | (cost == COST_INSCRIBED)
        if blocked[tuple(start)]:
            centres = costmap.cell_centres()
            near_start = np.hypot(*(centres - start_xy).transpose(2, 0, 1)) <= (
                costmap.inscribed_radius_m + costmap.resolution_m)
            blocked = blocked & ~(near_start & (cost == COST_INSCRIBED))
        exact_goal = True
        if blocked[tuple(goal)]:
            free_goal = self._nearest_free(blocked, costmap.cell_centres(), goal_xy)
            if free_goal is None:
                return None
            goal, exact_goal = free_goal, False
        inflated = np.where(cost <= MAX_INFLATED_COST, cost, 0).astype(np.float64)
        weight = 1.0 + self.cfg.cost_factor * inflated / MAX_INFLATED_COST
        cells = astar(blocked, weight, (int(start[0]), int(start[1])), (int(goal[0]), int(goal[1])),
                      self.cfg.max_expansions)
        if cells is None:
            return None
        path = costmap.cell_to_world(cells)
        path[0] = start_xy
        if exact_goal:
            path[-1] = goal_xy
        return path

    def _nearest_free(self, blocked: np.ndarray, centres: np.ndarray, goal_xy: np.ndarray) -> np.ndarray | None:
        dist = np.hypot(*(centres - goal_xy).transpose(2, 0, 1))
        dist[blocked | (dist > self.cfg.goal_search_radius_m)] = np.inf
        best = np.unravel_index(np.argmin(dist), dist.shape)
        if not np.isfinite(dist[best]):
            return None
        return np.array(best, dtype=np.int64)

    def needs_replan(self, path: np.ndarray | None, costmap: Costmap,
                     robot_xy: np.ndarray | tuple[float, float] | None = None) -> bool:
        """Whether `path` is no longer usable.

        True when there is no path, when a waypoint ahead of the robot lies on a lethal or inscribed cell of
        `costmap` (unknown and off-map waypoints are fine), or when the robot is farther than `max_deviation_m`
        from the path. Waypoints within the footprint's inscribed radius of the robot are not tested: a robot
        that brushed an obstacle would otherwise replan on every tick.

        Args:
            path: (K, 2) world waypoints (m) or None.
            costmap: the map to test against (local or global).
            robot_xy: the robot's world position (m); None skips the deviation test and tests every waypoint.
        """
        if path is None or len(path) == 0:
            return True
        ahead = path
        if robot_xy is not None:
            d = np.hypot(*(path - np.asarray(robot_xy, dtype=np.float64)[:2]).T)
            nearest = int(np.argmin(d))
            if d[nearest] > self.cfg.max_deviation_m:
                return True
            ahead = path[nearest:][d[nearest:] > costmap.inscribed_radius_m + costmap.resolution_m]
        if len(ahead) == 0:
            return False
        cost = costmap.cost_at(ahead, unknown_cost=COST_UNKNOWN)
        return bool(np.any((cost == COST_LETHAL) | (cost == COST_INSCRIBED)))

    def update(self, robot_xy: np.ndarray | tuple[float, float], goal_xy: np.ndarray | tuple[float, float],
               costmap: Costmap, time_s: float, check_costmaps: tuple[Costmap, ...] = ()) -> PlanResult:
        """Keep a valid path: replan on the first call, a new goal, the timer, a blocked path or a deviation.

        Args:
            robot_xy: the robot's world position (m).
            goal_xy: the goal (m, world).
            costmap: the map to plan on (usually the global one).
            time_s: the current (simulated) time (s), for the replanning timer.
            check_costmaps: further maps the path must stay clear in (e.g. the finer local costmap).

        Returns:
            The path (the previous one when no replan was due) and whether and why a search ran.
        """
        goal = np.asarray(goal_xy, dtype=np.float64)[:2]
        reason = ""
        if self.path is None or self._goal is None:
            reason = "first"
        elif not np.allclose(goal, self._goal):
            reason = "goal"
        elif time_s - self._last_plan_s >= self.cfg.replan_period_s:
            reason = "timer"
        elif self.needs_replan(self.path, costmap, robot_xy):
            reason = "deviated" if self._deviated(robot_xy) else "blocked"
        elif any(self.needs_replan(self.path, c, robot_xy) for c in check_costmaps):
            reason = "blocked"
        if not reason:
            return PlanResult(self.path, False, 0.0, "")
        t0 = time.perf_counter()
        self.path = self.plan(robot_xy, goal, costmap)
        ms = (time.perf_counter() - t0) * 1e3
        self._goal = goal
        self._last_plan_s = time_s
        if self.path is None:
            log.info("global planner: no path to %s (%s)", goal, reason)
        return PlanResult(self.path, True, ms, reason)

    def _deviated(self, robot_xy: np.ndarray | tuple[float, float]) -> bool:
        if self.path is None:
            return False
        d = np.hypot(*(self.path - np.asarray(robot_xy, dtype=np.float64)[:2]).T)
        return bool(d.min() > self.cfg.max_deviation_m)
