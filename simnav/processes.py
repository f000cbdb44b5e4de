"""The one process pool of simnav: `run_tasks` serves `simnav gen-data --workers N` and `simnav sweep --workers N`.

What its callers rely on, and why it is not `multiprocessing.Pool`:
- spawned workers (never forked: pybullet and torch state must not be copied), each holding its own pybullet
  client; with `fresh_process` every task gets a new interpreter (a sweep's trials), else a worker serves task
  after task (gen-data's worlds, where a start-up costs about as much as rendering a small world);
- results stream: a task function that is a generator sends each item it yields as soon as it is made, so
  gen-data records a sample as soon as its files are written (a rerun resumes at that sample, not that world);
- a worker that dies (SIGKILL, a segfault in pybullet) is reported (`WorkerDiedError`) instead of waited for:
  `Pool.imap` loses the dead worker's task and waits for it forever;
- an exception inside a task reaches the parent as `TaskError` with its message, its traceback and whether it
  was a user error (a SimnavError) or a crash;
- Ctrl-C reaches the parent only. In a terminal it sends SIGINT to every process of the foreground group; a
  worker that took it would die with a KeyboardInterrupt traceback of its own and a SIGTERM would then skip the
  others' cleanup. So workers start with SIGINT blocked, and the parent's SIGTERM unwinds a worker like an
  exception (its `finally` blocks run, its pybullet client closes, its trial's staging folder goes).

Each worker talks to the parent over a pipe of its own, and the parent hands out the tasks: it always knows which
task a worker holds, a dead worker shows as the end of its pipe, and no lock is shared that a killed worker could
leave held.
"""

from __future__ import annotations

import contextlib
import inspect
import logging
import multiprocessing
import signal
import sys
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing import resource_tracker
from multiprocessing.connection import Connection, wait
from multiprocessing.context import BaseContext
from multiprocessing.process import BaseProcess
from types import FrameType
from typing import Any, TypeVar

from simnav.errors import SimnavError

T = TypeVar("T")
R = TypeVar("R")

log = logging.getLogger(__name__)

# How long terminated workers get to unwind (finally blocks, staging folders) before they are killed.
_UNWIND_S = 10.0


class TaskError(Exception):
    """A task raised an exception (in a worker, or in this process with one worker).

    `str()` is "ExceptionClass: message", the original's one line; with one worker the original is `__cause__`.

    Attributes:
        task: index of the task in the sequence given to `run_tasks`.
        kind: the exception's class name.
        message: `str()` of the exception.
        traceback: the formatted traceback, from the process it was raised in.
        user_error: whether it was a SimnavError (bad input, a message for the user) rather than a crash.
    """

    def __init__(self, task: int, kind: str, message: str, traceback: str, user_error: bool) -> None:
        super().__init__(f"{kind}: {message}")
        self.task = task
        self.kind = kind
        self.message = message
        self.traceback = traceback
        self.user_error = user_error


class WorkerDiedError(Exception):
    """A worker process ended while it held a task, without sending the task's end (killed, crashed, exited).

    Attributes:
        name: the worker's process name.
        exitcode: its exit code (negative: the signal that ended it, as multiprocessing reports it).
        task: index of the task it held.
    """

    def __init__(self, name: str, exitcode: int | None, task: int) -> None:
        super().__init__(f"worker {name} died (exit code {exitcode})")
        self.name = name
        self.exitcode = exitcode
        self.task = task


@dataclass(frozen=True)
class _Failure:
    """What crosses the pipe of an exception: text only, since not every exception unpickles."""

    kind: str
    message: str
    traceback: str
    user_error: bool

    @classmethod
    def of(cls, exc: Exception) -> _Failure:
        return cls(type(exc).__name__, str(exc), traceback.format_exc(), isinstance(exc, SimnavError))

    def error(self, task: int) -> TaskError:
        return TaskError(task, self.kind, self.message, self.traceback, self.user_error)


def _results(fn: Callable[[T], Any], task: T) -> Iterator[Any]:
    """The items of one task: what a generator function yields, or the one value a plain function returns."""
    result = fn(task)
    if inspect.isgenerator(result):
        yield from result
    else:
        yield result


