"""Online identification by linear least squares on the states measured at the control rate.

A joint servo of :class:`~rtla.rollout.mujoco.MujocoRollout` applies
``kp_j (c_j - q_j) + kv_j (c'_j - q'_j)`` (position and velocity actuator,
:func:`rtla.rollout.controllers.add_pd_actuators`), and the model error of
:mod:`rtla.rollout.perturbation` multiplies each actuator's gain by a factor. The torque
is therefore *linear* in the factors ``s_j``, and a robot that measures its joint states
at the control rate (:class:`~rtla.rollout.closed_loop.Samples`) knows, per sample, the
torque its motion needed: the inverse dynamics of the nominal model
(:func:`rtla.rollout.inverse_dynamics.inverse_dynamics`, microseconds per sample). Per
joint and control step ``i`` (MuJoCo's ``implicitfast`` integrator: ``q'_{i+1} = q'_i +
h q''_i``, the velocity servo and the joint damping act at ``q'_{i+1}``)::

    ID_j(q_i, q'_i, q''_i) - d_j q'_ij = s_pj kp_j (c_ij - q_ij) + s_vj kv_j (c'_ij - q'_{i+1,j})
                                         - f_j d_j q'_{i+1,j}

with ``q''_i = (q'_{i+1} - q'_i) / h``: exact on an arm whose gains (and damping) differ
from the model's, so a per-joint least squares with a ridge towards 1 recovers them.
:class:`LinearIdentification` accumulates its normal equations over every sample of a
reach (each segment once, as it arrives) and solves the ``2`` (gains) or ``3`` (and
damping) unknowns of every joint of every reach at once.

Link masses enter the torque linearly too, but through the whole chain; a factor on a
joint's inertial torque is the same fit as its two gain factors (dividing the joint's
equation by it), so the gains already absorb it: the mass error they cannot absorb is
the coupling between joints (``identification="gauss_newton"`` identifies masses).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from rtla.errors import ConfigurationError
from rtla.rollout.inverse_dynamics import inverse_dynamics

#: What :class:`LinearIdentification` can identify (of
#: :data:`rtla.rollout.identification.PARAMETER_GROUPS`).
LINEAR_GROUPS = ("gains", "damping")
#: Largest |log-factor| (as the Gauss-Newton identification: a factor of 2).
BOUND = 0.7
LOW, HIGH = float(np.exp(-BOUND)), float(np.exp(BOUND))
#: Samples whose nominal servo torque exceeds this share of the effort limit are left out.
EFFORT_MARGIN = 0.8
#: Below this many samples a loop over :func:`mujoco.mj_inverse` (a few microseconds
#: each) beats the vectorised pass (about a millisecond and a half whatever the batch).
LOOP_SAMPLES = 256


def _inverse_dynamics_model(model: Any) -> tuple[Any, bool]:
    """A model whose inverse dynamics the batched pass computes, and whether it can:
    gravity compensated on every body (or no gravity) is the model without gravity."""
    compensated = bool(np.all(model.body_gravcomp[1:] == 1.0))
    if not (compensated or not np.any(model.opt.gravity)):
        return model, False  # partial compensation: mj_inverse, one state at a time
    weightless = copy.copy(model)
    weightless.opt.gravity[:] = 0.0
    return weightless, True


class LinearIdentification:
    """Running least squares of the servo gain (and joint damping) factors of ``G`` reaches.

    Parameters
    ----------
    model
        The nominal compiled ``MjModel`` (first ``2 N`` actuators the servos).
    n_joints
        ``N``.
    count
        ``G``, the reaches identified together.
    groups
        Names from :data:`LINEAR_GROUPS` (``"damping"`` is left out when the model has
        no joint damping: nothing to scale).
    ridge
        Weight of the pull of every factor towards 1, relative to its own diagonal
        entry of the normal matrix (so a column the motion hardly excites stays near 1).
    stride
        Use every ``stride``-th control step of the samples (each one's equations are
        exact; fewer cost less inverse dynamics).
    effort
        The joints' effort limits ``(N,)`` (``inf``: none): a sample whose nominal servo
        torque comes within :data:`EFFORT_MARGIN` of its joint's limit is left out of
        that joint's fit (the limit may have clipped the torque, which is then not
        linear in the factors).
    """

    def __init__(
        self,
        model: Any,
        n_joints: int,
        count: int,
        groups: tuple[str, ...] = ("gains",),
        ridge: float = 1e-3,
        stride: int = 1,
        effort: np.ndarray | None = None,
    ) -> None:
        unknown = [g for g in groups if g not in LINEAR_GROUPS]
        if unknown:
            raise ConfigurationError(
                f"the linear identification identifies {' and '.join(LINEAR_GROUPS)}, got "
                f"{', '.join(map(str, unknown))} (identification='gauss_newton' does masses)"
            )
        n = n_joints
        self.n_joints = n
        self.kp = np.array(model.actuator_gainprm[:n, 0])
        self.kv = np.array(model.actuator_gainprm[n : 2 * n, 0])
        self.damping = np.array(model.dof_damping[:n])
        self.groups = tuple(g for g in groups if g != "damping" or np.any(self.damping))
        # regressor columns: position gain, velocity gain, damping; unknown or fixed at 1
        self.free = np.array(["gains" in self.groups] * 2 + ["damping" in self.groups])
        self.ridge = float(ridge)
        self.stride = int(stride)
        self.effort = np.full(n, np.inf) if effort is None else np.asarray(effort, dtype=float)
        self._model, self._batched = _inverse_dynamics_model(model)
        self._nominal = model
        import mujoco

        self._data = mujoco.MjData(model)  # made here, not during a re-plan
        r = int(self.free.sum())
        self.normal = np.zeros((count, n, r, r))
        self.moment = np.zeros((count, n, r))

    def torques(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """``qfrc_inverse`` of the nominal model (gravity compensation and joint damping
        included) for states ``(..., N)``."""
        n, count = self.n_joints, int(np.prod(q.shape[:-1]))
        if self._batched and count >= LOOP_SAMPLES:
            return inverse_dynamics(self._model, q, qd, qdd)[..., :n]
        import mujoco

        data, model = self._data, self._nominal
        position, velocity, acceleration = data.qpos, data.qvel, data.qacc
        torque = data.qfrc_inverse
        flat = [np.ascontiguousarray(x).reshape(-1, n) for x in (q, qd, qdd)]
        out = np.empty((count, n))
        for i in range(count):  # a C call per sample: small batches (LOOP_SAMPLES)
            position[:n], velocity[:n], acceleration[:n] = flat[0][i], flat[1][i], flat[2][i]
            mujoco.mj_inverse(model, data)
            out[i] = torque[:n]
        return out.reshape(q.shape)

    def add(self, samples: Any) -> None:
        """Accumulate the samples of one segment (a :class:`~rtla.rollout.closed_loop.Samples`
        of the ``G`` reaches)."""
        steps = slice(0, samples.targets_q.shape[1], self.stride)
        q, qd, h = samples.q[:, steps], samples.qd[:, steps], samples.step
        after = samples.qd[:, 1:][:, steps]
        target = self.torques(q, qd, (after - qd) / h) - self.damping * qd  # (G, I, N)
        columns = (
            self.kp * (samples.targets_q[:, steps] - q),
            self.kv * (samples.targets_qd[:, steps] - after),
            -self.damping * after,
        )
        for column, free in zip(columns, self.free, strict=True):
            if not free:  # a factor fixed at 1
                target = target - column
        if np.isfinite(self.effort).any():  # samples the limit may have clipped: none
            kept = np.abs(columns[0] + columns[1]) < EFFORT_MARGIN * self.effort
            target = target * kept
            columns = tuple(c * kept for c in columns)
        regressors = np.stack(
            [c for c, free in zip(columns, self.free, strict=True) if free], axis=-1
        ).swapaxes(1, 2)  # (G, N, I, r)
        self.normal += regressors.swapaxes(-1, -2) @ regressors
        self.moment += (target.swapaxes(1, 2)[..., None, :] @ regressors)[..., 0, :]

    def factors(self) -> np.ndarray:
        """``(G, N, r)`` the identified factors of the free columns (ones without data)."""
        normal, r = self.normal, self.normal.shape[-1]
        ridge = self.ridge * np.diagonal(normal, axis1=-2, axis2=-1) + 1e-12  # (G, N, r)
        rhs = self.moment + ridge
        solution: np.ndarray
        if r == 2:  # the gains alone: 2 x 2 systems in closed form
            a, b = normal[..., 0, 0] + ridge[..., 0], normal[..., 0, 1]
            d = normal[..., 1, 1] + ridge[..., 1]
            determinant = a * d - b * b
            solution = np.stack(
                [d * rhs[..., 0] - b * rhs[..., 1], a * rhs[..., 1] - b * rhs[..., 0]], -1
            )
            solution /= determinant[..., None]
        else:
            system = normal + ridge[..., None] * np.eye(r)
            solution = np.linalg.solve(system, rhs[..., None])[..., 0]
        return np.minimum(np.maximum(solution, LOW), HIGH)

    def log_factors(self) -> np.ndarray:
        """``(G, P)`` log-factors in the order of
        :class:`~rtla.rollout.identification.ArmParameters` for :attr:`groups`: per
        group, ``N`` position gains and ``N`` velocity gains, or ``N`` damping factors."""
        logs = np.log(self.factors())  # (G, N, r), columns in the order of self.free
        rank = np.cumsum(self.free) - 1  # column -> position among the free ones
        order = [rank[c] for g in self.groups for c in ((0, 1) if g == "gains" else (2,))]
        return logs[..., order].swapaxes(1, 2).reshape(len(logs), -1)


__all__ = ["LINEAR_GROUPS", "LinearIdentification"]
