"""Sweeps: a base config, a grid of overrides, worlds and seeds -> one trial each, on a process pool.

Trials run on a local process pool or, with `executor="ray"`, as Ray tasks (simnav.trials.ray_executor).

A sweep file (YAML)::

    name: barn-perception            # optional; names the default output folder
    configs: [configs/trials/barn.yaml]   # presets over the defaults, in order
    set: [trial.progress=false]      # overrides applied to every trial
    grid:                            # cartesian product of these overrides (key: list of values)
      perception.backend: [oracle, sgbm]
    worlds: [barn:1, barn:14, office]
    seeds: [0, 1]

Every combination is checked (config keys and values, worlds) before any trial runs. Each trial runs in a process
of its own (its own pybullet client) and writes `<out>/<config id>/<world>/seed<N>/`; a trial whose metrics.json
exists is done and is not run again, so an interrupted sweep resumes where it stopped; a finished trial whose saved
config.yaml differs from what the sweep file gives now (an edited `set`, a changed preset) stops the sweep before
anything runs, so one summary never mixes two configurations. A trial that raises is recorded with its error and
the sweep goes on.

Trials side by side share the cores: each gets `perception.threads` = cores // workers (1 per Ray task, which
holds one CPU) unless the sweep's `set` or grid names that key. Oversubscribed torch threads of two processes on
two cores made network perception about 15x slower (0.63 s instead of 39 ms a frame), so the robot drove on stale
maps and the compute it logged was that of the ticks it managed, not of the policy.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import logging
import multiprocessing
import os
import re
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from simnav.config import SimnavConfig, first_difference, load_config, read_yaml_mapping, to_dict
from simnav.errors import ConfigError
from simnav.io import atomic_write_bytes
from simnav.processes import quiet_pool

log = logging.getLogger(__name__)

_SWEEP_KEYS = {"name", "configs", "set", "grid", "worlds", "seeds"}


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file."""

    name: str
    configs: tuple[str, ...]
    overrides: tuple[str, ...]
    grid: dict[str, tuple[Any, ...]]
    worlds: tuple[str, ...]
    seeds: tuple[int, ...]

    def variants(self) -> list[tuple[str, tuple[str, ...]]]:
        """(config id, overrides) for every point of the grid, in a stable order."""
        keys = sorted(self.grid)
        out = []
        for values in itertools.product(*(self.grid[k] for k in keys)):
            overrides = tuple(f"{k}={_yaml_value(v)}" for k, v in zip(keys, values, strict=True))
            out.append((config_id(overrides), overrides))
        return out or [("base", ())]


def _yaml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    return json.dumps(value) if isinstance(value, (list, dict)) else str(value)


def config_id(overrides: Sequence[str]) -> str:
    """A folder-safe name for one grid point, e.g. `perception.backend=sgbm` -> `backend-sgbm`."""
    if not overrides:
        return "base"
    parts = []
    for item in overrides:
        key, _, value = item.partition("=")
        parts.append(f"{key.split('.')[-1]}-{value}")
    return re.sub(r"[^A-Za-z0-9._-]+", "_", "__".join(parts))


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", name)


def parse_worlds_and_seeds(data: dict[str, Any], where: str) -> tuple[list[str], list[int]]:
    """The `worlds` and `seeds` lists of a sweep or tune file, checked; `where` names the file in errors."""
    worlds = data.get("worlds") or []
    if not isinstance(worlds, list) or not worlds or not all(isinstance(w, str) for w in worlds):
        raise ConfigError(f"{where}: worlds must be a non-empty list of world sources")
    seeds = data.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds or not all(isinstance(s, int) and s >= 0 for s in seeds):
        raise ConfigError(f"{where}: seeds must be a non-empty list of non-negative integers")
    return worlds, seeds


