"""The trials of a sweep: one job per configuration (case x grid point), world and seed; checks; one trial run here.

Each trial writes `<out>/<config id>/<world>/seed<N>/`; a trial whose metrics.json holds an outcome is done and
is not run again, so an interrupted sweep resumes where it stopped. A finished trial whose saved config.yaml
differs from what the sweep file gives now (an edited `set`, a changed preset) stops the sweep before anything
runs, so one summary never mixes two configurations.
"""

from __future__ import annotations

import json
import re
import traceback
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from simnav.config import (
    SimnavConfig,
    build_config,
    first_difference,
    format_override,
    load_config,
    read_yaml_mapping,
    to_dict,
    upgrade_saved_config,
)
from simnav.errors import ConfigError
from simnav.experiments.rows import TrialRow
from simnav.experiments.specs import SweepSpec
from simnav.trials.metrics import TrialMetrics


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", name)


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
        share = (format_override("perception.threads", self.threads),) if self.threads else ()
        return load_config(SimnavConfig, self.configs, (*share, *self.overrides, format_override("seed", self.seed)))


def sweep_jobs(spec: SweepSpec, out_dir: Path) -> list[TrialJob]:
    """Every trial of the sweep, in order: configuration (case x grid point), then world, then seed."""
    jobs = []
    for cid, grid_overrides in spec.variants():
        for world in spec.worlds:
            for seed in spec.seeds:
                folder = out_dir / cid / _safe(world) / f"seed{seed}"
                jobs.append(TrialJob(cid, world, seed, spec.configs, (*spec.set, *grid_overrides), str(folder)))
    return jobs


def validate_sweep(spec: SweepSpec, jobs: Sequence[TrialJob]) -> None:
    """Resolve every config and world once, so that bad input fails before any trial runs.

    Raises:
        ConfigError: a configuration (case x grid point) the loader refuses, naming it and the key.
        WorldError: an unknown world.
    """
    from simnav.sim.world_sources import resolve_world  # noqa: PLC0415 - keeps `import simnav` light

    for job in {(j.config_id, j.overrides): j for j in jobs}.values():
        try:
            cfg = job.config()
            cfg.trial.physics_steps_per_tick(cfg.physics.rate_hz)
        except ConfigError as exc:
            raise ConfigError(f"sweep {spec.name}, configuration {job.config_id}: {exc}") from None
    for world in spec.worlds:
        resolve_world(world)


def trial_done(folder: Path) -> bool:
    """A trial is done when its metrics.json holds an outcome."""
    try:
        return "outcome" in json.loads((Path(folder) / "metrics.json").read_text())
    except (OSError, ValueError):
        return False


def read_metrics(folder: Path) -> TrialMetrics:
    """The metrics.json of a finished trial."""
    return TrialMetrics.from_json(json.loads((Path(folder) / "metrics.json").read_text()))


def check_finished_trials(spec: SweepSpec, jobs: Sequence[TrialJob]) -> None:
    """Refuse to resume into trials that finished with another configuration than the sweep's now.

    A finished trial is not run again, so a sweep file edited between two runs (another `set`, a changed
    preset) would otherwise mix results of two configurations in one summary. `perception.threads` is left
    out: it follows the worker count, which may differ between runs and does not change what a trial does
    beyond its measured latency; so is `camera.parallel_eyes`, which renders the same images faster. Settings
    the saved config.yaml does not have are left out too: they were added to simnav after the trial ran, so it
    ran without them.

    Raises:
        ConfigError: naming the first such trial, the first differing key and what to do.
    """
    stale = []
    for job in jobs:
        folder = Path(job.out_dir)
        if not trial_done(folder):
            continue
        try:
            # In today's key names (a sweep may have started before a key was renamed), and still valid.
            there = upgrade_saved_config(read_yaml_mapping(folder / "config.yaml"))
            build_config(SimnavConfig, there)
        except ConfigError as exc:
            stale.append(f"{folder}: {exc}")
            continue
        now = _keys_of(to_dict(job.config()), there)
        if now.get("camera", {}).get("renderer") == "auto":
            # A trial records the renderer "auto" picked; compare with what "auto" picks on this machine now.
            from simnav.sim.client import resolve_renderer

            now["camera"]["renderer"] = resolve_renderer("auto")
        for cfg in (there, now):
            cfg.get("perception", {}).pop("threads", None)
            cfg.get("camera", {}).pop("parallel_eyes", None)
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


def run_job(job: TrialJob) -> TrialRow:
    """Run one trial in this process; a failure becomes a row with outcome `failed` and the error.

    This is what every executor runs (in a fresh process per trial), so outputs, failure rows and resume
    semantics do not depend on the executor.
    """
    from simnav.trials.runner import run_trial  # noqa: PLC0415 - imported in the worker process

    folder = Path(job.out_dir)
    try:
        metrics = run_trial(job.world, job.config(), folder).metrics
    except Exception as exc:  # noqa: BLE001 - one failed trial must not stop the sweep
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "error.txt").write_text(traceback.format_exc())
        return TrialRow.failed(job.config_id, job.world, job.seed, f"{type(exc).__name__}: {exc}")
    return TrialRow.from_metrics(job.config_id, job.world, job.seed, metrics)
