"""The process pool itself (simnav.processes.run_tasks), on real spawned processes and tiny tasks.

Results stream while a task still runs, a fresh process serves each task where asked, a killed worker is reported
rather than waited for, a task's exception reaches the parent with its message, and closing the pool unwinds the
workers. The task functions live here at module level so that spawned workers can import them.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from simnav.errors import ConfigError
from simnav.processes import TaskError, WorkerDiedError, run_tasks

WAIT_S = 60.0  # a generous bound on this loaded machine: past it a task gives up instead of hanging the test


def wait_for(path: Path) -> None:
    deadline = time.monotonic() + WAIT_S
    while not path.exists():
        if time.monotonic() > deadline:
            raise TimeoutError(f"{path} never appeared")
        time.sleep(0.01)


def two_halves(folder: str) -> Iterator[str]:
    """Yield "first", then wait until the parent has it (it writes a file), then yield "second"."""
    yield "first"
    wait_for(Path(folder) / "got-first")
    yield "second"


def pid_of(task: int) -> tuple[int, int]:
    return task, os.getpid()


def raises(task: int) -> int:
    if task == 1:
        raise ValueError(f"bad task {task}")
    if task == 2:
        raise ConfigError("a user's mistake")
    return task


def killed(task: int) -> int:
    if task == 1:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.2 * task)
    return task


def unwinds(folder: str) -> Iterator[str]:
    try:
        yield "started"
        time.sleep(WAIT_S)
    finally:
        (Path(folder) / "unwound").write_text("the finally block ran")


class SignalledInFinalizer:
    """Its finalizer takes the SIGTERM: the handler runs inside `__del__`, where an exception cannot propagate."""

    def __del__(self) -> None:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(WAIT_S)  # the signal interrupts this sleep, so its handler runs in here


def terminated_in_a_finalizer(folder: str) -> Iterator[str]:
    try:
        SignalledInFinalizer()  # dropped at once: its finalizer runs on this line
        time.sleep(WAIT_S)
        yield "the task went on as if nobody had asked it to stop"
    finally:
        (Path(folder) / "unwound").write_text("the finally block ran")


@pytest.fixture
def deadline():
    """Fail the test (instead of hanging it) if it takes longer than WAIT_S."""
    def expire(signum, frame):
        raise TimeoutError("the pool hung")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, WAIT_S)
    yield
    signal.setitimer(signal.ITIMER_REAL, 0)
    signal.signal(signal.SIGALRM, previous)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_generator_task_streams_its_items_while_it_runs(tmp_path, deadline, workers):
    if workers == 1:  # in this process the items come as the generator makes them, by construction
        assert list(run_tasks(list, ["ab", "c"], workers)) == [["a", "b"], ["c"]]
        return
    got = []
    for item in run_tasks(two_halves, [str(tmp_path)], workers):
        got.append(item)
        (tmp_path / "got-first").touch()  # the task waits for this: it would never come if "first" waited too
    assert got == ["first", "second"]


@pytest.mark.parametrize("fresh", [True, False])
def test_every_task_runs_once_in_a_fresh_process_where_asked(deadline, fresh):
    results = list(run_tasks(pid_of, range(4), 2, fresh_process=fresh))
    assert sorted(task for task, _ in results) == [0, 1, 2, 3]
    pids = {pid for _, pid in results}
    assert os.getpid() not in pids
    assert len(pids) == 4 if fresh else len(pids) <= 2


def test_a_killed_worker_is_reported_not_waited_for(deadline):
    with pytest.raises(WorkerDiedError, match=r"worker simnav-test-\d died \(exit code -9\)") as info:
        list(run_tasks(killed, range(3), 2, name="simnav-test"))
    assert info.value.task == 1 and info.value.exitcode == -signal.SIGKILL


@pytest.mark.parametrize("workers", [1, 2])
def test_a_tasks_exception_reaches_the_parent_with_its_message(deadline, workers):
    with pytest.raises(TaskError, match=r"^ValueError: bad task 1$") as info:
        list(run_tasks(raises, [0, 1], workers))
    assert info.value.task == 1 and not info.value.user_error
    assert 'raise ValueError(f"bad task {task}")' in info.value.traceback
    with pytest.raises(TaskError, match=r"^ConfigError: a user's mistake$") as info:
        list(run_tasks(raises, [2], workers))
    assert info.value.user_error and info.value.message == "a user's mistake"


def test_closing_the_pool_unwinds_the_workers(tmp_path, deadline):
    stream = run_tasks(unwinds, [str(tmp_path)], 2)
    assert next(stream) == "started"
    stream.close()  # as an exception or Ctrl-C in the caller's loop does: SIGTERM, which unwinds the task
    assert (tmp_path / "unwound").read_text() == "the finally block ran"


def test_a_sigterm_that_lands_in_a_finalizer_still_unwinds_the_worker(tmp_path, deadline, capfd):
    with pytest.raises(WorkerDiedError) as info:
        list(run_tasks(terminated_in_a_finalizer, [str(tmp_path)], 2))
    assert info.value.exitcode == 128 + signal.SIGTERM
    assert (tmp_path / "unwound").read_text() == "the finally block ran"
    assert "Exception ignored" not in capfd.readouterr().err
