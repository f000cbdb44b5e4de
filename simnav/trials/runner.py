"""Run one closed-loop trial and write its outputs (the loop itself is simnav.trials.loop)."""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import gc
import json
import logging
import math
import signal
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from simnav.agents.base import Agent
from simnav.agents.loading import load_agent
from simnav.config import SimnavConfig, save_config
from simnav.errors import PluginError, PoseError
from simnav.io import atomic_write_bytes, check_replaceable, replaced_output_dir
from simnav.sim.scene import check_pose_in_bounds, open_scene
from simnav.sim.world_sources import resolve_world
from simnav.sim.world_spec import WorldSpec
from simnav.trials.latency import LatencyModel
from simnav.trials.loop import TrialLoop
from simnav.trials.metrics import TrialLabels, TrialMetrics, trial_metrics
from simnav.trials.plots import plot_compute, plot_trajectory
from simnav.trials.records import StepWriter
from simnav.trials.shortest_path import ground_truth_grid, shortest_path_length
from simnav.trials.video import TrialVideo
from simnav.types import Pose2D

log = logging.getLogger(__name__)

#: What a trial writes (error.txt when it ended in error or a sweep recorded its failure, trial.mp4 with video);
#: its folder holds these and nothing else (it is replaced whole).
TRIAL_FILES = ("config.yaml", "steps.csv", "metrics.json", "trajectory.png", "compute.png", "trial.mp4", "error.txt")


@dataclass
class TrialResult:
    """Where a trial wrote its outputs and what it measured."""

    out_dir: Path
    metrics: TrialMetrics


def validate_goal(spec: WorldSpec, goal_xy: tuple[float, float]) -> None:
    """Raise PoseError when the goal is outside the world bounds (the obstacle check needs the built world)."""
    check_pose_in_bounds(spec, Pose2D(goal_xy[0], goal_xy[1], 0.0))


def run_trial(world: str | WorldSpec, cfg: SimnavConfig, out_dir: Path | str, video: bool = False,
              agent: Agent | None = None) -> TrialResult:
    """Run one closed-loop trial and write its outputs.

    Bad input (unknown world, agent, backend or policy; a goal outside the world or inside an obstacle; rates
    that do not divide) raises before anything is written. Once running, an exception in the agent or the
    simulator ends the trial as outcome `error`, with the logs so far kept; a perception plug-in that fails or
    breaks its protocol (PluginError) is bad input instead: it raises, and the folder is left as it was.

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
    out_dir = check_replaceable(out_dir, TRIAL_FILES, "trial")
    spec = resolve_world(world) if isinstance(world, str) else world
    cfg.trial.physics_steps_per_tick(cfg.physics.rate_hz)
    validate_goal(spec, spec.goal_xy)
    LatencyModel(cfg)  # an unknown device profile, or one without this perception, is refused before any output
    agent = agent if agent is not None else load_agent(cfg.trial.agent, cfg)
    # The folder holds one run: built aside and swapped in whole when complete, so an interrupted run leaves the
    # previous one (or nothing) and never a mix of two.
    with replaced_output_dir(out_dir) as work_dir:
        metrics = _run_into(spec, cfg, work_dir, video, agent)
    # The trial's figures and much of its scene are reference cycles, freed only at Python's occasional full
    # collection; trimming the heap before they are freed leaves their pages resident, and freeing them later
    # amid newer objects fragments the heap. A full collection here (some 50-150 ms, a few % of the shortest
    # trial) then the trim keep a process's memory between trials at what it holds (benchmarks/soak.py).
    with signals_deferred():
        gc.collect()
        release_free_heap()
    return TrialResult(out_dir, metrics)


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM until the block ends; one that came meanwhile is delivered right after it.

    A full collection runs finalizers and weakref callbacks, and Python prints and swallows an exception raised
    inside one: a Ctrl-C (KeyboardInterrupt) or a pool's terminate (SystemExit, simnav.processes) landing there
    would be lost, with a traceback on stderr. Deferred, it interrupts at the next line instead.
    """
    if not hasattr(signal, "pthread_sigmask"):  # Windows: no signal masks
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def release_free_heap() -> bool:
    """Return the pages of heap this process has freed to the system (glibc's `malloc_trim(0)`).

    A process that runs trial after trial (a sweep or `simnav tune` with one worker, a notebook) frees each
    trial's arrays, but glibc keeps the freed heap: once a large block has been freed it serves blocks of that
    size from the heap instead of fresh pages (its mmap threshold rises), and the holes they leave stay resident.
    Between trials resident memory then sits some 25-40 MiB above what the process holds, and where in that range
    depends on the order of earlier frees (benchmarks/soak.py). This hands those pages back; nothing held is
    touched, nothing is computed differently, and a trial's peak is the same. It walks the heap's free lists
    (about a millisecond for a trial's heap).

    Returns:
        True when pages were released; False when none were free or the C library has no malloc_trim (macOS,
        musl, Windows).
    """
    try:
        # The process's own symbols include the C library's (no library search, which would start ldconfig).
        trim = ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError, TypeError):  # no such symbol, or no dlopen(NULL) (Windows)
        return False
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    return bool(trim(0))