def folder_name(value: object, where: str) -> str:
    """A sweep or study `name`, which names its results folder: one plain path component.

    Raises:
        ConfigError: a name that is empty, holds a path separator, or is `.` or `..` (it would write elsewhere).
    """
    name = str(value)
    if not name or "/" in name or "\\" in name or name in (".", "..") or "\0" in name:
        raise ConfigError(f"{where}: name {name!r} must be a plain folder name (no '/', '\\' or '..'); "
                          f"it names the results folder")
    return name


def load_sweep(path: Path | str) -> SweepSpec:
    """Read and check a sweep file (structure only; `validate_sweep` checks every trial's config and world).

    Raises:
        ConfigError: unknown key, empty grid or world list, wrong types.
    """
    path = Path(path)
    data = read_yaml_mapping(path)
    unknown = sorted(set(data) - _SWEEP_KEYS)
    if unknown:
        raise ConfigError(f"sweep {path}: unknown key {unknown[0]!r}; allowed keys are "
                          f"{', '.join(sorted(_SWEEP_KEYS))}")
    grid = data.get("grid") or {}
    if not isinstance(grid, dict):
        raise ConfigError(f"sweep {path}: grid must map config keys to lists of values")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"sweep {path}: grid.{key} must be a non-empty list of values")
    worlds, seeds = parse_worlds_and_seeds(data, f"sweep {path}")
    base = path.parent
    configs = []
    for c in data.get("configs") or []:
        candidate = Path(c)
        configs.append(str(candidate if candidate.is_file() or candidate.is_absolute() else base / candidate))
    return SweepSpec(name=folder_name(data.get("name", path.stem), f"sweep {path}"), configs=tuple(configs),
                     overrides=tuple(str(o) for o in data.get("set") or []),
                     grid={k: tuple(v) for k, v in grid.items()}, worlds=tuple(worlds), seeds=tuple(seeds))


@dataclass(frozen=True)
class TrialJob:
    """One trial of a sweep: everything a worker process needs."""

    config_id: str
    world: str
    seed: int
    configs: tuple[str, ...]
    overrides: tuple[str, ...]
    out_dir: str
    threads: int | None = None

    def config(self) -> SimnavConfig:
        """The trial's resolved config; `threads` (the trial's share of the cores) yields to an explicit override."""
        share = (f"perception.threads={self.threads}",) if self.threads else ()
        return load_config(SimnavConfig, self.configs, (*share, *self.overrides, f"seed={self.seed}"))


def sweep_jobs(spec: SweepSpec, out_dir: Path) -> list[TrialJob]:
    """Every trial of the sweep, in order: grid point, then world, then seed."""
    jobs = []
    for cid, grid_overrides in spec.variants():
        for world in spec.worlds:
            for seed in spec.seeds:
                folder = out_dir / cid / _safe(world) / f"seed{seed}"
                jobs.append(TrialJob(cid, world, seed, spec.configs, (*spec.overrides, *grid_overrides),
                                     str(folder)))
    return jobs


def validate_sweep(spec: SweepSpec, jobs: Sequence[TrialJob]) -> None:
    """Resolve every config and world once, so that bad input fails before any trial runs."""
    from simnav.sim.world_sources import resolve_world  # noqa: PLC0415 - keeps `import simnav` light

    for job in {(j.config_id, j.overrides): j for j in jobs}.values():
        try:
            job.config().trial.physics_steps_per_tick(job.config().physics.rate_hz)
        except ConfigError as exc:
            raise ConfigError(f"sweep {spec.name}, grid point {job.config_id}: {exc}") from None
    for world in spec.worlds:
        resolve_world(world)


