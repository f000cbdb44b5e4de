"""Process pools that Ctrl-C stops quietly and cleanly.

Ctrl-C in a terminal sends SIGINT to every process of the foreground group: the parent and each pool worker. A
worker that takes it dies with a KeyboardInterrupt traceback of its own, and the parent's `Pool.terminate` then
kills the others with SIGTERM, which skips their cleanup: staging folders stay behind and the resource tracker
warns about the semaphores they held. So here only the parent takes Ctrl-C (it prints the CLI's one line): the
workers start with SIGINT blocked, and SIGTERM unwinds a worker like an exception (its `finally` blocks run, its
pybullet client closes, its trial's staging folder goes) before it exits.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from multiprocessing import resource_tracker
from multiprocessing.context import BaseContext
from multiprocessing.pool import Pool
from types import FrameType


def _exit_on_sigterm(signum: int, frame: FrameType | None) -> None:
    raise SystemExit(128 + signum)


def _worker_signals() -> None:
    """Pool initializer: SIGTERM (the parent's terminate) raises SystemExit, so the worker unwinds."""
    signal.signal(signal.SIGTERM, _exit_on_sigterm)


@contextlib.contextmanager
def quiet_pool(context: BaseContext, processes: int, maxtasksperchild: int | None = None) -> Iterator[Pool]:
    """A `context.Pool` whose workers never see Ctrl-C; terminated (cleanly) when the block ends.

    The pool's threads and worker processes (respawned ones too) are started while SIGINT is blocked in the
    creating thread; a thread and an exec'd child inherit that signal mask, and Python never unblocks it, so
    SIGINT reaches the parent alone even in the second a new worker is still importing.
    """
    # Starting the resource tracker unblocks SIGINT in the calling thread once it is up: start it first.
    resource_tracker.ensure_running()
    pool = None
    try:
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            pool = context.Pool(processes=processes, initializer=_worker_signals, maxtasksperchild=maxtasksperchild)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, previous)  # a Ctrl-C meanwhile is raised here
        yield pool
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
