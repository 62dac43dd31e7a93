"""Many learnt reaches made executable at once (``rtla predict --goals``).

:func:`executable_reaches` is :func:`rtla.execute.executable_reach` for G reaches of one
arm and one set of settings, vectorised over the goals: one closed-form roll-out of every
plan, one clamped cubic spline through all of them (scipy solves its banded system for
every joint of every goal at once), one evaluation at the control rate, one pass of the
limit checks (:func:`rtla.execute.limits.check_limits_batch`) and of the self-collision
prefilter. Every number equals the one goal-at-a-time path's bit for bit: the spline's
coefficients, its values and the margins are computed element by element, and the
reductions taken per goal are minima, maxima and counts (exact in any order).

``duration="auto"`` gives each goal its own duration, so its own time grid and sample
count: those reaches are made executable one at a time (the per-goal path).
"""

from __future__ import annotations

import numpy as np

from rtla.arms.base import Arm, JointLimits
from rtla.errors import ConfigurationError
from rtla.execute.dynamics import InverseDynamics
from rtla.execute.limits import check_limits_batch
from rtla.execute.plan import DEFAULT_CONTROL_RATE_HZ, ExecutableReach, executable_reach
from rtla.execute.timing import time_scaled
from rtla.execute.trajectory import JointTrajectory, control_times, plan_spline
from rtla.reach_settings import ReachSettings
from rtla.rollout.kinematic import ClosedFormRollout


def _factor(duration: float | None, nominal: float) -> float:
    if duration is None:
        return 1.0
    if not float(duration) > 0:
        raise ConfigurationError(f"duration must be > 0 s, got {duration!r}")
    return float(duration) / nominal


def executable_reaches(
    arm: Arm,
    settings: ReachSettings,
    starts: np.ndarray,
    thetas: np.ndarray,
    *,
    duration: float | str | None = None,
    control_rate_hz: float = DEFAULT_CONTROL_RATE_HZ,
    dynamics: InverseDynamics | None = None,
    limits: JointLimits | None = None,
    self_collision: bool = False,
) -> list[ExecutableReach]:
    """G learnt reaches made executable: ``[executable_reach(arm, settings, starts[i],
    thetas[i], ...) for i in range(G)]``, computed for all goals at once.

    Parameters
    ----------
    arm, settings
        The arm and the settings the reaches were learnt with.
    starts, thetas
        ``(G, N)`` starts and ``(G, B, N)`` thetas (kinematic plans).
    duration, control_rate_hz, dynamics, limits, self_collision
        As for :func:`rtla.execute.executable_reach`.
    """
    starts = np.asarray(starts, dtype=float)
    thetas = np.asarray(thetas, dtype=float)
    count = thetas.shape[0]
    if isinstance(duration, str):
        if duration != "auto":
            raise ConfigurationError(f"duration must be a number of s or 'auto', got {duration!r}")
        return [
            executable_reach(
                arm,
                settings,
                starts[i],
                thetas[i],
                duration=duration,
                control_rate_hz=control_rate_hz,
                dynamics=dynamics,
                limits=limits,
                self_collision=self_collision,
            )
            for i in range(count)
        ]
    limits = arm.limits if limits is None else limits
    basis = settings.basis()
    nominal = float(basis.duration)
    factor = _factor(duration, nominal)
    if count == 0:
        return []
    plan = ClosedFormRollout(basis).trajectory(thetas, starts)  # (G, M + 1, N)
    plan_q = np.moveaxis(plan.q, 0, 1)  # (M + 1, G, N): the spline's axis first
    plan_qd = np.moveaxis(plan.qd / factor, 0, 1)
    spline = plan_spline(plan.t * factor, plan_q, plan_qd[0], plan_qd[-1])
    times = control_times(float(plan.t[-1] * factor), control_rate_hz)
    positions = spline(times)  # (S, G, N): time first, as the spline evaluates
    positions[-1] = plan_q[-1]  # exactly the learnt final configurations
    q, qd, qdd, jerk = positions, spline(times, 1), spline(times, 2), spline(times, 3)
    tau = None if dynamics is None else dynamics.torques(q, qd, qdd)
    names = tuple(arm.joint_names) or tuple(f"q{n + 1}" for n in range(q.shape[-1]))
    reports = check_limits_batch(times, q, qd, qdd, jerk, tau, limits, names)
    collisions: list[dict | None] = [None] * count
    if self_collision:
        from rtla.collision.terms import path_reports

        collisions = list(path_reports(arm, times, np.moveaxis(q, 1, 0)))
    scaled_settings, _ = time_scaled(settings, thetas[:1], factor)
    scaled_thetas = thetas / factor**2
    return [
        ExecutableReach(
            scaled_settings,
            scaled_thetas[i],
            factor,
            nominal,
            JointTrajectory(  # views of the chunk's arrays: goal i's column
                times,
                q[:, i],
                qd[:, i],
                qdd[:, i],
                jerk[:, i],
                None if tau is None else tau[:, i],
                names,
            ),
            reports[i],
            {},
            collisions[i],
        )
        for i in range(count)
    ]


__all__ = ["executable_reaches"]
