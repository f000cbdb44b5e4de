"""Run one closed-loop trial: render -> agent -> delayed command -> physics, logging every control tick.

Timing model. Control ticks fall on multiples of the control period. At a tick the robot renders a frame and
the agent computes a command; the command takes effect after the latency model's delay (by default the
measured wall time of perception + planning), and until then the previous command stays on. An agent that
is still busy when the next tick comes skips that tick (the frame is dropped), as a real compute-bound robot
does. Physics runs at an integer multiple of the control rate.
"""

from __future__ import annotations

import json
import logging
import math
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p
from tqdm import tqdm

from simnav.config import SimnavConfig, save_config
from simnav.errors import PoseError
from simnav.io import atomic_write_bytes
from simnav.sim.scene import Scene, check_pose_in_bounds, open_scene
from simnav.sim.world_sources import resolve_world
from simnav.sim.world_spec import WorldSpec
from simnav.trials.agent import Agent, load_agent
from simnav.trials.latency import CommandSchedule, command_delay_s
from simnav.trials.metrics import TrialSummary, polyline_length, trial_metrics
from simnav.trials.plots import ground_truth_grid, plot_compute, plot_trajectory
from simnav.trials.records import StepRecord, StepWriter
from simnav.trials.shortest_path import shortest_path_length
from simnav.trials.video import TrialVideo
from simnav.types import CollisionEvent, Pose2D

log = logging.getLogger(__name__)

# Outer footprint of the Jackal-like robot (m), fenders included: clearance is measured from its outline.
FOOTPRINT_LENGTH_M = 0.51
FOOTPRINT_WIDTH_M = 0.43


def footprint_outline(length_m: float = FOOTPRINT_LENGTH_M, width_m: float = FOOTPRINT_WIDTH_M,
                      spacing_m: float = 0.05) -> np.ndarray:
    """Points (N, 2) on the outline of the robot's rectangular footprint, robot frame (m)."""
    hl, hw = length_m / 2, width_m / 2
    nx, ny = max(2, math.ceil(length_m / spacing_m) + 1), max(2, math.ceil(width_m / spacing_m) + 1)
    xs, ys = np.linspace(-hl, hl, nx), np.linspace(-hw, hw, ny)
    return np.concatenate([np.stack([xs, np.full(nx, hw)], 1), np.stack([xs, np.full(nx, -hw)], 1),
                           np.stack([np.full(ny, hl), ys], 1), np.stack([np.full(ny, -hl), ys], 1)])


def transform_xy(points_robot: np.ndarray, pose: Pose2D) -> np.ndarray:
    """Robot-frame planar points (N, 2) -> world frame."""
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    rotation = np.array([[c, -s], [s, c]])
    return points_robot @ rotation.T + np.array([pose.x_m, pose.y_m])


@dataclass
class TrialResult:
    """Where a trial wrote its outputs and what it measured."""

    out_dir: Path
    metrics: dict[str, object]


def validate_goal(spec: WorldSpec, goal_xy: tuple[float, float]) -> None:
    """Raise PoseError when the goal is outside the world bounds (the obstacle check needs the built world)."""
    check_pose_in_bounds(spec, Pose2D(goal_xy[0], goal_xy[1], 0.0))