def run_tasks(fn: Callable[[T], R | Iterator[R]], tasks: Sequence[T], workers: int, *, fresh_process: bool = False,
              initializer: Callable[[], None] | None = None, name: str = "simnav-worker") -> Iterator[R]:
    """Run `fn(task)` for every task on `workers` spawned processes; yield the results as they come.

    A plain `fn`'s return value is one result; a generator `fn` streams: every item it yields is yielded here as
    soon as the worker has made it. Results of one task come in order; tasks finish in any order. Closing the
    iterator (or an exception in the caller's loop, Ctrl-C included) terminates the workers cleanly.

    Args:
        fn: the task function; with workers > 1 it, the tasks and the results must pickle (module-level
            functions, `functools.partial` of them).
        tasks: the tasks, handed out in order.
        workers: processes at once; 1 (or less) runs the tasks here, in this process, one after another.
        fresh_process: a new process for every task (a clean interpreter each); else a worker serves task after
            task until none is left.
        initializer: run once at the start of each worker process (not with one worker: it must not change
            the caller's process), e.g. to set up logging, which a spawned process starts without.
        name: process name prefix; worker k is "<name>-k" (the name `WorkerDiedError` gives).

    Raises:
        TaskError: a task raised; the other workers are terminated.
        WorkerDiedError: a worker ended while it held a task; the other workers are terminated.
    """
    if workers <= 1:
        yield from _run_here(fn, tasks)
    elif tasks:
        yield from _run_on_workers(fn, tasks, min(workers, len(tasks)), fresh_process, initializer, name)


def _run_here(fn: Callable[[T], Any], tasks: Sequence[T]) -> Iterator[Any]:
    for index, task in enumerate(tasks):
        try:
            yield from _results(fn, task)
        except Exception as exc:
            raise _Failure.of(exc).error(index) from exc


# ---------------------------------------------------------------------------------------------------------------
# The worker's side
# ---------------------------------------------------------------------------------------------------------------


class _Terminated(SystemExit):
    """The parent's SIGTERM, unwinding a worker (exit status 128 + SIGTERM)."""


#: How long after a swallowed SIGTERM it is delivered again (s): long enough to be out of the finalizer.
_REDELIVER_S = 0.001


def _exit_on_sigterm(signum: int, frame: FrameType | None) -> None:
    raise _Terminated(128 + signal.SIGTERM)


def _redeliver_swallowed_exit(unraisable: Any) -> None:
    """`sys.unraisablehook` of a worker: a SIGTERM that landed in a finalizer is raised again outside it.

    A signal handler runs wherever the main thread is, and a finalizer (a weakref callback of matplotlib's, a
    `__del__`) cannot raise: Python prints "Exception ignored in ..." and goes on with the task, as if the parent
    had never asked. So the swallowed exit is not printed, and an alarm a millisecond later raises it again, at
    whatever ordinary code runs then (should that be a finalizer too, the same happens again). Every other
    unraisable exception is reported as before.
    """
    if isinstance(unraisable.exc_value, _Terminated):
        signal.setitimer(signal.ITIMER_REAL, _REDELIVER_S)
        return
    sys.__unraisablehook__(unraisable)


def _exit_on_terminate() -> None:
    """Make the parent's SIGTERM unwind this worker as an exception, even one that first lands in a finalizer."""
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    signal.signal(signal.SIGALRM, _exit_on_sigterm)
    sys.unraisablehook = _redeliver_swallowed_exit


def _serve(conn: Connection, fn: Callable[[Any], Any], initializer: Callable[[], None] | None) -> None:
    """A worker's loop: receive a task, send ("item", x) per result and ("done",), until the parent sends None.

    A task's exception is sent as ("error", _Failure); the parent then ends the pool. A SystemExit (the parent's
    SIGTERM) is not caught: it unwinds the task and ends the process. A parent that is gone ends the loop too.
    Told to stop, the worker returns and its interpreter exits normally: the finalizers of what its tasks made
    run then (a multiprocessing lock that tqdm or torch created is unregistered from the resource tracker; a
    worker that skipped them with `os._exit` left the tracker warning of leaked semaphores at the end of a run).
    """
    _exit_on_terminate()
    if initializer is not None:
        initializer()
    try:
        while (task := conn.recv()) is not None:
            try:
                for item in _results(fn, task):
                    conn.send(("item", item))
            except Exception as exc:  # noqa: BLE001 - every failure must reach the parent, which decides
                conn.send(("error", _Failure.of(exc)))
            else:
                conn.send(("done",))
    except (EOFError, OSError):
        return  # the parent is gone (killed): nobody to tell, and no traceback to print