def _run_into(spec: WorldSpec, cfg: SimnavConfig, out_dir: Path, video: bool, agent: Agent) -> TrialMetrics:
    """The trial itself, writing every output file into `out_dir`; returns the metrics."""
    with open_scene(spec, cfg) as scene:
        if scene.world.distance_xy(np.asarray([spec.goal_xy], dtype=float))[0] <= 0.0:
            raise PoseError(f"goal {spec.goal_xy} of world '{spec.name}' lies inside an obstacle; move the goal")
        obstacles, extent = ground_truth_grid(scene.world.distance_xy, spec.bounds_xy)
        # The scene's config: camera.renderer resolved, so the record says which renderer ran.
        cfg = scene.config
        save_config(cfg, out_dir / "config.yaml")
        writer = StepWriter(out_dir / "steps.csv")
        clip = TrialVideo(out_dir / "trial.mp4", cfg.trial.control_rate_hz, obstacles, extent) if video else None
        loop = TrialLoop(scene, cfg, writer, clip, (obstacles, extent))
        agent.reset(loop.start, spec.goal_xy)
        message = ""
        wall_start = time.perf_counter()
        with tqdm(total=math.ceil(loop.timeout), unit="sim s", disable=not cfg.trial.progress, leave=False,
                  desc=f"trial {spec.name}", mininterval=1.0) as bar:
            try:
                outcome = loop.run_agent(agent, lambda now: bar.update(max(0, int(now) - bar.n)))
            except PluginError:
                raise  # the user's plug-in is broken: one line for them to fix, not a trial outcome
            except Exception as exc:  # noqa: BLE001 - any failure inside the loop is the trial's outcome
                outcome, message = "error", f"{type(exc).__name__}: {exc}"
                (out_dir / "error.txt").write_text(traceback.format_exc())
                log.warning("trial %s ended in error: %s", spec.name, message)
        wall_s = time.perf_counter() - wall_start
        writer.close()
        if clip is not None:
            clip.close()
        shortest = shortest_path_length(obstacles, extent, spec.start, spec.goal_xy, spec.goal_tolerance_m)
    labels = TrialLabels(world=spec.name, perception=cfg.perception.backend, early_exit=cfg.early_exit.policy,
                         seed=cfg.seed)
    metrics = dataclasses.replace(trial_metrics(loop.records, loop.summary(outcome, message, wall_s, shortest)),
                                  labels=labels)
    title = f"{spec.name}: {outcome}, {len(loop.events)} collisions, {loop.now:.1f} s"
    plot_trajectory(out_dir / "trajectory.png", loop.records, obstacles, extent, spec.start, spec.goal_xy,
                    loop.tolerance, loop.events, title,
                    np.asarray(spec.reference_path_xy) if spec.reference_path_xy else None)
    plot_compute(out_dir / "compute.png", loop.records, f"{spec.name}: {cfg.perception.backend}, "
                                                         f"early exit {cfg.early_exit.policy}")
    # metrics.json is the done marker of a sweep's trial: written last, once every other file exists. Strict
    # JSON: an undefined figure (min_clearance_m in a world without obstacles is infinite) is null.
    atomic_write_bytes(out_dir / "metrics.json", json.dumps(metrics.to_json(), indent=2).encode())
    return metrics