def available_cores() -> int:
    """Cores this process may run on (the affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def trial_done(folder: Path) -> bool:
    """A trial is done when its metrics.json holds an outcome."""
    try:
        return "outcome" in json.loads((Path(folder) / "metrics.json").read_text())
    except (OSError, ValueError):
        return False


def check_finished_trials(spec: SweepSpec, jobs: Sequence[TrialJob]) -> None:
    """Refuse to resume into trials that finished with another configuration than the sweep's now.

    A finished trial is not run again, so a sweep file edited between two runs (another `set`, a changed
    preset) would otherwise mix results of two configurations in one summary. `perception.threads` is left
    out: it follows the worker count, which may differ between runs and does not change what a trial does
    beyond its measured latency. Settings the saved config.yaml does not have are left out too: they were
    added to simnav after the trial ran, so it ran without them.

    Raises:
        ConfigError: naming the first such trial, the first differing key and what to do.
    """
    stale = []
    for job in jobs:
        folder = Path(job.out_dir)
        if not trial_done(folder):
            continue
        try:
            load_config(SimnavConfig, [folder / "config.yaml"])  # still a valid config (no removed keys)
            there = read_yaml_mapping(folder / "config.yaml")
        except ConfigError as exc:
            stale.append(f"{folder}: {exc}")
            continue
        now = _keys_of(to_dict(job.config()), there)
        for cfg in (there, now):
            cfg.get("perception", {}).pop("threads", None)
        diff = first_difference(there, now)
        if diff:
            stale.append(f"{folder}: {diff}")
    if stale:
        raise ConfigError(f"sweep {spec.name}: {len(stale)} finished trial(s) ran with another configuration "
                          f"(first: {stale[0]}); write to another --out, or delete those trial folders to run "
                          f"them again")


def _keys_of(values: dict[str, Any], like: dict[str, Any]) -> dict[str, Any]:
    """`values` cut to the (nested) keys that `like` has."""
    return {k: _keys_of(v, like[k]) if isinstance(v, dict) and isinstance(like[k], dict) else v
            for k, v in values.items() if k in like}


def run_job(job: TrialJob) -> dict[str, Any]:
    """Run one trial in this process; failures become a row with outcome `failed` and the error."""
    from simnav.trials.runner import run_trial  # noqa: PLC0415 - imported in the worker process

    folder = Path(job.out_dir)
    try:
        metrics = run_trial(job.world, job.config(), folder).metrics
    except Exception as exc:  # noqa: BLE001 - one failed trial must not stop the sweep
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "error.txt").write_text(traceback.format_exc())
        return {"config_id": job.config_id, "world": job.world, "seed": job.seed, "outcome": "failed",
                "message": f"{type(exc).__name__}: {exc}"}
    return row_from_metrics(job, metrics)


def row_from_metrics(job: TrialJob, metrics: dict[str, Any]) -> dict[str, Any]:
    """One summary.csv row from a trial's metrics."""
    perception = metrics.get("perception_ms") or {}
    return {"config_id": job.config_id, "world": job.world, "seed": job.seed, "outcome": metrics["outcome"],
            "success": bool(metrics["success"]), "collisions": metrics["collisions"],
            "time_to_goal_s": metrics.get("time_to_goal_s"), "spl": metrics["spl"],
            "barn_score": metrics.get("barn_score"), "path_length_m": metrics["path_length_m"],
            "min_clearance_m": metrics.get("min_clearance_m"), "perception_ms_mean": perception.get("mean"),
            "perceived_tick_fraction": perceived_tick_fraction(metrics),
            "macs_per_sim_s": metrics["macs_per_sim_s"], "real_time_factor": metrics.get("real_time_factor"),
            "perception_iou_mean": metrics.get("perception_iou_mean"),
            "near_recall_mean": metrics.get("near_recall_mean"), "message": metrics.get("message", "")}


def perceived_tick_fraction(metrics: dict[str, Any]) -> float | None:
    """Share of the trial's control ticks that ran perception (level 0 = a tick the early-exit policy skipped)."""
    ticks = metrics.get("ticks")
    histogram = metrics.get("level_histogram")
    if not ticks or histogram is None:
        return None
    return 1.0 - int(histogram.get("0", 0)) / int(ticks)


