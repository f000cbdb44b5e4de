"""Dynamic Window Approach local planner with vectorised rollouts over a costmap (numpy only).

One control tick, as base_local_planner's TrajectoryPlannerROS with `dwa: true` does it:
1. the dynamic window: velocities reachable from the measured (v, w) within one control period at the
   acceleration limits, intersected with the velocity limits;
2. samples on a grid over the window, always including stopping (v = 0) and driving straight (w = 0);
3. rollouts at constant (v, w) over `sim_time` (closed-form unicycle arcs, all samples x steps in one array),
   each cut short once it has turned half a circle: beyond that an arc only comes back towards where it started,
   and a fast in-place rotation would alias onto a slow one (its end heading "aligned" after a full extra turn);
4. the footprint (not just the centre) looked up at every rollout pose; a rollout is rejected when it collides
   (any footprint sample on a lethal cell, or the centre on an inscribed cell) or when the robot could not brake
   to a stop at `brake_acc` before its first colliding pose (Fox et al.: v <= sqrt(2 * dist * a_brake));
5. the cost of each admissible rollout (metres, like meter_scoring):
   `path_weight * path distance of the end point + align_weight * path distance of a point heading_lookahead
   ahead of it + goal_weight * distance to go along the path from the end point + obstacle_weight_m * max
   footprint cost + speed_weight_s * (max_v_mps - v)`; the cheapest wins (ties go to the first sample, so
   planning is deterministic).
A recovery (simnav.planning.recovery) runs when no rollout is admissible or the robot has made no progress for
`stuck_timeout_s`. Every command respects the planner's velocity limits and, from a state inside them, the robot's
acceleration limits (`robot.max_acc_mps2`, `robot.max_alpha_radps2`). When the newest perception is older than
`max_perception_age_s` the planner brakes to a stop at those limits instead (simnav.planning.safety).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from simnav.config import DwaConfig, RobotConfig
from simnav.mapping.costmap import Costmap
from simnav.mapping.inflation import COST_FREE, COST_LETHAL
from simnav.planning.motion import DriveLimits, target_heading, turn_in_place, window_1d, wrap_angle
from simnav.planning.recovery import Recovery
from simnav.types import Pose2D, Twist

log = logging.getLogger(__name__)

# A measured speed below these counts as standing still: the odometry of a stopped skid-steer base jitters by a
# few mm/s and a few hundredths of a rad/s, and a robot this slow gains nothing by waiting for the window to open.
STANDSTILL_V_MPS = 0.05
STANDSTILL_W_RADPS = 0.1
# The global path is resampled to waypoints two local cells apart: path distances are then good to about a cell,
# and the (samples x waypoints) distance arrays of the scoring stay small.
PATH_SPACING_CELLS = 2
# Within this many heading lookaheads of the goal the heading point would overshoot it: alignment is dropped.
NEAR_GOAL_LOOKAHEADS = 2.0
# A turn in place that started beyond `rotate_to_path_rad` goes on until the heading error is this fraction of
# it, so the planner does not flicker between turning and driving at the threshold.
TURN_RELEASE_FRACTION = 0.5


def dynamic_window(twist: Twist, dt_s: float, limits: DriveLimits) -> tuple[float, float, float, float]:
    """Forward velocities reachable within one control period.

    Args:
        twist: the measured velocity (robot frame).
        dt_s: control period (s).
        limits: the planner's speed limits and the robot's accelerations.

    Returns:
        (v_lo, v_hi, w_lo, w_hi) in m/s and rad/s, with 0 <= v_lo <= v_hi <= max_v_mps unless the robot is
        still reversing faster than it can stop in one period.
    """
    v_lo, v_hi = window_1d(twist.v_mps, limits.acc_mps2 * dt_s, 0.0, limits.max_v_mps)
    w_lo, w_hi = window_1d(twist.w_radps, limits.alpha_radps2 * dt_s, -limits.max_w_radps, limits.max_w_radps)
    return v_lo, v_hi, w_lo, w_hi


def sample_velocities(window: tuple[float, float, float, float], cfg: DwaConfig) -> np.ndarray:
    """A (v, w) grid over the dynamic window.

    `v_samples` speeds from max(v_lo, min_v_mps) to v_hi (or over the whole window when min_v_mps is out of
    reach) plus v = 0 when reachable; `w_samples` yaw rates over [w_lo, w_hi] plus w = 0 when reachable.
    In-place rotations slower than `min_in_place_w_radps` are dropped (they barely turn a skid-steer base).

    Returns:
        (N, 2) float64 samples (v_mps, w_radps), v ascending then w ascending.
    """
    v_lo, v_hi, w_lo, w_hi = window
    start = max(v_lo, cfg.min_v_mps)
    vs = np.linspace(start, v_hi, cfg.v_samples) if start <= v_hi else np.linspace(v_lo, v_hi, cfg.v_samples)
    if v_lo <= 0.0 <= v_hi:
        vs = np.append(vs, 0.0)
    ws = np.linspace(w_lo, w_hi, cfg.w_samples)
    if w_lo <= 0.0 <= w_hi:
        ws = np.append(ws, 0.0)
    vs, ws = np.unique(vs), np.unique(ws)
    v, w = np.meshgrid(vs, ws, indexing="ij")
    samples = np.stack([v.ravel(), w.ravel()], axis=1)
    in_place = samples[:, 0] == 0.0
    too_slow = in_place & (samples[:, 1] != 0.0) & (np.abs(samples[:, 1]) < cfg.min_in_place_w_radps)
    return samples[~too_slow]


# Rollouts stop after half a turn: beyond it an arc only comes back towards where it started.
MAX_ROLLOUT_TURN_RAD = math.pi


def rollout_horizons(samples: np.ndarray, sim_time_s: float, brake_acc_mps2: float | None = None,
                     brake_alpha_radps2: float | None = None) -> np.ndarray:
    """(N,) rollout duration per sample (s).

    `sim_time_s`, or less so that no rollout turns more than half a turn, but never shorter than the time the
    robot needs to brake to a stop from that sample (when the braking limits are given), so a collision-free
    rollout always covers the stopping distance.
    """
    v, w = np.abs(samples[:, 0]), np.abs(samples[:, 1])
    horizon = MAX_ROLLOUT_TURN_RAD / np.maximum(w, 1e-9)
    if brake_acc_mps2 is not None:
        horizon = np.maximum(horizon, v / brake_acc_mps2)
    if brake_alpha_radps2 is not None:
        horizon = np.maximum(horizon, w / brake_alpha_radps2)
    return np.minimum(sim_time_s, horizon)


def rollout_steps(samples: np.ndarray, cfg: DwaConfig, limits: DriveLimits) -> int:
    """Steps per rollout so that no step moves more than `sim_granularity_m` or turns more than the angular one."""
    if len(samples) == 0:
        return 2
    horizon = rollout_horizons(samples, cfg.sim_time_s, cfg.brake_acc_mps2 or limits.acc_mps2, limits.alpha_radps2)
    dist = float((np.abs(samples[:, 0]) * horizon).max())
    turn = float((np.abs(samples[:, 1]) * horizon).max())
    n = math.ceil(max(dist / cfg.sim_granularity_m, turn / cfg.angular_sim_granularity_rad))
    return int(min(max(n, 2), cfg.max_rollout_steps))


def rollout(pose: np.ndarray, samples: np.ndarray, sim_time_s: float | np.ndarray, n_steps: int) -> np.ndarray:
    """Constant-velocity unicycle rollouts, exact arcs.

    Args:
        pose: (3,) start (x_m, y_m, yaw_rad) in the world frame.
        samples: (N, 2) (v_mps, w_radps).
        sim_time_s: horizon (s), one for all or (N,) one per sample.
        n_steps: poses after the start; step k of sample n is at time k * sim_time_s[n] / n_steps.

    Returns:
        (N, n_steps + 1, 3) float64 world poses, index 0 the start.
    """
    horizon = np.broadcast_to(np.asarray(sim_time_s, dtype=np.float64), (len(samples),))
    t = horizon[:, None] * np.linspace(0.0, 1.0, n_steps + 1)[None, :]
    v = samples[:, 0:1]
    w = samples[:, 1:2]
    x0, y0, yaw0 = (float(c) for c in pose)
    yaw = yaw0 + w * t
    straight = np.abs(w) < 1e-9
    w_safe = np.where(straight, 1.0, w)
    # Arc: x = x0 + v/w (sin(yaw) - sin(yaw0)); the straight limit is x0 + v t cos(yaw0).
    x = np.where(straight, x0 + v * t * math.cos(yaw0), x0 + v / w_safe * (np.sin(yaw) - math.sin(yaw0)))
    y = np.where(straight, y0 + v * t * math.sin(yaw0), y0 - v / w_safe * (np.cos(yaw) - math.cos(yaw0)))
    return np.stack([x, y, yaw], axis=-1)


def local_path(path: np.ndarray, robot_xy: np.ndarray, costmap: Costmap) -> tuple[np.ndarray, np.ndarray]:
    """The part of the global path the local planner follows, with the distance to go from each waypoint.

    From the waypoint nearest the robot onwards, up to the first waypoint that leaves the costmap (that last one
    inside is the local goal, as in move_base).

    Args:
        path: (K, 2) world waypoints (m).
        robot_xy: (2,) robot position (m).
        costmap: the local costmap.

    Returns:
        ((M, 2) waypoints, (M,) remaining path length to the local goal (m)).
    """
    d = np.hypot(*(path - robot_xy).T)
    nearest = int(np.argmin(d))
    ahead = path[nearest:]
    inside = costmap.in_bounds(costmap.world_to_cell(ahead))
    outside = np.flatnonzero(~inside)
    if len(outside):
        ahead = ahead[:max(int(outside[0]), 1)]
    seg = np.hypot(*np.diff(ahead, axis=0).T)
    to_go = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])
    return ahead, to_go


def densify(path: np.ndarray, spacing_m: float) -> np.ndarray:
    """Insert points so consecutive waypoints of `path` (K, 2) are at most `spacing_m` apart -> (K', 2)."""
    if len(path) < 2:
        return path
    seg = np.diff(path, axis=0)
    n = np.maximum(np.ceil(np.hypot(*seg.T) / spacing_m).astype(int), 1)
    frac = np.concatenate([np.arange(k) / k for k in n])
    starts = np.repeat(path[:-1], n, axis=0)
    out = starts + np.repeat(seg, n, axis=0) * frac[:, None]
    return np.vstack([out, path[-1:]])


@dataclass(frozen=True)
class DwaResult:
    """One tick of the local planner.

    Attributes:
        cmd: the velocity command (robot frame).
        trajectory: (T + 1, 3) world poses of the chosen rollout (the recovery's motion during a recovery).
        cost: its cost (inf when nothing was admissible).
        n_samples: velocity samples evaluated.
        n_admissible: samples that neither collide nor fail the braking test.
        recovery: "" in normal operation, else the active recovery phase: "rotate" or "backup".
        goal_reached: whether the robot is within `xy_goal_tolerance_m` of the goal (it is braking to a stop).
        mode: "drive" (DWA sampling), "turn" (turning in place toward a path far off the heading; no samples),
            "recovery", "goal" or "stale" (perception too old: braking to a stop).
        samples: (N, 2) the (v, w) samples.
        sample_costs: (N,) their costs, inf for the inadmissible ones.
    """

    cmd: Twist
    trajectory: np.ndarray
    cost: float
    n_samples: int
    n_admissible: int
    recovery: str = ""
    goal_reached: bool = False
    mode: str = "drive"
    samples: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    sample_costs: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True)
