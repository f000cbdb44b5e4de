"""Sweeps: a base config, a grid of overrides, worlds and seeds -> one trial each, then a summary.

The sweep file is a `simnav.experiments.specs.SweepSpec`; its trials are `simnav.experiments.jobs.TrialJob`s, run on
a local process pool or, with `executor="ray"`, as Ray tasks (simnav.experiments.executors). Every combination is
checked (config keys and values, worlds) before any trial runs. A trial that raises is recorded with its error and
the sweep goes on; finished trials are not run again (see simnav.experiments.jobs for resuming).

Trials side by side share the cores: each gets `perception.threads` = cores // workers (1 per Ray task, which
holds one CPU) unless the sweep's `set` or grid names that key. Oversubscribed torch threads of two processes on
two cores made network perception about 15x slower (0.63 s instead of 39 ms a frame), so the robot drove on stale
maps and the compute it logged was that of the ticks it managed, not of the policy.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from simnav.config import to_dict
from simnav.experiments import executors
from simnav.experiments.jobs import (
    TrialJob,
    check_finished_trials,
    read_metrics,
    run_job,
    sweep_jobs,
    trial_done,
    validate_sweep,
)
from simnav.experiments.rows import TrialRow
from simnav.experiments.specs import SweepSpec
from simnav.io import atomic_write_bytes


@dataclass
class SweepResult:
    """Rows of every trial (done before or now) and where the summary was written."""

    rows: list[TrialRow] = field(default_factory=list)
    out_dir: Path = Path()
    ran: int = 0
    skipped: int = 0


def trials_to_run(spec: SweepSpec, jobs: list[TrialJob], workers: int, executor: str) -> list[TrialJob]:
    """The jobs not done yet, in running order, each with its share of the cores where trials run side by side."""
    # Run world by world, seed by seed, every grid point side by side: a sweep stopped early then holds
    # comparable configurations on the same worlds instead of the first configurations only.
    todo = sorted((j for j in jobs if not trial_done(Path(j.out_dir))),
                  key=lambda j: (spec.worlds.index(j.world), spec.seeds.index(j.seed)))
    if executor == "ray" or workers > 1:
        threads = 1 if executor == "ray" else max(1, executors.available_cores() // workers)
        todo = [dataclasses.replace(j, threads=threads) for j in todo]
    return todo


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
    from simnav.experiments.summary import write_summary  # noqa: PLC0415 - matplotlib only when summarising

    executors.check_executor(executor)  # before the checks that resolve every config
    out_dir = Path(out_dir)
    jobs = sweep_jobs(spec, out_dir)
    validate_sweep(spec, jobs)
    check_finished_trials(spec, jobs)
    todo = [] if summary_only else trials_to_run(spec, jobs, workers, executor)
    # Connected before anything is written: an unreachable Ray cluster leaves no output folder behind.
    pool = executors.open_executor(executor, workers, address) if todo else None
    fresh: dict[tuple[str, str, int], TrialRow] = {}
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(out_dir / "sweep.json", json.dumps(to_dict(spec), indent=2).encode())
        if pool is not None:
            with tqdm(total=len(todo), unit="trial", disable=not progress, desc=f"sweep {spec.name}") as bar:
                for row in pool.imap_unordered(run_job, todo):
                    fresh[row.key] = row
                    bar.update(1)
    finally:
        if pool is not None:
            pool.close()
    rows = []
    for job in jobs:
        key = (job.config_id, job.world, job.seed)
        if key in fresh:
            rows.append(fresh[key])
        elif trial_done(Path(job.out_dir)):
            rows.append(TrialRow.from_metrics(job.config_id, job.world, job.seed, read_metrics(Path(job.out_dir))))
    write_summary(rows, out_dir, spec.name)
    return SweepResult(rows=rows, out_dir=out_dir, ran=len(todo), skipped=len(jobs) - len(todo))
