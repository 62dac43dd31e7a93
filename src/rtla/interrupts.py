"""Ctrl-C and SIGTERM in the ``rtla`` command: one line saying what was kept, exit 128+N.

:func:`handle_signals` makes SIGINT and SIGTERM raise :class:`Interrupted` (a
:class:`KeyboardInterrupt`, so every ``with`` block unwinds: workers are stopped,
stores closed) and ignores a repeated signal while the command winds down. A command
that keeps work across runs (``rtla babble``) turns the interruption into a
:class:`RunInterrupted` whose message says what was kept and how to continue;
:func:`rtla.cli.main` prints that line (or ``interrupted``) and returns ``128 + N``
(130 for SIGINT, 143 for SIGTERM).

The program itself (:func:`rtla.__main__.run`, behind ``rtla`` and ``python -m rtla``)
installs the handlers (:func:`install`) before it imports the command line (most of
its start-up), and ignores the signals once the command has returned (:func:`ignore`):
a signal then changes nothing. This module imports nothing of rtla, so that it can
come first.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from types import FrameType
from typing import Any

#: The signals turned into :class:`Interrupted`.
HANDLED = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived (``signum``)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class RunInterrupted(Exception):
    """A command was interrupted; ``message`` says what was kept, ``exit_code`` is 128+N."""

    def __init__(self, message: str, signum: int = signal.SIGINT) -> None:
        super().__init__(message)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        """``128 + signal number``."""
        return 128 + int(self.signum)


#: The signal that interrupted the current command (None: none yet).
_received: list[int] = []


def received() -> int | None:
    """The signal that interrupted the current command, if any."""
    return _received[0] if _received else None


def signal_of(interrupt: BaseException) -> int:
    """The signal number of ``interrupt`` (SIGINT for a plain KeyboardInterrupt)."""
    return int(getattr(interrupt, "signum", received() or signal.SIGINT))


#: Whether a signal raises now (False once the command has returned).
_armed = [False]


#: The re-delivery delay of an interruption Python lost (s).
_DEFER_S = 0.002


def _raise(signum: int, frame: FrameType | None) -> None:
    if _received or not _armed[0]:  # winding down already, or nothing left to stop
        return
    _received.append(signum)
    raise Interrupted(signum)


def _unraisable(unraisable: Any) -> None:
    """``sys.unraisablehook``: an :class:`Interrupted` that Python lost -- raised inside
    a weakref callback (importlib's module locks, during a lazy import) or a finaliser,
    where Python would print it as "Exception ignored" with a traceback and go on -- is
    raised again a moment later instead; anything else goes to the former hook."""
    if isinstance(unraisable.exc_value, Interrupted) and _armed[0]:
        _defer()
        return
    _former_hook[0](unraisable)


#: The unraisable hook :func:`_unraisable` replaced.
_former_hook: list[Callable[[Any], object]] = [sys.__unraisablehook__]


def _hook_unraisable() -> None:
    if sys.unraisablehook is not _unraisable:
        _former_hook[0] = sys.unraisablehook
        sys.unraisablehook = _unraisable


def _defer() -> None:
    """Raise the received signal's :class:`Interrupted` again a moment later (SIGALRM)."""
    if not hasattr(signal, "setitimer"):  # no interval timer: check() raises it later
        return
    signal.signal(signal.SIGALRM, _deferred)
    signal.setitimer(signal.ITIMER_REAL, _DEFER_S)


def _deferred(signum: int, frame: FrameType | None) -> None:
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    if _received and _armed[0]:
        raise Interrupted(_received[0])  # lost again: the hook defers it again


@contextlib.contextmanager
def handle_signals() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` inside the block (main thread only;
    elsewhere nothing changes). The former handlers are restored after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    former = {signum: signal.signal(signum, _raise) for signum in HANDLED}
    former_hook = sys.unraisablehook
    _hook_unraisable()
    _armed[0] = True
    try:
        check()  # a signal during the program's start-up whose exception was lost
        yield
    finally:
        _armed[0] = False  # first: a signal from here on changes nothing
        for signum, handler in former.items():
            signal.signal(signum, handler)
        sys.unraisablehook = former_hook
        _received.clear()


def check() -> None:
    """Raise :class:`Interrupted` if a signal arrived whose exception was lost (raised
    inside a finaliser or a library's catch-all); called where a command reports
    progress, so such a signal still stops it."""
    if _received and _armed[0]:
        raise Interrupted(_received[0])


def install() -> None:
    """SIGINT and SIGTERM raise :class:`Interrupted` from now on (the program's start)."""
    _received.clear()
    _armed[0] = True
    _hook_unraisable()
    for signum in HANDLED:
        signal.signal(signum, _raise)


def ignore() -> None:
    """SIGINT and SIGTERM are ignored from now on (the program's end)."""
    for signum in HANDLED:
        signal.signal(signum, signal.SIG_IGN)


__all__ = [
    "Interrupted",
    "RunInterrupted",
    "check",
    "handle_signals",
    "ignore",
    "install",
    "received",
    "signal_of",
]