class _Scored:
    samples: np.ndarray
    trajectories: np.ndarray
    costs: np.ndarray
    n_admissible: int
    best: int


class DwaPlanner:
    """The DWA local planner with its recovery behaviour; `plan` is called once per control tick."""

    def __init__(self, cfg: DwaConfig, robot: RobotConfig, max_perception_age_s: float = math.inf) -> None:
        """A planner in normal (not recovering) mode.

        Args:
            cfg: the planner's settings.
            robot: the robot it drives; its acceleration limits size the dynamic window.
            max_perception_age_s: `plan` brakes to a stop when told perception is older than this (s); the
                agent passes `simnav.planning.safety.max_perception_age_s(cfg)`. Infinite: never.
        """
        self.cfg = cfg
        self.max_perception_age_s = max_perception_age_s
        self.limits = DriveLimits.of(cfg, robot)
        self.recovery = Recovery(cfg, self.limits, self._unknown_cost)
        self.reset()

    def reset(self) -> None:
        """Forget progress tracking and any recovery in progress (e.g. for a new goal)."""
        self.recovery.reset()
        self._turning = False

    @property
    def recoveries(self) -> int:
        """Recoveries started since the last reset."""
        return self.recovery.recoveries

    @property
    def brake_acc_mps2(self) -> float:
        """Deceleration assumed by the braking admissibility test (m/s^2)."""
        return self.limits.brake_acc_mps2

    @property
    def _unknown_cost(self) -> int:
        return COST_LETHAL if self.cfg.unknown_is_obstacle else COST_FREE

    # ------------------------------------------------------------------ the tick

    def plan(self, pose: Pose2D, twist: Twist, path: np.ndarray | None, goal_xy: np.ndarray | tuple[float, float],
             costmap: Costmap, dt_s: float, perception_age_s: float = 0.0) -> DwaResult:
        """Choose the velocity command for the next control period.

        Args:
            pose: robot pose in the world (odometry) frame.
            twist: measured robot velocity.
            path: (K, 2) global path in the world frame (m); None (no global path) follows the straight line to
                the goal.
            goal_xy: (2,) goal position (m, world).
            costmap: local costmap in the same frame.
            dt_s: control period (s): the time the command will be held, which sizes the dynamic window.
            perception_age_s: how old the newest perceived frame (the costmap's latest update) is (s); beyond
                `max_perception_age_s` the command brakes toward a stop at the acceleration limits (mode
                "stale"), leaving the recovery and progress state as it was.

        Returns:
            The command and diagnostics.
        """
        if dt_s <= 0:
            raise ValueError(f"dt_s must be positive, got {dt_s}")
        cfg, limits = self.cfg, self.limits
        xy = np.array([pose.x_m, pose.y_m])
        p0 = np.array([pose.x_m, pose.y_m, pose.yaw_rad])
        if perception_age_s > self.max_perception_age_s:
            return DwaResult(limits.toward(twist, 0.0, 0.0, dt_s), p0[None, :], math.inf, 0, 0, mode="stale")
        goal = np.asarray(goal_xy, dtype=np.float64)[:2]
        if np.hypot(*(goal - xy)) <= cfg.xy_goal_tolerance_m:
            self.reset()
            return DwaResult(limits.toward(twist, 0.0, 0.0, dt_s), p0[None, :], 0.0, 0, 0, goal_reached=True,
                             mode="goal")

        if path is None or len(path) < 2:
            path = np.stack([xy, goal])
        waypoints, to_go = local_path(densify(np.asarray(path, dtype=np.float64),
                                              costmap.resolution_m * PATH_SPACING_CELLS), xy, costmap)
        recovery = self.recovery
        recovery.track_progress(xy, dt_s)

        if not recovery.active:
            # Turn in place first when the path lies far off the heading (with hysteresis), as a skid-steer base
            # does best; DWA takes over when aligned or when the turn is blocked.
            heading = target_heading(p0, waypoints, goal, cfg.turn_target_m)
            heading_error = float(wrap_angle(heading - p0[2]))
            if abs(heading_error) > cfg.rotate_to_path_rad:
                self._turning = True
            elif abs(heading_error) <= cfg.rotate_to_path_rad * TURN_RELEASE_FRACTION:
                self._turning = False
            if self._turning:
                cmd, traj = turn_in_place(p0, twist, heading_error, costmap, limits, self._unknown_cost, dt_s)
                if cmd is not None:
                    return DwaResult(cmd, traj, 0.0, 0, 0, mode="turn")
                self._turning = False
            scored = self._score(p0, twist, waypoints, to_go, costmap, dt_s,
                                 near_goal=to_go[0] < NEAR_GOAL_LOOKAHEADS * cfg.heading_lookahead_m)
            best = scored.best
            v, w = (float(c) for c in scored.samples[best])
            # Standing still is the best the window offers: nothing better will come by waiting.
            parked = (v == 0.0 and w == 0.0 and abs(twist.v_mps) < STANDSTILL_V_MPS
                      and abs(twist.w_radps) < STANDSTILL_W_RADPS)
            stuck = recovery.stuck
            if scored.n_admissible and not stuck and not parked:
                return DwaResult(limits.toward(twist, v, w, dt_s), scored.trajectories[best],
                                 float(scored.costs[best]), len(scored.samples), scored.n_admissible,
                                 samples=scored.samples, sample_costs=scored.costs)
            why = "no admissible trajectory" if not scored.n_admissible else "stuck" if stuck else "blocked"
            log.info("dwa: %s; starting recovery", why)
            recovery.start(xy)
            n_samples, n_admissible = len(scored.samples), scored.n_admissible
        else:
            n_samples, n_admissible = 0, 0
        cmd, traj, phase = recovery.step(p0, twist, waypoints, goal, costmap, dt_s)
        return DwaResult(cmd, traj, math.inf, n_samples, n_admissible, recovery=phase, mode="recovery")

    # ------------------------------------------------------------------ scoring

    def _score(self, p0: np.ndarray, twist: Twist, waypoints: np.ndarray, to_go: np.ndarray, costmap: Costmap,
               dt_s: float, near_goal: bool) -> _Scored:
        cfg, limits = self.cfg, self.limits
        samples = sample_velocities(dynamic_window(twist, dt_s, limits), cfg)
        steps = rollout_steps(samples, cfg, limits)
        horizon = rollout_horizons(samples, cfg.sim_time_s, self.brake_acc_mps2, limits.alpha_radps2)
        traj = rollout(p0, samples, horizon, steps)
        fp_cost, collides = costmap.footprint_check(traj, self._unknown_cost)
        admissible = self._admissible(samples, horizon, traj, collides, costmap)

        end = traj[:, -1, :2]
        heading = np.stack([np.cos(traj[:, -1, 2]), np.sin(traj[:, -1, 2])], axis=1)
        front = end + cfg.heading_lookahead_m * heading
        d_end = np.hypot(end[:, None, 0] - waypoints[None, :, 0], end[:, None, 1] - waypoints[None, :, 1])
        d_front = np.hypot(front[:, None, 0] - waypoints[None, :, 0], front[:, None, 1] - waypoints[None, :, 1])
        path_dist = d_end.min(axis=1)
        # Distance to go: to some waypoint, then along the path; the min over waypoints follows the path's shape.
        goal_dist = (d_end + to_go[None, :]).min(axis=1)
        # Near the goal the heading point overshoots it and would hold the robot back; drop the alignment there.
        align = 0.0 if near_goal else cfg.align_weight
        occ = fp_cost.max(axis=1).astype(np.float64)
        cost = (cfg.path_weight * path_dist + align * d_front.min(axis=1) + cfg.goal_weight * goal_dist
                + cfg.obstacle_weight_m * occ + cfg.speed_weight_s * (cfg.max_v_mps - samples[:, 0]))
        cost = np.where(admissible, cost, np.inf)
        return _Scored(samples, traj, cost, int(admissible.sum()), self._select(samples, cost))
    @staticmethod
    def _select(samples: np.ndarray, cost: np.ndarray) -> int:
        """Index of the sample to drive: the cheapest admissible one of the first tier that has one.

        Tiers: driving (v != 0), turning in place, stopping. Turning in place and stopping never compete with
        driving on cost: beside obstacles every
        moving rollout pays some footprint cost that a robot standing still does not, so they would always win
        and the robot would never enter a narrow passage (move_base avoids the same trap with its oscillation
        flags).
        """
        moving = samples[:, 0] != 0.0
        in_place = ~moving & (samples[:, 1] != 0.0)
        stop = ~moving & ~in_place
        for tier in (moving, in_place, stop):
            masked = np.where(tier, cost, np.inf)
            if np.isfinite(masked).any():
                return int(np.argmin(masked))
        return int(np.flatnonzero(stop)[0]) if stop.any() else 0

    def _admissible(self, samples: np.ndarray, horizon: np.ndarray, traj: np.ndarray, collides: np.ndarray,
                    costmap: Costmap) -> np.ndarray:
        """Which rollouts may be driven: collision rules plus the braking test.

        When the robot already overlaps an obstacle (a noisy cell, a brush), every rollout "collides" at its
        start; then a rollout is admissible only if it never adds lethal footprint samples and ends with fewer,
        so the planner can still steer out.
        """
        cfg = self.cfg
        n_steps = traj.shape[1] - 1
        if collides[0, 0]:
            counts = self._lethal_counts(traj, costmap)
            return (counts.max(axis=1) <= counts[:, 0]) & (counts[:, -1] < counts[:, 0])
        hit = collides[:, 1:]
        any_hit = hit.any(axis=1)
        # hit[:, j] is pose j + 1, so poses 0..j are free: the robot may travel for j steps.
        first = np.where(any_hit, hit.argmax(axis=1), n_steps)
        free_t = first * horizon / n_steps
        # Must stop before the first colliding pose, at the braking limits (Fox et al.'s admissible velocities).
        can_brake = ((samples[:, 0] ** 2 <= 2.0 * self.brake_acc_mps2 * np.abs(samples[:, 0]) * free_t + 1e-12)
                     & (samples[:, 1] ** 2 <= 2.0 * self.limits.alpha_radps2 * np.abs(samples[:, 1]) * free_t + 1e-12))
        can_brake |= ~any_hit
        if cfg.reject_any_collision:
            return ~any_hit & can_brake
        return can_brake

    def _lethal_counts(self, traj: np.ndarray, costmap: Costmap) -> np.ndarray:
        pts = costmap.footprint.place(traj)
        costs = costmap.cost_at(pts, unknown_cost=self._unknown_cost)
        return (costs == COST_LETHAL).sum(axis=-1)
