"""Sizes from the command line that must fit in memory or on disk, checked before any work.

A count such as ``--n 1e12`` is refused with one line naming the flag and the memory
(or disk space) it would need, instead of a ``MemoryError`` deep inside numpy.
The PI^BB sizes (``--updates``, ``--rollouts``) are checked where their arrays are
made, in :func:`rtla.solve`.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from rtla._validate import check_memory, human_bytes
from rtla.errors import ConfigurationError


def check_goal_count(flag: str, count: int, floats_per_goal: int) -> None:
    """``count`` goals of ``floats_per_goal`` numbers each (plus per-goal results) must
    fit in memory; ``count >= 1``."""
    if count < 1:
        raise ConfigurationError(f"{flag} must be >= 1, got {count}")
    check_memory(count * (floats_per_goal + 8) * 8, f"{flag} {count}")


def check_store_size(flag: str, count: int, bytes_per_task: int, out: Path) -> None:
    """``count`` babbling tasks of ``bytes_per_task`` each must fit on the disk of ``out``."""
    needed = count * bytes_per_task
    existing = next((p for p in (out, *out.parents) if p.exists()), Path("."))
    free = shutil.disk_usage(existing).free
    if needed > free:
        raise ConfigurationError(
            f"{flag} {count} would need about {human_bytes(needed)} in the store; "
            f"{human_bytes(free)} are free under {existing}"
        )