class _TrialLoop:
    """State of one running trial (kept out of run_trial so each step reads on its own)."""

    def __init__(self, scene: Scene, agent: Agent, cfg: SimnavConfig, writer: StepWriter,
                 video: TrialVideo | None) -> None:
        self.scene, self.agent, self.cfg, self.writer, self.video = scene, agent, cfg, writer, video
        spec = scene.world.spec
        self.goal = np.asarray(spec.goal_xy, dtype=float)
        self.tolerance = cfg.trial.goal_tolerance_m or spec.goal_tolerance_m
        self.timeout = cfg.trial.timeout_s or spec.timeout_s
        self.dt = 1.0 / cfg.physics.rate_hz
        self.steps_per_tick = cfg.trial.physics_steps_per_tick(cfg.physics.rate_hz)
        self.outline = footprint_outline()
        self.schedule = CommandSchedule()
        self.records: list[StepRecord] = []
        self.events: list[CollisionEvent] = []
        self.events_since_tick: list[CollisionEvent] = []
        self.step = 0
        self.next_tick_step = 0
        self.tick = 0
        self.time_in_contact = 0.0
        self.physics_s_since_tick = 0.0
        self.path_length = 0.0
        self.start = scene.robot.odometry(0.0).pose
        self.last_xy = np.array([self.start.x_m, self.start.y_m])
        self.motion_start: float | None = None
        self.goal_time: float | None = None
        self.best_goal_distance = math.inf
        self.last_progress_time = 0.0

    @property
    def now(self) -> float:
        return self.step * self.dt

    def control_tick(self) -> None:
        """Render, ask the agent, schedule its command after the latency, log the tick."""
        scene, now = self.scene, self.now
        scene.time_s = now
        odometry = scene.robot.odometry(now)
        t0 = time.perf_counter()
        frame = scene.render()
        render_ms = (time.perf_counter() - t0) * 1e3
        t1 = time.perf_counter()
        result = self.agent.act(frame, odometry)
        compute_s = time.perf_counter() - t1
        delay = command_delay_s(self.cfg.trial, compute_s)
        self.schedule.submit(now + delay, result.twist)
        # The agent is busy until its command is out; ticks that fall inside are skipped.
        busy_steps = math.ceil((delay - 1e-9) / self.dt) if delay > 0 else 0
        ticks_ahead = max(1, math.ceil(busy_steps / self.steps_per_tick))
        self.next_tick_step = self.step + ticks_ahead * self.steps_per_tick
        pose = odometry.pose
        clearance = float(scene.world.distance_xy(transform_xy(self.outline, pose)).min())
        record = StepRecord(
            tick=self.tick, time_s=now, x_m=pose.x_m, y_m=pose.y_m, yaw_rad=pose.yaw_rad,
            cmd_v_mps=result.twist.v_mps, cmd_w_radps=result.twist.w_radps,
            meas_v_mps=odometry.twist.v_mps, meas_w_radps=odometry.twist.w_radps,
            collisions=len(self.events_since_tick),
            contact_bodies=";".join(sorted({scene.world.body_names.get(b, str(b))
                                            for b in scene.collisions.contact_bodies})),
            in_contact=scene.collisions.in_contact, clearance_m=clearance,
            goal_distance_m=float(np.linalg.norm(self.goal - [pose.x_m, pose.y_m])),
            level=result.perception.level, perception_ms=result.perception.total_ms,
            macs=int(result.perception.macs),
            active_voxels=";".join(str(v) for v in result.perception.active_voxels),
            mapping_ms=result.mapping_ms, planner_ms=result.planner_ms, render_ms=render_ms,
            physics_ms=self.physics_s_since_tick * 1e3, latency_s=delay, recovery=result.recovery)
        self.physics_s_since_tick = 0.0
        self.records.append(record)
        self.writer.write(record)
        self.events_since_tick = []
        if self.video is not None:
            costmap_image = getattr(self.agent, "costmap_image", None)
            self.video.add(frame.left_rgb, costmap_image() if callable(costmap_image) else None, pose)
        self.tick += 1

    def physics_step(self) -> str | None:
        """Advance physics by one step; return an outcome when the trial ends here."""
        scene = self.scene
        t0 = time.perf_counter()
        scene.robot.set_command(self.schedule.advance(self.now))
        scene.robot.apply_control()
        p.stepSimulation(physicsClientId=scene.client)
        self.physics_s_since_tick += time.perf_counter() - t0
        self.step += 1
        now = self.now
        new_events = scene.collisions.update(now)
        self.events.extend(new_events)
        self.events_since_tick.extend(new_events)
        if scene.collisions.in_contact:
            self.time_in_contact += self.dt
        x, y, _ = p.getBasePositionAndOrientation(scene.robot.body_id, physicsClientId=scene.client)[0]
        xy = np.array([x, y])
        self.path_length += float(np.linalg.norm(xy - self.last_xy))
        self.last_xy = xy
        if self.motion_start is None and np.linalg.norm(xy - [self.start.x_m, self.start.y_m]) >= \
                self.cfg.trial.motion_start_m:
            self.motion_start = now
        goal_distance = float(np.linalg.norm(self.goal - xy))
        if goal_distance <= self.tolerance:
            self.goal_time = now
            return "goal"
        if new_events and self.cfg.trial.end_on_collision:
            return "collision"
        if goal_distance < self.best_goal_distance - self.cfg.trial.stuck_progress_m:
            self.best_goal_distance = goal_distance
            self.last_progress_time = now
        if now - self.last_progress_time >= self.cfg.trial.stuck_time_s:
            return "stuck"
        if now >= self.timeout:
            return "timeout"
        return None

    def run(self, progress: tqdm | None) -> str:
        """Step until an outcome."""
        while True:
            if self.step >= self.next_tick_step:
                self.control_tick()
                if progress is not None:
                    progress.update(max(0, int(self.now) - progress.n))
            outcome = self.physics_step()
            if outcome is not None:
                return outcome


