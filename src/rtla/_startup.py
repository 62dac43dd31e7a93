"""The first moments of the ``rtla`` program: a signal while it starts is one line.

``python -m rtla`` and the ``rtla`` console script both import the :mod:`rtla`
package (numpy, scipy and the rest: most of the start-up) before
:func:`rtla.__main__.run` can install the command's signal handlers
(:mod:`rtla.interrupts`). This module is the package's first import: when this
process is the ``rtla`` program, it makes SIGINT and SIGTERM print
``rtla: error: interrupted`` and end the process at once with ``128 + N`` (130, 143)
until :func:`rtla.__main__.run` installs the command's handlers. Nothing has been
done yet at that point (no file written, no worker started), so ending at once loses
nothing. It imports only the standard library's ``os``, ``signal`` and ``sys``.

When rtla is imported as a library (``import rtla`` in a script, a notebook, the
tests), nothing changes: the program is recognised by Python's own record of how it
was started (``sys.orig_argv``: ``-m rtla``) or by the console script that imports
:func:`rtla.__main__.run`.
"""

from __future__ import annotations

import os
import signal
import sys
from types import FrameType

#: The line a signal during the start-up prints (the one :func:`rtla.cli.main` prints).
LINE = b"rtla: error: interrupted\n"
#: The signals handled.
SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: The console script's import of the program (pip's and setuptools' wrappers).
_ENTRY = "from rtla.__main__ import run"


#: Python's options that take the next argument as their value.
_WITH_VALUE = ("-X", "-W", "--check-hash-based-pycs")


def _module_after_m(argv: list[str]) -> str | None:
    """The module name of ``python [options] -m NAME ...`` (``-mNAME`` too), else None."""
    index = 1
    while index < len(argv):
        argument = argv[index]
        if argument == "-m":
            return argv[index + 1] if index + 1 < len(argv) else None
        if argument in _WITH_VALUE:
            index += 2
            continue
        if not argument.startswith("-") or argument == "-" or argument.startswith("-c"):
            return None  # a script, stdin or a command: no -m
        if not argument.startswith("--") and "m" in argument[1:]:  # -m among short flags
            flags, _, name = argument[1:].partition("m")
            if all(flag in "bBdEhiIOPqsSuvVx" for flag in flags):
                return name or (argv[index + 1] if index + 1 < len(argv) else None)
        index += 1
    return None


def is_program() -> bool:
    """Whether this process is starting the ``rtla`` program (not importing a library)."""
    if sys.argv[:1] == ["-m"]:  # Python is locating the module of -m: is it rtla?
        return _module_after_m(list(getattr(sys, "orig_argv", []))) == "rtla"
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if not path or not os.path.basename(path).startswith("rtla"):
        return False
    try:
        with open(path, encoding="utf-8") as script:
            return _ENTRY in script.read(4096)
    except (OSError, UnicodeDecodeError):
        return False


def _end(signum: int, frame: FrameType | None) -> None:
    """One line, then the process ends with ``128 + signum`` (nothing to unwind yet)."""
    try:
        os.write(2, LINE)
    finally:
        os._exit(128 + signum)


def guard() -> None:
    """SIGINT and SIGTERM end the process with one line from now on (the program's
    first moments; :func:`rtla.interrupts.install` replaces this)."""
    for signum in SIGNALS:
        signal.signal(signum, _end)


if is_program():
    guard()

__all__ = ["LINE", "guard", "is_program"]
