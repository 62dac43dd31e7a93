"""The ``rtla`` program (``rtla`` and ``python -m rtla``): the command line, with its
signal handlers installed before the command line is imported.

Before this module runs, Python imports the :mod:`rtla` package, whose first import
(:mod:`rtla._startup`) already makes a signal print one line and end the program with
``128 + N``; :func:`run` replaces that with the command's handlers
(:func:`rtla.interrupts.install`), which unwind what the command does."""

from __future__ import annotations

import sys

from rtla import interrupts


def run() -> None:
    """Install the signal handlers, run the command line, exit with its code."""
    interrupts.install()
    try:
        from rtla.cli import main
    except KeyboardInterrupt as interrupt:  # while the command line was being imported
        print("rtla: error: interrupted", file=sys.stderr)
        sys.exit(128 + interrupts.signal_of(interrupt))
    code = main()  # it disarms the handlers when the command has returned
    interrupts.ignore()
    sys.exit(code)


if __name__ == "__main__":
    run()