def run_trial(world: str | WorldSpec, cfg: SimnavConfig, out_dir: Path | str, video: bool = False,
              agent: Agent | None = None) -> TrialResult:
    """Run one closed-loop trial and write its outputs.

    Bad input (unknown world, agent, backend or policy; a goal outside the world or inside an obstacle; rates
    that do not divide) raises before anything is written. Once running, an exception in the agent or the
    simulator ends the trial as outcome `error`, with the logs so far kept.

    Args:
        world: world source or resolved spec; its start, goal, tolerance and timeout are used.
        cfg: resolved configuration.
        out_dir: the trial's output folder: config.yaml, steps.csv, metrics.json, trajectory.png, compute.png
            and, with `video`, trial.mp4.
        video: also write trial.mp4 (left image | costmap | top-down view).
        agent: an agent object; by default the one `cfg.trial.agent` names.

    Returns:
        The output folder and the metrics.
    """
    out_dir = Path(out_dir)
    spec = resolve_world(world) if isinstance(world, str) else world
    cfg.trial.physics_steps_per_tick(cfg.physics.rate_hz)
    validate_goal(spec, spec.goal_xy)
    agent = agent if agent is not None else load_agent(cfg.trial.agent, cfg)
    with open_scene(spec, cfg) as scene:
        if scene.world.distance_xy(np.asarray([spec.goal_xy], dtype=float))[0] <= 0.0:
            raise PoseError(f"goal {spec.goal_xy} of world '{spec.name}' lies inside an obstacle; move the goal")
        obstacles, extent = ground_truth_grid(scene.world.distance_xy, spec.bounds_xy)
        out_dir.mkdir(parents=True, exist_ok=True)
        save_config(cfg, out_dir / "config.yaml")
        writer = StepWriter(out_dir / "steps.csv")
        clip = TrialVideo(out_dir / "trial.mp4", cfg.trial.control_rate_hz, obstacles, extent) if video else None
        loop = _TrialLoop(scene, agent, cfg, writer, clip)
        agent.reset(loop.start, spec.goal_xy)
        message = ""
        wall_start = time.perf_counter()
        timeout = loop.timeout
        with tqdm(total=math.ceil(timeout), unit="sim s", disable=not cfg.trial.progress, leave=False,
                  desc=f"trial {spec.name}", mininterval=1.0) as progress:
            try:
                outcome = loop.run(progress)
            except Exception as exc:  # noqa: BLE001 - any failure inside the loop is the trial's outcome
                outcome, message = "error", f"{type(exc).__name__}: {exc}"
                (out_dir / "error.txt").write_text(traceback.format_exc())
                log.warning("trial %s ended in error: %s", spec.name, message)
        wall_s = time.perf_counter() - wall_start
        writer.close()
        if clip is not None:
            clip.close()
        shortest = shortest_path_length(obstacles, extent, spec.start, spec.goal_xy, spec.goal_tolerance_m)
    reference = polyline_length(np.asarray(spec.reference_path_xy)) if spec.reference_path_xy else None
    summary = TrialSummary(outcome=outcome, message=message, sim_time_s=loop.now, wall_time_s=wall_s,
                           motion_start_s=loop.motion_start, goal_time_s=loop.goal_time,
                           time_in_contact_s=loop.time_in_contact, collision_events=tuple(loop.events),
                           shortest_path_m=shortest, reference_path_m=reference, path_length_m=loop.path_length)
    metrics = trial_metrics(loop.records, summary)
    metrics["world"] = spec.name
    metrics["perception"] = cfg.perception.backend
    metrics["early_exit"] = cfg.early_exit.policy
    metrics["seed"] = cfg.seed
    atomic_write_bytes(out_dir / "metrics.json", json.dumps(metrics, indent=2).encode())
    title = f"{spec.name}: {outcome}, {len(loop.events)} collisions, {loop.now:.1f} s"
    plot_trajectory(out_dir / "trajectory.png", loop.records, obstacles, extent, spec.start, spec.goal_xy,
                    loop.tolerance, loop.events, title,
                    np.asarray(spec.reference_path_xy) if spec.reference_path_xy else None)
    plot_compute(out_dir / "compute.png", loop.records, f"{spec.name}: {cfg.perception.backend}, "
                                                         f"early exit {cfg.early_exit.policy}")
    return TrialResult(out_dir, metrics)
