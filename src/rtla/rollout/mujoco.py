"""Dynamic roll-outs in MuJoCo (the ``mujoco`` extra).

The policy ``q''(t) = theta^T g(t)`` defines a planned joint trajectory (the kinematic
closed form of :class:`rtla.ClosedFormRollout`). A real arm executes such a plan with
joint servos; :class:`MujocoRollout` does the same in a physics simulation: each joint
is driven by a PD servo (a MuJoCo ``position`` actuator on the planned angle and a
``velocity`` actuator on the planned velocity, targets linearly interpolated between
the plan's time steps), gravity is compensated on every body, and the arm's inertia,
the coupling between its links and the servos' finite stiffness make the executed
motion differ from the plan. The cost then sees where the simulated arm really ends.

All roll-outs of a call run in one :func:`mujoco.rollout.rollout` (C, multi-threaded).

``controller="computed-torque"`` executes the plan with its feed-forward joint torque
from inverse dynamics (batched over every roll-out and physics step,
:mod:`rtla.rollout.inverse_dynamics`) plus the same PD servos on the tracking error;
see :mod:`rtla.rollout.controllers`. Either way the trajectory carries the applied
joint torques and :meth:`MujocoRollout.effort_usage` says how far they went.

Servo gains are set per joint from the joint-space inertia ``M`` at the arm's default
start: ``kp_n = m_n w^2`` and ``kv_n = 2 zeta m_n w``, with ``m_n = 1 / (M^-1)_nn`` the
joint's effective inertia, ``w = 2 pi servo_frequency`` and damping ratio ``zeta``
(critically damped by default), so every joint tracks with about the same bandwidth
whatever its load. A robot's effort limits bound the summed actuator torque of each
joint.
"""

from __future__ import annotations

import copy
import os
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np

from rtla.errors import ConfigurationError
from rtla.policy import RBFBasis
from rtla.rollout.base import Trajectory
from rtla.rollout.controllers import (
    CONTROLLERS,
    EffortUsage,
    add_motors,
    add_pd_actuators,
    add_torque_sensors,
    applied_torque,
    computed_torque_plan,
    effort_usage,
    limit_joint_efforts,
    servo_targets,
)
from rtla.rollout.inverse_dynamics import inverse_dynamics
from rtla.rollout.kinematic import ClosedFormRollout
from rtla.rollout.mujoco_models import mujoco_model_for, planar_arm_mjcf, site_positions
from rtla.rollout.perturbation import perturbed_models


def _mujoco() -> Any:
    try:
        import mujoco
        import mujoco.rollout
    except ImportError:
        raise ConfigurationError(
            "dynamic roll-outs need the 'mujoco' extra: pip install 'rtla[mujoco]'"
        ) from None
    return mujoco


class _Simulated(NamedTuple):
    """One batch of simulated roll-outs, flattened to S samples."""

    qpos: np.ndarray  # (S, I, N) after every physics step
    qvel: np.ndarray
    tau: np.ndarray  # applied joint torques of every physics step
    feedforward: np.ndarray | None  # computed torque's planned torques, (S, I, N)
    lead: tuple[int, ...]
    starts: np.ndarray  # (S, N)


