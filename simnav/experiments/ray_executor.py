"""Run sweep trials as Ray tasks: on this machine (a local Ray instance) or on a cluster (`--address auto|ADDR`).

Each trial is one task with `num_cpus=1` that calls `simnav.experiments.jobs.run_job`, the function the local
process pool runs, so outputs, failure rows and resume semantics are the same. A worker process runs one task and
exits (`max_calls=1`), as the local pool's `maxtasksperchild=1` does: every trial gets a clean interpreter and its
own pybullet client.

On a cluster of several machines, every node needs simnav installed (the same version) and the sweep's output
folder on a shared filesystem: the tasks write their trial folders themselves and the driver reads them back.
"""

from __future__ import annotations

import logging
import socket
from collections.abc import Callable, Iterator, Sequence
from types import ModuleType
from typing import Any, TypeVar

from simnav.errors import ExecutorError, MissingExtraError

log = logging.getLogger(__name__)

RAY_MISSING = "install the ray extra: pip install 'simnav[ray]'"

J = TypeVar("J")


def import_ray() -> ModuleType:
    """The `ray` module, or MissingExtraError naming the extra to install."""
    try:
        import ray  # noqa: PLC0415 - optional dependency
    except ImportError:
        raise MissingExtraError(RAY_MISSING) from None
    return ray


def probe_address(address: str, timeout_s: float = 5.0) -> None:
    """Fail fast on a `host:port` nobody listens on (ray.init would retry for minutes before it gives up).

    "auto" and `ray://` client addresses are left to Ray.

    Raises:
        ExecutorError: the address is malformed or refuses the connection.
    """
    if address == "auto" or "://" in address:
        return
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        raise ExecutorError(f"--address {address!r}: expected auto or host:port, e.g. 10.0.0.5:6379")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise ExecutorError(f"cannot reach a Ray cluster at {address!r}: {exc.strerror or exc} (is `ray start "
                            f"--head` running there, and the port open?)") from None


class RayExecutor:
    """A connection to Ray that maps a function over jobs, one task per job.

    Use `RayExecutor.connect(...)` before writing anything, so that an unreachable cluster fails first, and
    `close()` (or the context manager) afterwards; a Ray instance that this object started is shut down there,
    one it joined is left running.
    """

    def __init__(self, ray: ModuleType, started: bool) -> None:
        self.ray, self.started = ray, started

    @classmethod
    def connect(cls, address: str | None = None, num_cpus: int | None = None) -> RayExecutor:
        """Join the cluster at `address` ("auto" or host:port), or start a local instance when None.

        Args:
            address: the cluster to join; None starts Ray on this machine (or reuses one this process started).
            num_cpus: CPUs of a local instance, i.e. trials at once (default: all cores); ignored when joining.

        Raises:
            MissingExtraError: ray is not installed.
            ExecutorError: the cluster cannot be reached or Ray cannot start.
        """
        ray = import_ray()
        if ray.is_initialized():
            return cls(ray, started=False)
        if address is not None:
            probe_address(address)
        try:
            if address is None:
                ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False,
                         configure_logging=False)
            else:
                ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False)
        except (ConnectionError, RuntimeError, ValueError, TimeoutError) as exc:
            where = f"at {address!r}" if address is not None else "on this machine"
            hint = " (start one with `ray start --head`, or leave --address out to run on this machine)" \
                if address is not None else ""
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ExecutorError(f"cannot reach a Ray cluster {where}: {first}{hint}") from None
        resources = ray.cluster_resources()
        log.info("ray: %s CPUs on %d node(s)", resources.get("CPU", 0), len(ray.nodes()))
        return cls(ray, started=True)

    def cpus(self) -> float:
        """CPUs the cluster has (the most trials that run at once)."""
        return float(self.ray.cluster_resources().get("CPU", 0.0))

    def imap_unordered(self, fn: Callable[[J], Any], jobs: Sequence[J]) -> Iterator[Any]:
        """Submit `fn(job)` for every job as a task; yield the results as they finish.

        A task that dies without returning (its worker killed, a node lost) raises here; `run_job` itself never
        raises, it turns a trial's failure into a row.
        """
        ray = self.ray
        task = ray.remote(num_cpus=1, max_calls=1, max_retries=0)(fn)
        pending = [task.remote(job) for job in jobs]
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                yield ray.get(done[0])
        finally:
            for ref in pending:  # interrupted: do not leave trials running behind the driver's back
                ray.cancel(ref, force=True)

    def close(self) -> None:
        """Shut down the Ray instance if this executor started it."""
        if self.started and self.ray.is_initialized():
            self.ray.shutdown()
        self.started = False

    def __enter__(self) -> RayExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
