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
import threading
from collections.abc import Iterator
from types import FrameType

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


#: Where an exception raised by a signal handler is lost: Python prints it as
#: "Exception ignored in ..." with a traceback and goes on (importlib's weakref
#: callback that drops a module lock, which a signal during a lazy import can hit;
#: finalisers).
_SWALLOWING_FILE = "<frozen importlib._bootstrap>"
#: The re-delivery delay of a signal deferred out of such a frame (s).
_DEFER_S = 0.002


def _swallowing(frame: FrameType | None) -> bool:
    """Whether ``frame`` or one of its callers is a frame whose exceptions are lost."""
    while frame is not None:
        code = frame.f_code
        if code.co_name == "__del__" or (
            code.co_name == "cb" and code.co_filename == _SWALLOWING_FILE
        ):
            return True
        frame = frame.f_back
    return False


def _raise(signum: int, frame: FrameType | None) -> None:
    if _received or not _armed[0]:  # winding down already, or nothing left to stop
        return
    _received.append(signum)
    if _swallowing(frame):  # raised here it would be printed and lost: a moment later
        _defer()
        return
    raise Interrupted(signum)


def _defer() -> None:
    """Raise the received signal's :class:`Interrupted` a moment later (SIGALRM)."""
    if not hasattr(signal, "setitimer"):  # no interval timer: check() raises it later
        return
    signal.signal(signal.SIGALRM, _deferred)
    signal.setitimer(signal.ITIMER_REAL, _DEFER_S)


def _deferred(signum: int, frame: FrameType | None) -> None:
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    if not (_received and _armed[0]):
        return
    if _swallowing(frame):
        _defer()
        return
    raise Interrupted(_received[0])


@contextlib.contextmanager
def handle_signals() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` inside the block (main thread only;
    elsewhere nothing changes). The former handlers are restored after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    former = {signum: signal.signal(signum, _raise) for signum in HANDLED}
    _armed[0] = True
    try:
        check()  # a signal during the program's start-up whose exception was lost
        yield
    finally:
        _armed[0] = False  # first: a signal from here on changes nothing
        for signum, handler in former.items():
            signal.signal(signum, handler)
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
