"""Online identification: which arm is executing, estimated from its measured motion.

The arm that executes a reach is never exactly the model that planned it (masses,
friction, servo gains). During a closed-loop reach the measured states at the re-plan
instants say how it differs: :func:`identify` fits, for every reach of a batch, factors
on parameters of the nominal MuJoCo model so that the simulated motion under the
reference actually executed matches the measured one, by Gauss-Newton steps with
finite-difference Jacobians (every reach and every finite difference one roll-out of
one :func:`mujoco.rollout.rollout` call) and a ridge towards the nominal model.

The parameters (:data:`PARAMETER_GROUPS`) are log-factors on

- ``"gains"``: each servo actuator's gain (the position and velocity gains of every
  joint: ``2 N`` factors);
- ``"masses"``: each link's mass and inertia (one factor per body);
- ``"damping"``: each joint's damping (groups whose nominal values are all zero are
  left out: nothing to scale).

A :class:`ModelPool` holds copies of the compiled model, made once and re-parametrised
in place, so that an identification allocates no model.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from rtla.errors import ConfigurationError

#: What :class:`ArmParameters` can identify.
PARAMETER_GROUPS = ("gains", "masses", "damping")


@dataclass(frozen=True)
class ArmParameters:
    """Log-factors on groups of a compiled model's parameters.

    Parameters
    ----------
    model
        The nominal compiled ``MjModel`` (its first ``2 N`` actuators: the servos'
        position and velocity actuators, :func:`rtla.rollout.controllers.add_pd_actuators`).
    n_joints
        ``N``.
    groups
        Names from :data:`PARAMETER_GROUPS`.
    """

    model: Any
    n_joints: int
    groups: tuple[str, ...]

    def __post_init__(self) -> None:
        unknown = [g for g in self.groups if g not in PARAMETER_GROUPS]
        if unknown:
            raise ConfigurationError(
                f"identified parameters must be among {', '.join(PARAMETER_GROUPS)}, "
                f"got {', '.join(map(str, unknown))}"
            )

    @cached_property
    def sizes(self) -> dict[str, int]:
        """Factors per identified group (groups with nothing to scale left out)."""
        model, n = self.model, self.n_joints
        available = {
            "gains": 2 * n,
            "masses": model.nbody - 1 if np.any(model.body_mass[1:]) else 0,
            "damping": n if np.any(model.dof_damping[:n]) else 0,
        }
        return {g: available[g] for g in self.groups if available[g]}

    @cached_property
    def count(self) -> int:
        """``P``, the number of log-factors."""
        return sum(self.sizes.values())

    def apply(self, target: Any, log_factors: np.ndarray) -> None:
        """Set ``target`` (a copy of the model) to the nominal parameters scaled by
        ``exp(log_factors)`` ``(P,)``."""
        base, n = self.model, self.n_joints
        factors = np.exp(log_factors)
        at = 0
        for group, size in self.sizes.items():
            f = factors[at : at + size]
            at += size
            if group == "gains":
                servos = slice(0, 2 * n)
                target.actuator_gainprm[servos, 0] = base.actuator_gainprm[servos, 0] * f
                target.actuator_biasprm[servos, 1] = base.actuator_biasprm[servos, 1] * f
                target.actuator_biasprm[servos, 2] = base.actuator_biasprm[servos, 2] * f
            elif group == "masses":
                scale = np.concatenate([[1.0], f])
                target.body_mass[:] = base.body_mass * scale
                target.body_inertia[:] = base.body_inertia * scale[:, None]
            else:
                target.dof_damping[:n] = base.dof_damping[:n] * f


class ModelPool:
    """Copies of a compiled model, made once (a copy takes about a millisecond) and
    re-parametrised in place by :meth:`models`."""

    def __init__(self, parameters: ArmParameters, disable: int = 0) -> None:
        self.parameters = parameters
        #: ``mjtDisableBit`` flags set on every copy (what a prediction need not compute).
        self.disable = int(disable)
        self._copies: list[Any] = []

    def reserve(self, count: int) -> None:
        """Make ``count`` copies now (not during the first identification)."""
        while len(self._copies) < count:
            model = copy.copy(self.parameters.model)
            model.opt.disableflags |= self.disable
            self._copies.append(model)

    def models(self, log_factors: np.ndarray) -> list[Any]:
        """One model per row of ``log_factors`` ``(R, P)`` (valid until the next call)."""
        rows = len(log_factors)
        self.reserve(rows)
        chosen = self._copies[:rows]
        for model, row in zip(chosen, log_factors, strict=True):
            self.parameters.apply(model, row)
        return chosen


def identify(
    simulate: Any,
    pool: ModelPool,
    log_factors: np.ndarray,
    states: np.ndarray,
    plan_q: np.ndarray,
    plan_qd: np.ndarray,
    measured_steps: np.ndarray,
    measured: np.ndarray,
    *,
    iterations: int = 2,
    ridge: float = 1e-3,
    step: float = 0.05,
    velocity_weight: float = 0.05,
    bound: float = 0.7,
) -> np.ndarray:
    """Gauss-Newton estimate of every reach's log-factors.

    Parameters
    ----------
    simulate
        ``(models, states, plan_q, plan_qd) -> (q, qd)`` on the grid after the start,
        each ``(R, K, N)`` (:func:`rtla.rollout.closed_loop.simulate_plan`).
    pool
        Where the models come from.
    log_factors
        ``(G, P)`` the current estimates (zeros: the nominal model).
    states
        ``(G, nstate)`` full physics states the data start from.
    plan_q, plan_qd
        ``(G, K + 1, N)`` the servo reference executed from there.
    measured_steps
        Grid steps (1..K, after the start) at which the arm was measured.
    measured
        ``(G, len(measured_steps), 2, N)`` measured angles and velocities there.
    iterations, ridge, step, velocity_weight, bound
        Gauss-Newton steps, ridge weight towards 0 (the nominal model), finite
        difference step, weight of the velocities (s) against the angles in the
        residual, and the largest |log-factor| (0.7: a factor of 2).

    Returns
    -------
    numpy.ndarray
        ``(G, P)`` updated log-factors.
    """
    g, p = log_factors.shape
    index = np.asarray(measured_steps) - 1
    weights = np.array([1.0, velocity_weight])[:, None]
    observed = (measured * weights).reshape(g, -1)
    estimate = np.array(log_factors, dtype=float)
    probes = np.concatenate([np.zeros((1, p)), step * np.eye(p)])  # (P + 1, P)
    for _ in range(iterations):
        trials = (estimate[:, None] + probes[None]).reshape(-1, p)
        q, qd = simulate(
            pool.models(trials),
            np.repeat(states, p + 1, axis=0),
            np.repeat(plan_q, p + 1, axis=0),
            np.repeat(plan_qd, p + 1, axis=0),
        )
        picked = np.stack([q[:, index], qd[:, index]], axis=2) * weights  # (R, m, 2, N)
        predicted = picked.reshape(g, p + 1, -1)
        residual = predicted[:, 0] - observed
        jacobian = (predicted[:, 1:] - predicted[:, :1]) / step  # (G, P, residuals)
        normal = np.einsum("gpr,gqr->gpq", jacobian, jacobian) + ridge * np.eye(p)
        gradient = np.einsum("gpr,gr->gp", jacobian, residual) + ridge * estimate
        estimate = np.clip(
            estimate - np.linalg.solve(normal, gradient[..., None])[..., 0], -bound, bound
        )
    return estimate


__all__ = ["PARAMETER_GROUPS", "ArmParameters", "ModelPool", "identify"]
