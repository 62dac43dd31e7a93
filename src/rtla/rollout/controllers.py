"""The joint controllers of :class:`rtla.rollout.mujoco.MujocoRollout`.

``"servo"``
    PD servos on the plan: a MuJoCo ``position`` actuator on the planned angle and a
    ``velocity`` actuator on the planned velocity, targets linearly interpolated between
    the plan's time steps (the plan's values at the end of each physics step); gravity
    compensated by ``gravcomp``.
``"computed-torque"``
    The plan's feed-forward joint torque from inverse dynamics (gravity included, no
    ``gravcomp``) through ``motor`` actuators, plus the same PD servos on the tracking
    error, integrated by MuJoCo's ``implicitfast`` integrator (the velocity feedback
    implicit, so stable whatever a joint's effective inertia along the reach). The
    plan is refined to the physics step by a cubic spline through the planned angles
    ``q(t_k)`` (at rest at ``t = 0``); velocities and accelerations are its backward
    differences, so a simulated arm on the plan stays on it step after step (MuJoCo
    integrates ``q_{i+1} = q_i + h qd_{i+1}``). Linear segments, as the servo targets,
    would make those accelerations a train of impulses at the plan's time steps. The
    PD targets are the plan's angle at the start of each physics step and its velocity
    at the end (where ``implicitfast`` evaluates the velocity servo): on the plan the
    feedback is zero.

Effort limits bound the summed actuator force of each joint (``actuatorfrcrange``)
and the feed-forward control (``ctrlrange``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

#: The controllers of :class:`~rtla.rollout.mujoco.MujocoRollout` (``--controller``).
CONTROLLERS = ("servo", "computed-torque")
#: A torque within this fraction of its effort limit counts as at the limit.
LIMIT_TOLERANCE = 1e-6


@dataclass(frozen=True)
class EffortUsage:
    """How much of its effort limits a batch of simulated reaches used.

    Attributes
    ----------
    peak : numpy.ndarray
        Largest applied ``|tau|`` of each joint over the movement, ``(..., N)`` (N m).
    limit : numpy.ndarray
        The joints' effort limits ``(N,)`` (``inf``: none).
    at_limit : numpy.ndarray
        ``(...)`` bool: some joint's torque was clipped at its limit at some physics step.
    share_at_limit : numpy.ndarray
        ``(...)`` share of the physics steps with some joint at its limit.
    feedforward_peak : numpy.ndarray or None
        Largest planned feed-forward ``|tau|`` of each joint, ``(..., N)``, before
        clipping (computed torque only): above ``limit``, the plan needs more torque
        than the arm has.
    """

    peak: np.ndarray
    limit: np.ndarray
    at_limit: np.ndarray
    share_at_limit: np.ndarray
    feedforward_peak: np.ndarray | None = None

    @property
    def feedforward_within_limits(self) -> np.ndarray | None:
        """``(...)`` bool: the plan's feed-forward torque fits the effort limits."""
        if self.feedforward_peak is None:
            return None
        return np.all(self.feedforward_peak <= self.limit, axis=-1)


def effort_usage(
    tau: np.ndarray,
    limit: np.ndarray,
    feedforward: np.ndarray | None = None,
    lead: tuple[int, ...] | None = None,
) -> EffortUsage:
    """Summarise applied torques ``(S, steps, N)`` against ``limit (N,)`` (and the
    planned feed-forward ones), the samples reshaped to ``lead`` when given."""
    shape = tau.shape[:1] if lead is None else lead
    clipped = np.any(np.abs(tau) >= (1.0 - LIMIT_TOLERANCE) * limit, axis=-1)  # (S, steps)
    n = tau.shape[-1]
    return EffortUsage(
        peak=np.abs(tau).max(axis=-2).reshape(*shape, n),
        limit=np.asarray(limit, dtype=float),
        at_limit=clipped.any(axis=-1).reshape(shape),
        share_at_limit=clipped.mean(axis=-1).reshape(shape),
        feedforward_peak=None
        if feedforward is None
        else np.abs(feedforward).max(axis=-2).reshape(*shape, n),
    )


