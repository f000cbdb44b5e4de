"""Executors of a sweep's trials: each maps `run_job` over the jobs and yields the rows as trials finish.

`LocalExecutor` runs the trials in this process (one worker) or on simnav's process pool (simnav.processes, the
one gen-data uses too) with a fresh process per trial; `RayExecutor` (simnav.experiments.ray_executor, the ray
extra) as one Ray task per trial. Every executor runs one trial per process (with one worker: this one), so every
trial gets a clean interpreter and its own pybullet client.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol, TypeVar

from simnav.errors import ConfigError, ExecutorError
from simnav.processes import WorkerDiedError, run_tasks

J = TypeVar("J")

EXECUTORS = ("local", "ray")


class Executor(Protocol):
    """What a sweep needs of an executor."""

    def imap_unordered(self, fn: Callable[[J], Any], jobs: Sequence[J]) -> Iterator[Any]:
        """Run `fn(job)` for every job; yield the results as they finish."""
        ...

    def close(self) -> None:
        """Release what the executor holds (processes, a Ray instance it started)."""
        ...


def available_cores() -> int:
    """Cores this process may run on (the affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


class LocalExecutor:
    """Trials on this machine: in this process with one worker, else on a pool of `workers` fresh processes."""

    def __init__(self, workers: int = 1) -> None:
        self.workers = workers

    def imap_unordered(self, fn: Callable[[J], Any], jobs: Sequence[J]) -> Iterator[Any]:
        """Run `fn(job)` for every job; yield the results as they finish.

        Raises:
            ExecutorError: a trial's process died (killed, or a crash inside pybullet) before it returned.
            TaskError: `fn` raised (`run_job` does not: it turns a trial's failure into a row).
        """
        # One trial per process: every trial gets a clean interpreter and pybullet client.
        try:
            yield from run_tasks(fn, jobs, self.workers, fresh_process=True, name="simnav-sweep")
        except WorkerDiedError as exc:
            raise ExecutorError(f"{exc} while it ran a trial; the trials finished so far are kept: rerun the same "
                                "command to resume") from None

    def close(self) -> None:
        """Nothing to release: a pool lives only while its results are read."""

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def check_executor(kind: str) -> None:
    """Refuse an executor name that is not one of EXECUTORS.

    Raises:
        ConfigError: naming the choices.
    """
    if kind not in EXECUTORS:
        raise ConfigError(f"executor {kind!r}: choose {' or '.join(EXECUTORS)}")


def open_executor(kind: str, workers: int = 1, address: str | None = None) -> Executor:
    """The executor a sweep asked for, connected: an unreachable Ray cluster fails here, before anything is written.

    Args:
        kind: "local" (a process pool on this machine) or "ray" (one Ray task per trial).
        workers: trials at once on the local pool, or the CPUs of a local Ray instance (1: all cores).
        address: with "ray", the cluster to join ("auto" or host:port); None starts Ray on this machine.

    Raises:
        ConfigError: an unknown kind.
        MissingExtraError / ExecutorError: Ray is not installed or cannot be reached.
    """
    check_executor(kind)
    if kind == "local":
        return LocalExecutor(workers)
    from simnav.experiments.ray_executor import RayExecutor  # noqa: PLC0415 - optional dependency

    return RayExecutor.connect(address, num_cpus=workers if address is None and workers > 1 else None)