class MujocoRollout:
    """Roll-outs of reach policies in a MuJoCo simulation of the arm.

    Parameters
    ----------
    basis
        The policy's basis functions (T, dt, B).
    model
        MJCF (or URDF) text of the arm whose first N degrees of freedom are the arm's
        joints, in order, without actuators (the servos are added here).
        :meth:`for_arm` builds one for rtla's arms.
    substeps
        Physics steps per policy time step (the physics step is ``dt / substeps``).
    servo_frequency
        Servo bandwidth in Hz.
    damping_ratio
        Servo damping ratio ``zeta``.
    gravity_compensation
        Compensate gravity on every body (as a real arm's controller does); servos
        only: computed torque takes gravity from the inverse dynamics.
    tip_site
        Name of the site at the end-effector (:meth:`tip_position`).
    tip
        ``(body name, position)``: add that site to a body of the model first (the
        URDF import merges fixed-joint links, so a tool frame needs one).
    gain_configuration
        Joint angles at which the inertia for the servo gains is taken (default 0;
        :meth:`for_arm` uses the arm's default start).
    controller
        One of :data:`CONTROLLERS`: ``"servo"`` (PD servos on the plan) or
        ``"computed-torque"`` (the plan's inverse-dynamics torque plus the same PD
        servos on the tracking error).
    effort
        Effort limit of each joint ``(N,)`` in N m (``inf``: none), enforced on the
        summed actuator torque of the joint (:meth:`for_arm`: the arm's
        ``limits.effort``; default: the model's own joint ``actuatorfrcrange``).

    Examples
    --------
    >>> import rtla
    >>> arm = rtla.arm_from_spec("planar:0.5,0.3,0.2")
    >>> rollout = MujocoRollout.for_arm(arm, rtla.ReachSettings().basis())
    >>> task = rtla.ReachTask(arm, (0.4, 0.5), rollout=rollout)
    >>> result = rtla.solve(task, seed=0)
    >>> bool(result.success)
    True
    """

    def __init__(
        self,
        basis: RBFBasis,
        model: Any,
        *,
        substeps: int = 10,
        servo_frequency: float = 25.0,
        damping_ratio: float = 1.0,
        gravity_compensation: bool = True,
        tip_site: str | None = "tip",
        tip: tuple[str, np.ndarray] | None = None,
        gain_configuration: np.ndarray | None = None,
        controller: str = "servo",
        effort: np.ndarray | None = None,
        perturbation: int | None = None,
    ) -> None:
        mujoco = _mujoco()
        if controller not in CONTROLLERS:
            raise ConfigurationError(
                f"controller must be {' or '.join(CONTROLLERS)}, got {controller!r}"
            )
        self.controller = controller
        #: Seed of the model error (rtla.rollout.perturbation): each simulated reach of a
        #: call runs on its own perturbed copy of the model; None: the nominal model.
        self.perturbation = perturbation
        self._perturbed: dict[int, list[Any]] = {}
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ConfigurationError(f"substeps must be an integer >= 1, got {substeps!r}")
        if not servo_frequency > 0 or not damping_ratio > 0:
            raise ConfigurationError(
                f"servo_frequency and damping_ratio must be > 0, got "
                f"{servo_frequency!r} and {damping_ratio!r}"
            )
        self.basis = basis
        self.kinematic = ClosedFormRollout(basis)
        self.substeps = substeps
        self.servo_frequency = float(servo_frequency)
        self.damping_ratio = float(damping_ratio)
        if not isinstance(model, str):
            raise ConfigurationError("model must be an MJCF string (see MujocoRollout.for_arm)")
        try:
            spec = mujoco.MjSpec.from_string(model)
        except ValueError as error:
            raise ConfigurationError(f"MuJoCo could not read the model: {error}") from None
        self.threads = max(1, min(8, os.cpu_count() or 1))
        spec.option.timestep = basis.step / substeps
        spec.compiler.boundmass = 1e-4  # links without an <inertial> still simulate
        spec.compiler.boundinertia = 1e-8
        if tip is not None:  # a site at the end-effector, on the body of the last joint
            body_name, position = tip
            body = spec.body(body_name)
            if body is None:
                raise ConfigurationError(f"the MuJoCo model has no body {body_name!r}")
            site = body.add_site()
            site.name = tip_site or "tip"
            site.pos = np.asarray(position, dtype=float)
        if gravity_compensation and controller == "servo":
            for body in spec.bodies:
                body.gravcomp = 1.0
        # Servo feedback integrated implicitly, whatever the controller: explicit (Euler)
        # velocity feedback goes unstable where a joint's effective inertia falls far
        # below its value at the gain configuration (the Panda's third joint to 4 % on
        # some reaches), which a URDF's Euler default did for the servos too.
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        bare = spec.compile()
        self.n_joints = int(bare.nv)
        if effort is None:  # the model's own joint force ranges, if any
            own = np.abs(bare.jnt_actfrcrange[: self.n_joints]).max(axis=1)
            effort = np.where(bare.jnt_actfrclimited[: self.n_joints], own, np.inf)
        self.effort = np.asarray(effort, dtype=float).reshape(self.n_joints)
        self.gain_configuration = (
            np.zeros(self.n_joints)
            if gain_configuration is None
            else np.asarray(gain_configuration, dtype=float).reshape(self.n_joints)
        )
        self._spec = spec
        self._tip_site = tip_site
        self._bare = bare

    # ------------------------------------------------------------------- models
    @classmethod
    def for_arm(cls, arm: Any, basis: RBFBasis, **options: Any) -> MujocoRollout:
        """A roll-out for an rtla arm: a :class:`~rtla.PlanarArm` (capsule links of
        2 cm radius and water density) or a URDF chain
        (:class:`~rtla.arms.chain.SerialChain`, masses and inertias from its URDF)."""
        description = mujoco_model_for(arm, basis)
        options.setdefault("gain_configuration", arm.default_start())
        options.setdefault("effort", arm.limits.effort)
        if description.tip is not None:
            options.setdefault("tip", description.tip)
        return cls(basis, description.xml, **options)

    @cached_property
    def model(self) -> Any:
        """The compiled ``MjModel`` with the servos (built once, at the first roll-out)."""
        mujoco = _mujoco()
        data = mujoco.MjData(self._bare)
        data.qpos[: self.n_joints] = self.gain_configuration
        mujoco.mj_forward(self._bare, data)
        inertia = np.zeros((self._bare.nv, self._bare.nv))
        mujoco.mj_fullM(self._bare, data, inertia)
        omega = 2 * np.pi * self.servo_frequency
        # effective inertia of each joint with the others free, 1 / (M^-1)_nn: with
        # M_nn instead, strongly coupled wrists would get modes far above omega
        diagonal = 1.0 / np.diag(np.linalg.inv(inertia))
        spec = self._spec.copy()
        joints = [self._bare.joint(n).name for n in range(self.n_joints)]
        limit_joint_efforts(spec, joints, self.effort)
        add_pd_actuators(
            spec, joints, diagonal * omega**2, 2 * self.damping_ratio * diagonal * omega
        )
        if self.controller == "computed-torque":
            add_motors(spec, joints, self.effort)
        add_torque_sensors(spec, joints)
        return spec.compile()

    # ----------------------------------------------------------------- roll-outs
    def _plan(self, thetas: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Planned angles and velocities at every physics step, ``(S, M substeps, N)``."""
        planned = self.kinematic.trajectory(thetas, start)
        return servo_targets(planned.q, self.substeps), servo_targets(planned.qd, self.substeps)

    @cached_property
    def _thread_data(self) -> list[Any]:
        """One ``MjData`` per worker thread of :func:`mujoco.rollout.rollout`."""
        mujoco = _mujoco()
        return [mujoco.MjData(self.model) for _ in range(self.threads)]

    def _feedforward_plan(
        self, thetas: np.ndarray, starts: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Computed torque for ``(S, B, N)`` thetas: the plan's angles and velocity
        targets at every physics step and its feed-forward torque, each ``(S, I, N)``."""
        h = self.basis.step / self.substeps
        q, v, a = computed_torque_plan(
            self.kinematic.trajectory(thetas, starts).q, self.substeps, h
        )
        model = self.model
        # implicitfast integrates joint damping and the velocity servo at the velocity
        # after the step: the torque that keeps an arm on the plan has its damping
        # there, and the velocity servo aims at that velocity
        torque = inverse_dynamics(model, q[:, :-1], v[:, :-1], a)
        torque += model.dof_damping * (v[:, 1:] - v[:, :-1])
        return q[:, :-1], v[:, 1:], torque

    def _simulate(self, thetas: np.ndarray, start: np.ndarray) -> _Simulated:
        """Simulate the flattened samples: angles, velocities and joint torques after
        every physics step, each ``(S, M substeps, N)``."""
        mujoco = _mujoco()
        thetas = np.asarray(thetas, dtype=float)
        lead = thetas.shape[:-2]
        n = thetas.shape[-1]
        if n != self.n_joints:
            raise ConfigurationError(
                f"thetas have {n} joints, the MuJoCo model has {self.n_joints} degrees of freedom"
            )
        flat = thetas.reshape(-1, *thetas.shape[-2:])
        starts = np.broadcast_to(np.asarray(start, dtype=float), (*lead, n)).reshape(-1, n)
        feedforward = None
        parts: tuple[np.ndarray, ...]
        if self.controller == "servo":
            parts = self._plan(flat, starts)
        else:
            *targets, feedforward = self._feedforward_plan(flat, starts)
            parts = (*targets, feedforward)
        control = np.ascontiguousarray(np.concatenate(parts, axis=-1))
        model = self.model
        full = mujoco.mjtState.mjSTATE_FULLPHYSICS
        data = mujoco.MjData(model)
        size = mujoco.mj_stateSize(model, full)
        initial = np.empty((flat.shape[0], size))
        state = np.empty(size)
        for i, row in enumerate(starts):  # one state vector per start (cheap, no stepping)
            data.qpos[:n] = row
            data.qvel[:] = 0.0
            mujoco.mj_getState(model, data, state, full)
            initial[i] = state
        models = model if self.perturbation is None else self.perturbed_models(len(initial))
        states, sensors = mujoco.rollout.rollout(models, self._thread_data, initial, control)
        qpos = states[..., 1 : 1 + model.nq][..., :n]  # the state starts with the time
        qvel = states[..., 1 + model.nq : 1 + model.nq + model.nv][..., :n]
        tau = applied_torque(model, sensors[..., :n], qvel, self.effort)
        return _Simulated(qpos, qvel, tau, feedforward, lead, starts)

    def nominal(self) -> MujocoRollout:
        """This roll-out on the nominal model: itself without a perturbation, else a
        copy that shares the compiled model and differs only in having none."""
        if self.perturbation is None:
            return self
        self.model  # noqa: B018 (compiled once, here, so that the copy shares it)
        nominal = copy.copy(self)
        nominal.perturbation = None
        nominal._perturbed = {}
        return nominal

    def perturbed_models(self, count: int) -> list[Any]:
        """The ``count`` perturbed models of the first ``count`` reaches of a call (the
        same for every call: reach ``i`` of a batch always runs on arm ``i``)."""
        if count not in self._perturbed:
            assert self.perturbation is not None
            servos = np.arange(2 * self.n_joints)  # add_pd_actuators: N position, N velocity
            self._perturbed = {
                count: perturbed_models(self.model, count, self.perturbation, servos)
            }
        return self._perturbed[count]

    def trajectory(self, thetas: np.ndarray, start: np.ndarray) -> Trajectory:
        """The simulated roll-out on the policy's time grid ``t_k = k dt``.

        ``q`` and ``qd`` are the simulated angles and velocities, ``qdd`` the
        finite-difference accelerations of ``qd`` (``qdd[0]`` the planned one) and
        ``tau`` the applied joint torques (of the physics step that ends at ``t_k``,
        ``tau[0]`` of the first one), each ``(..., M + 1, N)``.
        """
        thetas = np.asarray(thetas, dtype=float)
        run = self._simulate(thetas, start)
        starts = run.starts
        grid = slice(self.substeps - 1, None, self.substeps)  # after t_1 .. t_M
        q = np.concatenate([starts[:, None], run.qpos[:, grid]], axis=1)
        qd = np.concatenate([np.zeros_like(starts)[:, None], run.qvel[:, grid]], axis=1)
        tau = np.concatenate([run.tau[:, :1], run.tau[:, grid]], axis=1)
        dt = self.basis.step
        qdd = np.zeros_like(q)
        qdd[:, 1:] = np.diff(qd, axis=1) / dt
        qdd[:, 0] = self.basis.accelerations(thetas.reshape(-1, *thetas.shape[-2:]))[:, 0]
        shape = (*run.lead, q.shape[1], q.shape[2])
        return Trajectory(
            t=self.basis.times,
            q=q.reshape(shape),
            qd=qd.reshape(shape),
            qdd=qdd.reshape(shape),
            tau=tau.reshape(shape),
        )

    def final_configuration(self, thetas: np.ndarray, start: np.ndarray) -> np.ndarray:
        """Simulated ``q(T)``, shape ``(..., N)``."""
        run = self._simulate(np.asarray(thetas, dtype=float), start)
        return run.qpos[:, -1].reshape(*run.lead, run.qpos.shape[-1])

    def feedforward_torque(self, thetas: np.ndarray, start: np.ndarray) -> np.ndarray:
        """The computed-torque feed-forward of the plans: the inverse-dynamics torque
        at every physics step, ``(..., M substeps, N)``, before any effort limit (a
        function of the plan alone, whatever this roll-out's controller)."""
        thetas = np.asarray(thetas, dtype=float)
        lead, n = thetas.shape[:-2], self.n_joints
        flat = thetas.reshape(-1, *thetas.shape[-2:])
        starts = np.broadcast_to(np.asarray(start, dtype=float), (*lead, n)).reshape(-1, n)
        torque = self._feedforward_plan(flat, starts)[-1]
        return torque.reshape(*lead, *torque.shape[1:])

    def effort_usage(self, thetas: np.ndarray, start: np.ndarray) -> EffortUsage:
        """Simulate and report the applied torques against the effort limits: peak
        per joint, whether (and how often) a joint was clipped at its limit, and for
        computed torque the planned feed-forward peak (:class:`EffortUsage`)."""
        run = self._simulate(np.asarray(thetas, dtype=float), start)
        return effort_usage(run.tau, self.effort, run.feedforward, run.lead)

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """Where MuJoCo's kinematics puts the ``tip_site`` for joint angles ``q``
        (``(..., N) -> (..., 3)``, world frame of the model); for checking the model
        against the arm's own forward kinematics (a loop: not for hot paths)."""
        return site_positions(self.model, self._tip_site, q)

    def weighted_square_acceleration(self, thetas: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """The acceleration cost of the *commanded* policy (eq. 2-3), as in the kinematic
        roll-out: the cost is a property of the plan the learner chooses."""
        return self.kinematic.weighted_square_acceleration(thetas, weights)


__all__ = ["CONTROLLERS", "EffortUsage", "MujocoRollout", "mujoco_model_for", "planar_arm_mjcf"]
