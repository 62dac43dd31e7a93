"""Process groups of the fault tests: which processes of a run still live, and the
assertion that none survived it (``/proc``: Linux only)."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path


def group_members(pgid: int) -> list[int]:
    """Live processes of process group ``pgid`` (zombies and this process excluded)."""
    members = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        if int(fields[2]) == pgid and fields[0] != "Z" and int(entry.name) != os.getpid():
            members.append(int(entry.name))
    return members


def assert_no_survivor(pgid: int, within_s: float = 10.0) -> None:
    """Wait up to ``within_s`` for the group to end; kill and fail on any survivor."""
    deadline = time.monotonic() + within_s
    while (left := group_members(pgid)) and time.monotonic() < deadline:
        time.sleep(0.05)
    for pid in left:  # leave no orphan behind the failing test either
        os.kill(pid, signal.SIGKILL)
    assert not left, f"processes {left} survived their run"
