"""Execution backends: run independent work items serially, in local processes or on Ray.

Every backend has the same shape: ``map_unordered(function, payloads)`` yields the
results as they finish (in any order; callers key them by a field of the payload),
and the backend is a context manager that releases its workers. ``function`` must
be a module-level function and payloads and results picklable plain data (numpy arrays,
numbers, strings, and dicts or dataclasses of them). The backends know nothing of what
they run.

``serial``
    In this process, one after the other (no start-up cost; for tests and debugging).
``local`` (default)
    A :class:`concurrent.futures.ProcessPoolExecutor` with ``workers`` processes
    (default: all cores), forked where the platform allows (else spawned). Each worker
    runs :func:`rtla.processes.worker_initialiser` first: it dies with its parent (even
    a SIGKILLed one, on Linux), leaves SIGINT to the parent and uses one BLAS thread.
    Leaving the backend on an exception (Ctrl-C, SIGTERM, a failed write) stops the
    workers at once instead of waiting for the items in flight.
``ray``
    Ray tasks: ``ray.init(address=...)`` joins a cluster, without an address a local
    one with ``num_cpus=workers`` is started (and shut down afterwards); one warm-up
    task per CPU (``warm_up``, a module-level callable of no arguments given by the
    caller, e.g. one that imports the code the work items need) starts the workers
    before the real work. Ray is imported only when
    this backend is used (``pip install "ray[default]"``).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

from rtla._validate import integer
from rtla.errors import ConfigurationError
from rtla.processes import worker_initialiser

BACKENDS = ("serial", "local", "ray")

#: A warm-up task: a module-level callable of no arguments, run once per Ray CPU.
WarmUp = Callable[[], object]

#: How local workers start: ``fork`` where available (fast, works from any script),
#: else ``spawn``.
_START_METHOD = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class SerialBackend:
    """Run every payload in this process, in order."""

    name = "serial"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = 1

    def map_unordered(self, function: Callable[[Any], Any], payloads: Iterable[Any]) -> Iterator:
        """Yield ``function(payload)`` for each payload."""
        for payload in payloads:
            yield function(payload)

    def close(self) -> None:
        """Nothing to release."""

    def __enter__(self) -> SerialBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class LocalBackend(SerialBackend):
    """A pool of ``workers`` local processes (spawned once, reused)."""

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = _workers(workers)
        self._pool: ProcessPoolExecutor | None = None

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=multiprocessing.get_context(_START_METHOD),
                initializer=worker_initialiser,
                initargs=(os.getpid(),),
            )
        return self._pool

    def map_unordered(self, function: Callable[[Any], Any], payloads: Iterable[Any]) -> Iterator:
        """Submit every payload; yield results as they complete."""
        pool = self._executor()
        pending: set[Future] = {pool.submit(function, payload) for payload in payloads}
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    yield future.result()
        finally:
            for future in pending:
                future.cancel()

    def close(self) -> None:
        """Shut the worker processes down."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def terminate(self) -> None:
        """Stop the worker processes now, losing the work items in flight (``close``
        would first finish every item already handed to a worker)."""
        if self._pool is not None:
            for process in list((getattr(self._pool, "_processes", None) or {}).values()):
                process.terminate()
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __exit__(self, *exception: object) -> None:
        # Ctrl-C, SIGTERM or an error: do not wait for the items in flight (a dynamic
        # chunk takes minutes, and its result could not be kept).
        if exception and exception[0] is not None:
            self.terminate()
        self.close()


class RayBackend(SerialBackend):
    """Ray tasks on a cluster (``address``) or on a local cluster of ``workers`` CPUs."""

    name = "ray"

    def __init__(
        self,
        workers: int | None = None,
        address: str | None = None,
        warm_up: WarmUp | None = None,
    ) -> None:
        try:
            import ray
        except ImportError:
            raise ConfigurationError(
                'the ray backend needs Ray: pip install "ray[default]>=2.9,<3" '
                "(or use --backend local)"
            ) from None
        self._ray = ray
        self.workers = _workers(workers)
        self._started = False
        if not ray.is_initialized():
            options: dict[str, Any] = {"log_to_driver": False, "configure_logging": False}
            if address is not None:
                ray.init(address=address, **options)
            else:
                ray.init(num_cpus=self.workers, include_dashboard=False, **options)
            self._started = True
        self._remote: dict[Callable, Any] = {}
        # Start one worker per CPU (running the caller's warm-up there, or a no-op), so
        # that the first work items do not pay for worker start-up.
        task = ray.remote(num_cpus=1)(warm_up if warm_up is not None else _start_worker)
        ray.get([task.remote() for _ in range(self.workers)])

    def map_unordered(self, function: Callable[[Any], Any], payloads: Iterable[Any]) -> Iterator:
        """Launch one Ray task per payload; yield results as they complete."""
        ray = self._ray
        remote = self._remote.get(function)
        if remote is None:
            remote = self._remote[function] = ray.remote(num_cpus=1)(function)
        pending = [remote.remote(payload) for payload in payloads]
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for reference in done:
                    yield ray.get(reference)
        finally:
            for reference in pending:
                ray.cancel(reference)

    def close(self) -> None:
        """Shut the local cluster down if this backend started it."""
        if self._started:
            self._ray.shutdown()
            self._started = False


def _start_worker() -> int:
    """The default Ray warm-up task: nothing but starting the worker."""
    return os.getpid()


def _workers(workers: int | None) -> int:
    return default_workers() if workers is None else integer(workers, "workers", minimum=1)


def make_backend(
    name: str,
    workers: int | None = None,
    address: str | None = None,
    warm_up: WarmUp | None = None,
) -> SerialBackend:
    """The backend called ``name`` (``serial``, ``local`` or ``ray``).

    ``warm_up`` is run once per CPU when a Ray backend starts (ignored by the others).
    """
    if name == "serial":
        return SerialBackend()
    if name == "local":
        return LocalBackend(workers)
    if name == "ray":
        return RayBackend(workers, address, warm_up)
    raise ConfigurationError(f"backend must be one of {', '.join(BACKENDS)}; got {name!r}")
