"""What an interrupted or failed ``rtla babble`` kept, said in its one line.

:func:`kept_on_failure` wraps the run: Ctrl-C or SIGTERM becomes a
:class:`rtla.interrupts.RunInterrupted` (exit 130 / 143), a refused write (disk full)
an :class:`OSError` (exit 2), each with a line saying how many tasks the store kept,
the training checkpoint if one was written, and that ``--resume`` continues.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from pathlib import Path

from rtla.interrupts import RunInterrupted, signal_of
from rtla.store import STORE_NAME, BabbleStore, store_started


def kept(out: Path, goals: int) -> str | None:
    """What ``out`` holds of a run of ``goals`` tasks (None: nothing)."""
    path = out / STORE_NAME
    try:
        if not store_started(path):
            return None
        with BabbleStore.open(path, read_only=True) as store:
            done = store.n_tasks()
    except Exception:  # a description only: never hide the interruption behind it
        return None
    said = f"{done} of {goals} tasks kept in {path}"
    from rtla.babbling.run import CHECKPOINT_NAME
    from rtla.rtm.amortised.checkpoint import saved_step

    step = saved_step(out / CHECKPOINT_NAME)
    if step is not None:
        said += f" and the model's training at step {step} in {out / CHECKPOINT_NAME}"
    return said


@contextlib.contextmanager
def kept_on_failure(out: Path, goals: int) -> Iterator[None]:
    """Turn an interruption or a refused write inside the block into one line of what
    was kept (see the module notes)."""
    try:
        yield
    except KeyboardInterrupt as interrupt:
        signum = signal_of(interrupt)
        what = kept(out, goals)
        then = "; run the same command with --resume to continue" if what else ""
        name = signal.Signals(signum).name
        raise RunInterrupted(
            f"interrupted ({name}): {what or 'no task was finished'}{then}", signum
        ) from None
    except OSError as error:
        what = kept(out, goals)
        if what is None:
            raise
        where = f": {error.filename}" if error.filename else ""
        raise OSError(
            error.errno,
            f"{error.strerror or error}{where}; {what}; once the cause is fixed, run the "
            "same command with --resume to continue",
        ) from None
