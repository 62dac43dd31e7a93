"""Shared helpers for the core tests: independent reference computations and strategies.

The helpers here are written from the specification (eq. 1-5) with plain Python loops,
independently of the library code they check.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

#: Hypothesis settings of the core property tests: few examples, no deadline (the
#: machine is shared), so the suite stays fast. Applied per test, not as a global profile.
#: ``RTLA_HYPOTHESIS_SCALE=20 pytest`` multiplies the example counts for a longer search.
_SCALE = int(os.environ.get("RTLA_HYPOTHESIS_SCALE", "1"))
FAST = settings(
    max_examples=25 * _SCALE, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
#: For the central property (closed form == stepping), a few more examples.
THOROUGH = settings(
    max_examples=60 * _SCALE, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)


def loop_forward(lengths, q) -> np.ndarray:
    """Planar forward kinematics by walking along the links (one configuration)."""
    x = y = angle = 0.0
    for length, joint in zip(lengths, q, strict=True):
        angle += float(joint)
        x += float(length) * math.cos(angle)
        y += float(length) * math.sin(angle)
    return np.array([x, y])


def loop_basis(n_basis: int, duration: float, dt: float, width: float | None = None):
    """Time grid and normalised Gaussian activations of eq. 5, by hand.

    Returns ``(times, G, step)`` with ``G[k, b] = g_b(t_k)``.
    """
    steps = max(1, round(duration / dt))
    step = duration / steps
    times = [k * step for k in range(steps + 1)]
    if n_basis == 1:
        centres = [duration / 2.0]
        w = duration / 2.0 if width is None else width
    else:
        spacing = duration / (n_basis - 1)
        centres = [b * spacing for b in range(n_basis)]
        w = spacing / (2.0 * math.sqrt(math.log(2.0))) if width is None else width
    rows = []
    for t in times:
        exponents = [-((t - c) ** 2) / w**2 for c in centres]
        # the common factor exp(-max) cancels in the normalisation; it keeps narrow
        # kernels far from every centre from underflowing to 0 / 0
        psi = [math.exp(e - max(exponents)) for e in exponents]
        total = sum(psi)
        rows.append([p / total for p in psi])
    return np.array(times), np.array(rows), step


def loop_rollout(theta, start, n_basis, duration, dt, width=None):
    """Semi-implicit Euler from rest, one step at a time, for one theta ``(B, N)``.

    Returns ``(q, qd, qdd)`` on the grid, each ``(M + 1, N)``.
    """
    _, basis, step = loop_basis(n_basis, duration, dt, width)
    theta = np.asarray(theta, dtype=float)
    n = theta.shape[1]
    q = [list(map(float, start))]
    qd = [[0.0] * n]
    qdd = []
    for row in basis:
        qdd.append([sum(row[b] * theta[b, j] for b in range(n_basis)) for j in range(n)])
    for k in range(1, len(basis)):
        velocity = [qd[-1][j] + step * qdd[k][j] for j in range(n)]
        position = [q[-1][j] + step * velocity[j] for j in range(n)]
        qd.append(velocity)
        q.append(position)
    return np.array(q), np.array(qd), np.array(qdd)


def loop_cost(
    lengths,
    goal,
    theta,
    start,
    n_basis=5,
    duration=0.5,
    dt=1 / 50,
    width=None,
    k_reach=1e4,
    k_comfort=1.0,
    k_acc=1e-5,
) -> float:
    """Eq. 1-3 for one roll-out, from the hand-stepped trajectory."""
    q, _, qdd = loop_rollout(theta, start, n_basis, duration, dt, width)
    _, _, step = loop_basis(n_basis, duration, dt, width)
    n = len(lengths)
    position = loop_forward(lengths, q[-1])
    reach = k_reach * float(np.sum((position - np.asarray(goal)) ** 2))
    comfort = k_comfort * max(abs(v) for v in q[-1])
    raw = [n + 1 - j for j in range(1, n + 1)]
    acceleration = 0.0
    for k in range(1, len(qdd)):
        r = k_acc * sum(raw[j] * qdd[k][j] ** 2 for j in range(n)) / sum(raw)
        acceleration += r * step
    return reach + comfort + acceleration


lengths_strategy = st.lists(
    st.floats(0.05, 2.0, allow_nan=False, allow_infinity=False), min_size=1, max_size=6
)


def run_rtla(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    """Run ``python -m rtla ARGS`` with the interpreter running the tests."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    return subprocess.run(
        [sys.executable, "-m", "rtla", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        check=False,
    )