def applied_torque(
    model: Any, force: np.ndarray, qvel: np.ndarray, effort: np.ndarray
) -> np.ndarray:
    """The joint torques ``(S, steps, N)`` that moved the arm, from the summed actuator
    forces MuJoCo reports (``force``, evaluated at the velocity before each step) and
    the velocities after every step ``qvel`` (from rest).

    The implicit integrators apply the velocity servos at the velocity *after* the step,
    ``kv (target - qd_{i+1})``: the reported force less ``kv (qd_{i+1} - qd_i)``; a
    joint clamped at its effort limit gets exactly the limit (MuJoCo drops the
    derivative of a clamped force). Euler applies the reported force.
    """
    import mujoco

    implicit = (mujoco.mjtIntegrator.mjINT_IMPLICIT, mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
    if model.opt.integrator not in implicit:
        return force
    n = force.shape[-1]
    gain = model.actuator_gainprm[n : 2 * n, 0]  # the velocity servos (add_pd_actuators)
    change = np.diff(qvel, axis=-2, prepend=np.zeros_like(qvel[..., :1, :]))
    clamped = np.abs(force) >= (1.0 - 1e-12) * effort
    return np.where(clamped, force, force - gain * change)


def servo_targets(values: np.ndarray, substeps: int, lead: float = 1.0) -> np.ndarray:
    """The servo targets of every physics step from a plan on the policy's grid: values
    ``(S, K + 1, N)`` at ``t_0..t_K`` linearly interpolated to the end of each of the
    ``substeps`` physics steps of each grid step, ``(S, K substeps, N)`` (``lead``: to
    ``lead`` physics steps after each step's start instead)."""
    fraction = ((np.arange(substeps) + lead) / substeps)[:, None]  # (sub, 1)
    before, after = values[:, :-1, None, :], values[:, 1:, None, :]
    inside = before + (after - before) * fraction  # (S, K, sub, N)
    return inside.reshape(values.shape[0], -1, values.shape[-1])


@lru_cache(maxsize=16)
def spline_matrix(n_steps: int, substeps: int) -> np.ndarray:
    """``(n_steps substeps + 1, n_steps + 1)``: the cubic spline through values on the
    plan's grid (zero slope at the start, not-a-knot at the end), at every physics
    step; the spline is linear in the values, so this matrix is the spline."""
    from scipy.interpolate import CubicSpline

    knots = np.arange(n_steps + 1, dtype=float)
    fine = np.arange(n_steps * substeps + 1) / substeps
    identity = np.eye(n_steps + 1)
    spline = CubicSpline(
        knots, identity, axis=0, bc_type=((1, np.zeros(n_steps + 1)), "not-a-knot")
    )
    matrix = spline(fine)
    matrix[::substeps] = identity  # exactly through the knots
    matrix.setflags(write=False)
    return matrix


def computed_torque_plan(
    q_grid: np.ndarray, substeps: int, step: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plan at every physics step: angles ``Q_i`` and velocities ``V_i`` for
    ``i = 0..I`` (``I = M substeps``, ``V_0 = 0``) and accelerations ``A_i`` for
    ``i = 0..I-1``, with ``V_i = (Q_i - Q_{i-1}) / h`` and ``A_i = (V_{i+1} - V_i) / h``.

    ``q_grid`` ``(S, M + 1, N)`` are the planned angles on the policy's grid.
    """
    matrix = spline_matrix(q_grid.shape[1] - 1, substeps)
    q = np.einsum("fk,skn->sfn", matrix, q_grid)
    v = np.zeros_like(q)
    v[:, 1:] = np.diff(q, axis=1) / step
    a = np.diff(v, axis=1) / step
    return q, v, a


def add_torque_sensors(spec: Any, joint_names: list[str]) -> None:
    """One ``jointactuatorfrc`` sensor per joint: the summed (and clamped) actuator
    force the joint receives, recorded at every physics step."""
    import mujoco

    for joint in joint_names:
        sensor = spec.add_sensor()
        sensor.type = mujoco.mjtSensor.mjSENS_JOINTACTFRC
        sensor.objtype = mujoco.mjtObj.mjOBJ_JOINT
        sensor.objname = joint


def add_pd_actuators(spec: Any, joint_names: list[str], kp: np.ndarray, kv: np.ndarray) -> None:
    """A ``position`` actuator per joint (gain ``kp``), then a ``velocity`` one (``kv``)."""
    import mujoco

    for joint, gain in zip(joint_names, kp, strict=True):
        position = spec.add_actuator()
        position.target = joint
        position.trntype = mujoco.mjtTrn.mjTRN_JOINT
        position.set_to_position(kp=float(gain))
    for joint, gain in zip(joint_names, kv, strict=True):
        velocity = spec.add_actuator()
        velocity.target = joint
        velocity.trntype = mujoco.mjtTrn.mjTRN_JOINT
        velocity.set_to_velocity(kv=float(gain))


def slowest_servo_mode(model: Any, configuration: np.ndarray) -> complex:
    """The eigenvalue (rad/s, upper half-plane) of the slowest oscillating mode of the
    arm held by its PD servos (:func:`add_pd_actuators`, the first ``2 N`` actuators),
    linearised at ``configuration``: ``M e'' + (D + K_v) e' + K_p e = 0``; a real pole
    when no mode oscillates."""
    import mujoco

    n = int(np.asarray(configuration).size)
    data = mujoco.MjData(model)
    data.qpos[:n] = configuration
    mujoco.mj_forward(model, data)
    inertia = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, inertia)
    inertia = inertia[:n, :n]
    stiffness = np.diag(model.actuator_gainprm[:n, 0])
    damping = np.diag(model.actuator_gainprm[n : 2 * n, 0] + model.dof_damping[:n])
    system = np.block(
        [
            [np.zeros((n, n)), np.eye(n)],
            [-np.linalg.solve(inertia, stiffness), -np.linalg.solve(inertia, damping)],
        ]
    )
    poles = np.linalg.eigvals(system)
    upper = poles[poles.imag > 1e-9]
    chosen = upper if upper.size else poles
    return complex(chosen[np.argmin(np.abs(chosen))])


def add_motors(spec: Any, joint_names: list[str], effort: np.ndarray) -> None:
    """A ``motor`` actuator per joint (the feed-forward torque), control limited to
    the joint's effort limit where it has one."""
    import mujoco

    for joint, limit in zip(joint_names, effort, strict=True):
        motor = spec.add_actuator()
        motor.target = joint
        motor.trntype = mujoco.mjtTrn.mjTRN_JOINT
        motor.set_to_motor()
        if np.isfinite(limit):
            motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            motor.ctrlrange = np.array([-limit, limit])


def limit_joint_efforts(spec: Any, joint_names: list[str], effort: np.ndarray) -> None:
    """Clamp each joint's summed actuator force to its finite effort limit."""
    import mujoco

    for joint, limit in zip(joint_names, effort, strict=True):
        if np.isfinite(limit):
            element = spec.joint(joint)
            element.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
            element.actfrcrange = np.array([-limit, limit])


__all__ = [
    "CONTROLLERS",
    "EffortUsage",
    "add_motors",
    "add_pd_actuators",
    "add_torque_sensors",
    "applied_torque",
    "computed_torque_plan",
    "effort_usage",
    "limit_joint_efforts",
    "servo_targets",
    "slowest_servo_mode",
    "spline_matrix",
]
