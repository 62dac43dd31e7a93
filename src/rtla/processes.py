"""Process hygiene for worker processes: die with the parent, leave signals to it, one
BLAS thread.

A local worker (:class:`rtla.parallel.LocalBackend`) runs :func:`worker_initialiser`
first: on Linux it asks the kernel to send it SIGKILL when its parent dies
(``prctl(PR_SET_PDEATHSIG)``), so killing ``rtla babble`` even with SIGKILL leaves no
worker behind; it ignores SIGINT (a Ctrl-C reaches the whole process group: the parent
stops the workers) and takes SIGTERM's default action (a forked worker would otherwise
inherit the parent's handler); and it pins the BLAS and OpenMP thread pools to one
thread (:func:`pin_blas_threads`).

One BLAS thread everywhere results must match: a BLAS that splits a product over
threads may sum it in another order, which changes the last bits. Ray starts its
workers with one OpenMP thread, local workers inherit the parent's pools and the
serial backend runs in the parent, so :func:`single_blas_thread` wraps the work that
must be identical on every backend (one babbling chunk).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
from collections.abc import Iterator

#: ``PR_SET_PDEATHSIG`` of ``<linux/prctl.h>``.
_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int) -> bool:
    """Ask the kernel for SIGKILL when the parent dies (Linux; False elsewhere).

    Exits at once if the parent ``parent_pid`` has already gone (it may die between the
    fork and this call).
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        done = libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    except (OSError, AttributeError):  # pragma: no cover - no prctl
        return False
    if os.getppid() != parent_pid:
        os._exit(1)
    return bool(done)


def pin_blas_threads() -> None:
    """Limit every BLAS / OpenMP thread pool of this process to one thread, for good."""
    with contextlib.suppress(ImportError):
        from threadpoolctl import threadpool_limits

        threadpool_limits(limits=1)


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """One BLAS / OpenMP thread inside the block (the former limits after it)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        yield
        return
    with threadpool_limits(limits=1):
        yield


def worker_initialiser(parent_pid: int) -> None:
    """Run first in every local worker process: die with the parent, SIGINT ignored,
    SIGTERM at its default action, one BLAS thread."""
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    pin_blas_threads()


__all__ = ["die_with_parent", "pin_blas_threads", "single_blas_thread", "worker_initialiser"]
