"""The trajectory a robot executes: the learnt plan resampled at its control rate.

A learnt reach is a plan on the policy's grid ``t_k = k dt`` (``k = 0..M``): the
semi-implicit Euler positions ``q_k`` from rest. :func:`resample_plan` turns it into a
:class:`JointTrajectory` at any control rate: one C^2 cubic spline per joint through
every ``(t_k, q_k)``, clamped to the plan's start velocity (0, at rest) and final
velocity ``qd_M``. Its positions pass through every planned position (so the
trajectory ends exactly at the learnt ``q(T)``), and its velocities, accelerations and
jerks are the spline's own derivatives, consistent with each other as a robot's
interpolator expects. Time scaling is exact for it too: the spline of the scaled plan
is the scaled spline (velocities / s, accelerations / s^2, jerks / s^3).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from rtla.errors import ConfigurationError


@dataclass(frozen=True)
class JointTrajectory:
    """Joint positions and their derivatives sampled at times ``t``.

    Attributes
    ----------
    t : numpy.ndarray
        ``(S,)`` times from the start in s, increasing.
    q, qd, qdd, jerk : numpy.ndarray
        ``(S, N)`` positions (rad), velocities (rad/s), accelerations (rad/s^2) and
        jerks (rad/s^3).
    tau : numpy.ndarray or None
        ``(S, N)`` joint torques (N m) when known (simulated or inverse dynamics).
    joint_names : tuple of str
        The names of the N joints (the URDF's for robots).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    jerk: np.ndarray
    tau: np.ndarray | None = None
    joint_names: tuple[str, ...] = field(default=())

    @property
    def n_joints(self) -> int:
        """Number N of joints."""
        return int(self.q.shape[-1])

    @property
    def duration(self) -> float:
        """The time of the last sample (s)."""
        return float(self.t[-1])

    def with_tau(self, tau: np.ndarray | None) -> JointTrajectory:
        """A copy with the joint torques ``tau`` ``(S, N)``."""
        return JointTrajectory(self.t, self.q, self.qd, self.qdd, self.jerk, tau, self.joint_names)

    def table(self) -> tuple[list[str], np.ndarray]:
        """Header ``t, q1..qN, qd1..qdN, qdd1..qddN[, tau1..tauN]`` and rows (the columns
        of ``trajectory.csv``, plus the torques when known)."""
        n = self.n_joints
        kinds = ("q", "qd", "qdd") + (("tau",) if self.tau is not None else ())
        header = ["t"] + [f"{kind}{i + 1}" for kind in kinds for i in range(n)]
        columns = [self.t, self.q, self.qd, self.qdd]
        if self.tau is not None:
            columns.append(self.tau)
        return header, np.column_stack(columns)


def plan_spline(t: np.ndarray, q: np.ndarray, qd_start: np.ndarray, qd_end: np.ndarray):
    """The clamped cubic spline through a plan's positions ``q`` ``(M + 1, ...)``."""
    return CubicSpline(t, q, axis=0, bc_type=((1, qd_start), (1, qd_end)))


def check_sample_count(duration: float, rate_hz: float) -> int:
    """The samples of a ``duration`` s trajectory at ``rate_hz``; refuses more than 50 M."""
    if not rate_hz > 0 or not np.isfinite(rate_hz):
        raise ConfigurationError(f"control rate must be a number of Hz > 0, got {rate_hz!r}")
    count = int(np.floor(duration * rate_hz + 1e-9))
    if count > 50_000_000:
        raise ConfigurationError(
            f"a {duration:.3g} s trajectory at {rate_hz:g} Hz has {count} samples: too many"
        )
    return count


def control_times(duration: float, rate_hz: float) -> np.ndarray:
    """``0, 1/rate, 2/rate, ...`` up to ``duration``, with ``duration`` itself last."""
    count = check_sample_count(duration, rate_hz)
    times = np.arange(count + 1) / rate_hz
    if duration - times[-1] > 1e-9 / rate_hz:
        times = np.append(times, duration)
    else:
        times[-1] = duration
    return times


def resample_plan(
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    rate_hz: float,
    joint_names: tuple[str, ...] = (),
) -> JointTrajectory:
    """The plan ``(t, q, qd)`` (``(M + 1,)``, ``(M + 1, N)``) at ``rate_hz``.

    Positions, velocities, accelerations and jerks come from one clamped cubic spline
    per joint through every planned position (see the module docstring).
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    if q.ndim != 2 or q.shape[0] != t.size or qd.shape != q.shape:
        raise ConfigurationError(
            f"a plan needs t (M+1,), q and qd (M+1, N); got {t.shape}, {q.shape}, {qd.shape}"
        )
    spline = plan_spline(t, q, qd[0], qd[-1])
    times = control_times(float(t[-1]), rate_hz)
    names = tuple(joint_names) or tuple(f"q{n + 1}" for n in range(q.shape[1]))
    positions = spline(times)
    positions[-1] = q[-1]  # exactly the learnt final configuration
    return JointTrajectory(
        times,
        positions,
        spline(times, 1),
        spline(times, 2),
        spline(times, 3),
        None,
        names,
    )


def spline_peaks(t: np.ndarray, q: np.ndarray, qd: np.ndarray) -> dict[str, np.ndarray]:
    """Exact peaks over the whole movement of the resampled plan(s), per joint.

    ``q`` and ``qd`` are ``(M + 1, ...)`` (any trailing axes: goals x joints); returns
    ``{"velocity", "acceleration", "jerk"}`` of the trailing shape: the largest
    ``|q'|``, ``|q''|``, ``|q'''|`` of the spline anywhere in ``[0, T]`` (per piece:
    the velocity is quadratic, the acceleration linear, the jerk constant).
    """
    t = np.asarray(t, dtype=float)
    spline = plan_spline(
        t, np.asarray(q, float), np.asarray(qd, float)[0], np.asarray(qd, float)[-1]
    )
    c3, c2, c1 = spline.c[0], spline.c[1], spline.c[2]  # per piece: c3 x^3 + c2 x^2 + c1 x + c0
    width = np.diff(t).reshape(-1, *([1] * (c3.ndim - 1)))
    velocity_start = np.abs(c1)
    velocity_end = np.abs(3 * c3 * width**2 + 2 * c2 * width + c1)
    with np.errstate(divide="ignore", invalid="ignore"):
        turning = np.where(c3 != 0, -c2 / (3 * c3), -1.0)
    inside = (turning > 0) & (turning < width)
    velocity_turning = np.where(inside, np.abs(3 * c3 * turning**2 + 2 * c2 * turning + c1), 0.0)
    velocity = np.maximum.reduce([velocity_start, velocity_end, velocity_turning]).max(axis=0)
    acceleration_start = np.abs(2 * c2)
    acceleration_end = np.abs(6 * c3 * width + 2 * c2)
    acceleration = np.maximum(acceleration_start, acceleration_end).max(axis=0)
    jerk = np.abs(6 * c3).max(axis=0)
    return {"velocity": velocity, "acceleration": acceleration, "jerk": jerk}


__all__ = [
    "JointTrajectory",
    "check_sample_count",
    "control_times",
    "plan_spline",
    "resample_plan",
    "spline_peaks",
]
