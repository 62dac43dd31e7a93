"""The ``rtla`` command.

Sub-commands live in their own modules and register on :data:`rtla.cli.app.app`.
"""

from __future__ import annotations

import functools
import sys
import warnings
from typing import Any

from rtla.cli import babble as _babble  # noqa: F401  (registers the sub-command)
from rtla.cli import check as _check  # noqa: F401  (registers the sub-command)
from rtla.cli import evaluate as _evaluate  # noqa: F401  (registers the sub-command)
from rtla.cli import pdff as _pdff  # noqa: F401  (registers the sub-command)
from rtla.cli import predict as _predict  # noqa: F401  (registers the sub-command)
from rtla.cli import reach as _reach  # noqa: F401  (registers the sub-command)
from rtla.cli import view as _view  # noqa: F401  (registers the sub-command)
from rtla.cli.app import app
from rtla.cli.common import stderr_console
from rtla.errors import ConfigurationError
from rtla.interrupts import RunInterrupted, handle_signals, received, signal_of

__all__ = ["app", "main"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``rtla`` console script; returns the exit code.

    Bad input (:class:`~rtla.errors.ConfigurationError` or a command-line usage
    error) prints one line on stderr and returns 2, never a traceback. Ctrl-C or
    SIGTERM prints one line (what was kept and how to continue, where the command
    keeps work) and returns 130 or 143 (:mod:`rtla.interrupts`).
    """
    argv = join_multi_value_options(sys.argv[1:] if argv is None else list(argv))
    if not argv:
        argv = ["--help"]
    try:
        with handle_signals():
            code = _run(argv)
    except KeyboardInterrupt as interrupt:  # between the handlers and the command
        _error_line("interrupted")
        return 128 + signal_of(interrupt)
    return code


def _run(argv: list[str]) -> int:
    """Run the command line ``argv``; every expected failure becomes a line and a code."""
    caught: list[str] = []
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = lambda message, *args, **kwargs: caught.append(str(message))
            refuse_empty_paths(argv)
            code = _command().main(args=argv, standalone_mode=False, prog_name="rtla")
        _warning_lines(caught)
    except RunInterrupted as interrupt:
        _error_line(str(interrupt))
        return interrupt.exit_code
    except ConfigurationError as error:
        _error_line(str(error))
        return 2
    except OSError as error:  # the file system refused (an --out that is a file, ...)
        where = f": {error.filename}" if error.filename else ""
        _error_line(f"{error.strerror or error}{where}")
        return 2
    except MemoryError:
        _error_line("out of memory: the sizes given need more memory than this machine has")
        return 2
    except KeyboardInterrupt as interrupt:
        _error_line("interrupted")
        return 128 + signal_of(interrupt)
    except Exception as error:
        # Usage errors of the command-line parser carry exit_code and format_message.
        exit_code = getattr(error, "exit_code", None)
        format_message = getattr(error, "format_message", None)
        if callable(format_message) and isinstance(exit_code, int):
            _error_line(format_message())
            return exit_code
        if type(error).__name__ == "Abort":
            _error_line("interrupted")
            return 128 + (received() or 2)
        raise
    if received() is not None:  # the framework turned the interruption into exit 130
        _error_line("interrupted")
        return 128 + int(received() or 2)
    return code if isinstance(code, int) else 0


#: Options whose value is a path: an empty one would silently mean the current directory.
PATH_OPTIONS = ("--out", "--goals", "--limits", "--config", "--store")


def refuse_empty_paths(argv: list[str]) -> None:
    """Refuse ``--out ''`` (and every path option given an empty value)."""
    for i, token in enumerate(argv):
        name, equals, value = token.partition("=")
        if name in PATH_OPTIONS and (
            (equals and not value.strip())
            or (not equals and i + 1 < len(argv) and not argv[i + 1].strip())
        ):
            raise ConfigurationError(f"{name} must name a path, got ''")


def _warning_lines(messages: list[str]) -> None:
    """Numerical warnings of a successful run, one line each (no source lines)."""
    for message in list(dict.fromkeys(messages))[:3]:
        stderr_console.print(
            f"rtla: warning: {' '.join(message.split())}", highlight=False, markup=False
        )


#: Options that take one number per axis or joint (``--goal X Y``, ``--start Q1 .. QN``).
MULTI_VALUE_OPTIONS = ("--goal", "--start")


def _is_value(token: str) -> bool:
    if not token.startswith("-"):
        return True
    try:
        float(token)
    except ValueError:
        return False
    return True


def join_multi_value_options(argv: list[str]) -> list[str]:
    """Turn ``--goal 0.4 0.5`` into ``--goal 0.4,0.5`` so the parser sees one value.

    Values are the tokens after the option up to the next option (negative numbers
    count as values).
    """
    joined: list[str] = []
    i = 0
    while i < len(argv):
        token = argv[i]
        joined.append(token)
        i += 1
        if token in MULTI_VALUE_OPTIONS:
            values = []
            while i < len(argv) and _is_value(argv[i]) and not argv[i].startswith("--"):
                values.append(argv[i])
                i += 1
            joined.append(",".join(values))
    return joined


def _error_line(message: str) -> None:
    stderr_console.print(
        f"rtla: error: {' '.join(message.split())}", highlight=False, markup=False, soft_wrap=True
    )


def _console_main() -> None:
    sys.exit(main())


@functools.cache
def _command() -> Any:
    """The click command of :data:`app`, built once (typer rebuilds it on every call,
    which costs more than most refusals)."""
    import typer

    return typer.main.get_command(app)
