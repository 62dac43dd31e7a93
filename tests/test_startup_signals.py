"""Signals in the first moments of ``python -m rtla`` (issue 12): one line, 130 or 143.

Before the command line is imported, Python imports the ``rtla`` package (numpy,
scipy, ...: most of the start-up). A SIGINT or SIGTERM at any moment from the
package's first line on must give ``rtla: error: interrupted`` as the last stderr
line, exit code 130 (SIGINT) or 143 (SIGTERM), no traceback and no surviving process.

The moments are seeded delays from 0 to 1.2 s after the package's first import has
run (``rtla._startup``, the module that guards the start-up), seen on stderr with
Python's ``-X importtime``: Python writes each module's line once it is imported,
without buffering. What comes before it is Python's own start-up (``site`` and the
``.pth`` files of the environment), which rtla cannot reach; docs/reliability.md says
what happens there. The command is a reach long enough to outlive every delay, so the
late moments fall inside the command itself.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import rtla
from process_groups import assert_no_survivor
from rtla import _startup

SRC = Path(__file__).resolve().parents[1] / "src"
ENV = {**os.environ, "PYTHONPATH": str(SRC), "OMP_NUM_THREADS": "1"}
REACH = ["reach", "--arm", "planar:1,1", "--goal", "0.5", "0.5", "--updates", "20000", "--json"]
#: The module whose import line (``-X importtime``) says the start-up guard is in place.
CUE = "rtla._startup"
pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="signals, /proc")


def _imported(stderr: bytes, module: str) -> bool:
    """Whether ``-X importtime`` has written the line of ``module``."""
    lines = stderr.decode(errors="replace").splitlines()
    return any(
        line.startswith("import time:") and line.split("|")[-1].strip() == module
        for line in lines[:-1] + ([lines[-1]] if stderr.endswith(b"\n") else [])
    )


def _signalled_at(signum: int, delay_s: float) -> tuple[int, str]:
    """Start ``python -X importtime -m rtla reach ...`` in a session of its own, send
    ``signum`` ``delay_s`` after its start-up guard was imported; its code and stderr."""
    process = subprocess.Popen(
        [sys.executable, "-X", "importtime", "-m", "rtla", *REACH],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=ENV,
        start_new_session=True,
    )
    assert process.stderr is not None
    seen, deadline = b"", time.monotonic() + 60
    try:
        while not _imported(seen, CUE):  # the guard is in place once its line is out
            assert time.monotonic() < deadline, "the start-up never imported rtla._startup"
            if select.select([process.stderr], [], [], 1.0)[0]:
                chunk = os.read(process.stderr.fileno(), 65536)
                assert chunk, f"rtla ended before its start-up guard: {seen.decode()[-2000:]}"
                seen += chunk
        time.sleep(delay_s)
        os.kill(process.pid, signum)
        _, rest = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
        assert_no_survivor(process.pid)
    return process.returncode, (seen + rest).decode()


def _delays() -> list[float]:
    """Seeded moments from 0 to 1.2 s after the guard (0 itself among them)."""
    rng = np.random.default_rng(12)
    return [0.0, *np.sort(rng.uniform(0.0, 1.2, 7)).round(3).tolist()]


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_at_any_moment_of_the_start_up_is_one_line_and_128_plus_n(signum):
    outcomes = []
    for delay in _delays():
        code, stderr = _signalled_at(signum, delay)
        lines = [line for line in stderr.splitlines() if not line.startswith("import time:")]
        outcomes.append((delay, code, lines[-1:]))
        assert "Traceback" not in stderr and "Exception ignored" not in stderr, (delay, stderr)
        assert code == 128 + signum, (delay, code, lines[-3:])
        assert lines and lines[-1].startswith("rtla: error: interrupted"), (delay, lines[-3:])
    assert len(outcomes) == len(_delays())


def test_importing_rtla_as_a_library_leaves_the_signals_alone():
    """The guard is for the program only: in this (pytest) process nothing changed."""
    assert not _startup.is_program()
    assert signal.getsignal(signal.SIGINT) is not _startup._end
    assert signal.getsignal(signal.SIGTERM) is not _startup._end
    assert rtla.__version__


@pytest.mark.parametrize(
    ("argv", "module"),
    [
        (["python", "-m", "rtla", "babble"], "rtla"),
        (["python", "-X", "importtime", "-W", "error", "-m", "rtla"], "rtla"),
        (["python", "-mrtla", "--version"], "rtla"),
        (["python", "-u", "-B", "-m", "rtla.cli"], "rtla.cli"),
        (["python", "-um", "rtla"], "rtla"),
        (["python", "-c", "import rtla", "-m", "rtla"], None),
        (["python", "script.py", "-m", "rtla"], None),
        (["python", "-Ximporttime", "script.py"], None),
    ],
)
def test_the_module_of_dash_m_is_read_from_pythons_command_line(argv, module):
    assert _startup._module_after_m(argv) == module


def test_a_console_script_is_the_program_and_a_user_script_is_not(tmp_path):
    """pip's console script ``rtla`` (``from rtla.__main__ import run``) is guarded from
    the package's first import on; a script of the user's that imports rtla is not."""
    probe = (
        "import signal, rtla._startup as s\nprint(s.is_program(), signal.getsignal(15) is s._end)\n"
    )
    script = tmp_path / "rtla_user.py"
    script.write_text("import rtla\n" + probe)
    console = tmp_path / "rtla"
    console.write_text("import re\nimport sys\nfrom rtla.__main__ import run\n" + probe)
    for path, expected in ((script, "False False"), (console, "True True")):
        done = subprocess.run([sys.executable, str(path)], capture_output=True, text=True, env=ENV)
        assert done.returncode == 0 and done.stdout.strip() == expected, done.stderr