@dataclass
class SweepResult:
    """Rows of every trial (done before or now) and where the summary was written."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    out_dir: Path = Path()
    ran: int = 0
    skipped: int = 0


def run_sweep(spec: SweepSpec, out_dir: Path | str, workers: int = 1, progress: bool = True,
              executor: str = "local", address: str | None = None, summary_only: bool = False) -> SweepResult:
    """Run every trial not done yet, `workers` at a time, each in a fresh process; then summarise.

    Args:
        spec: the sweep.
        out_dir: where the trial folders and the summary go.
        workers: trials at once on the local pool, or the CPUs of a local Ray instance (1: all cores).
        progress: show a progress bar over trials.
        executor: "local" (a process pool on this machine) or "ray" (one Ray task per trial).
        address: with "ray", the cluster to join ("auto" or host:port); None starts Ray on this machine.
        summary_only: run nothing; summarise the trials finished so far (e.g. of a sweep still running).

    Raises:
        ConfigError / WorldError: a bad grid point or world, before anything runs.
        MissingExtraError / ExecutorError: Ray is not installed or cannot be reached, before anything is written.
    """
    from simnav.trials.summary import write_summary  # noqa: PLC0415

    if executor not in ("local", "ray"):
        raise ConfigError(f"executor {executor!r}: choose local or ray")
    out_dir = Path(out_dir)
    jobs = sweep_jobs(spec, out_dir)
    validate_sweep(spec, jobs)
    check_finished_trials(spec, jobs)
    # Run world by world, seed by seed, every grid point side by side: a sweep stopped early then holds
    # comparable configurations on the same worlds instead of the first configurations only.
    todo = [] if summary_only else sorted((j for j in jobs if not trial_done(Path(j.out_dir))),
                                          key=lambda j: (spec.worlds.index(j.world), spec.seeds.index(j.seed)))
    if executor == "ray" or workers > 1:
        threads = 1 if executor == "ray" else max(1, available_cores() // workers)
        todo = [dataclasses.replace(j, threads=threads) for j in todo]
    ray_executor = None
    if executor == "ray" and todo:
        from simnav.trials.ray_executor import RayExecutor  # noqa: PLC0415 - optional dependency

        ray_executor = RayExecutor.connect(address, num_cpus=workers if address is None and workers > 1 else None)
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out_dir / "sweep.json", json.dumps({
        "name": spec.name, "configs": spec.configs, "set": spec.overrides,
        "grid": {k: list(v) for k, v in spec.grid.items()}, "worlds": spec.worlds, "seeds": spec.seeds,
    }, indent=2).encode())
    fresh: dict[tuple[str, str, int], dict[str, Any]] = {}
    with tqdm(total=len(todo), unit="trial", disable=not progress or not todo, desc=f"sweep {spec.name}") as bar:
        if ray_executor is not None:
            with ray_executor:
                for row in ray_executor.imap_unordered(run_job, todo):
                    fresh[(row["config_id"], row["world"], row["seed"])] = row
                    bar.update(1)
        elif workers <= 1:
            for job in todo:
                fresh[(job.config_id, job.world, job.seed)] = run_job(job)
                bar.update(1)
        else:
            context = multiprocessing.get_context("spawn")
            # One task per process: every trial gets a clean interpreter and pybullet client.
            with quiet_pool(context, workers, maxtasksperchild=1) as pool:
                for row in pool.imap_unordered(run_job, todo):
                    fresh[(row["config_id"], row["world"], row["seed"])] = row
                    bar.update(1)
    rows = []
    for job in jobs:
        key = (job.config_id, job.world, job.seed)
        if key in fresh:
            rows.append(fresh[key])
        elif trial_done(Path(job.out_dir)):
            rows.append(row_from_metrics(job, json.loads((Path(job.out_dir) / "metrics.json").read_text())))
    write_summary(rows, out_dir, spec.name)
    return SweepResult(rows=rows, out_dir=out_dir, ran=len(todo), skipped=len(jobs) - len(todo))