# ---------------------------------------------------------------------------------------------------------------
# The parent's side
# ---------------------------------------------------------------------------------------------------------------


@dataclass
class _Worker:
    process: BaseProcess
    conn: Connection
    task: int | None = None  # index of the task it holds; None once it was told to stop


def _start_worker(context: BaseContext, fn: Callable[[Any], Any],
                  initializer: Callable[[], None] | None, name: str) -> _Worker:
    """Spawn one worker, with SIGINT blocked while it starts.

    An exec'd child inherits the signal mask and Python never unblocks it, so SIGINT reaches the parent alone even
    in the second a new worker is still importing.
    """
    ours, theirs = context.Pipe()
    process = context.Process(target=_serve, args=(theirs, fn, initializer), name=name, daemon=True)
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        process.start()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)  # a Ctrl-C meanwhile is raised here
        theirs.close()  # the worker holds the other end alone: its exit ends the pipe
    return _Worker(process, ours)


def _run_on_workers(fn: Callable[[T], Any], tasks: Sequence[T], workers: int, fresh_process: bool,
                    initializer: Callable[[], None] | None, name: str) -> Iterator[Any]:
    context = multiprocessing.get_context("spawn")
    # Starting the resource tracker (which spawn needs) unblocks SIGINT in the calling thread once it is up:
    # start it before any worker, so it is not started while SIGINT is blocked.
    resource_tracker.ensure_running()
    todo = list(enumerate(tasks))[::-1]  # popped from the end: handed out in order
    live: dict[Connection, _Worker] = {}
    started = 0

    def assign(worker: _Worker) -> None:
        worker.task, task = todo.pop()
        _tell(worker, task)

    try:
        while todo or live:
            while todo and sum(w.task is not None for w in live.values()) < workers:
                worker = _start_worker(context, fn, initializer, f"{name}-{started}")
                started += 1
                live[worker.conn] = worker
                assign(worker)
            for conn in wait(list(live)):
                worker = live[conn]
                try:
                    message = conn.recv()
                except (EOFError, OSError):  # the end of the pipe; a reset where the worker left a task unread
                    del live[conn]
                    _retire(worker)
                    continue
                if message[0] == "item":
                    yield message[1]
                elif message[0] == "error":
                    raise message[1].error(worker.task)
                elif todo and not fresh_process:
                    assign(worker)
                else:  # done, and a fresh process takes the next task (if any): this one leaves
                    worker.task = None
                    _tell(worker, None)
    finally:
        _stop(list(live.values()))


def _tell(worker: _Worker, task: Any) -> None:
    """Send a task (None: stop) to a worker; one that died meanwhile shows as the end of its pipe, next round."""
    with contextlib.suppress(OSError):
        worker.conn.send(task)


def _retire(worker: _Worker) -> None:
    """A worker's pipe ended: fine if it had been told to stop, else it died holding a task."""
    worker.process.join()
    worker.conn.close()
    if worker.task is not None:
        raise WorkerDiedError(worker.process.name, worker.process.exitcode, worker.task)
    if worker.process.exitcode != 0:  # every result of its tasks arrived: say so, but they stand
        log.warning("worker %s exited with code %s after its last task", worker.process.name, worker.process.exitcode)


def _stop(workers: list[_Worker]) -> None:
    """Terminate (SIGTERM: they unwind) the workers still running a task, wait for all, kill what does not end.

    A worker told to stop is left to exit on its own: it is tearing its interpreter down, and a SIGTERM there
    would raise SystemExit inside a finalizer (a traceback on stderr) and skip the rest of its cleanup.
    """
    for worker in workers:
        if worker.process.is_alive() and worker.task is not None:
            worker.process.terminate()
    for worker in workers:
        worker.process.join(timeout=_UNWIND_S)
        if worker.process.is_alive():
            worker.process.kill()
            worker.process.join()
        with contextlib.suppress(OSError):
            worker.conn.close()
