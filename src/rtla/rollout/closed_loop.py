"""Closed-loop execution in MuJoCo: re-plan the rest of every reach from its measured state.

An open-loop plan cannot know which arm executes it. :func:`execute_closed_loop` runs a
batch of reaches on a :class:`~rtla.rollout.mujoco.MujocoRollout` (servo controller)
segment by segment: at the instants ``t_S = DT, 2 DT, ... < T`` (``DT`` a multiple of the
policy's step) it reads the simulated state ``(q_S, q'_S)`` of every reach, asks a
planner for the rest of the movement from there (reference accelerations on the
remaining steps of the policy's grid, :mod:`rtla.rollout.segments`) and continues the
simulation from MuJoCo's full physics state with the new servo targets. Every segment
of every reach runs in one :func:`mujoco.rollout.rollout` call (batched over goals and
perturbed arms, multi-threaded in C); the servo reference restarts at the measured
state, so the tracking error does too.

A planner with a method ``observe`` is also handed, after every segment, the states
measured at the control rate (:class:`Samples`, every physics step), as a robot's joint
states arrive between re-plans.

:func:`closed_loop_reaches` does this for a reach task model: its open-loop prediction
first, then its :meth:`~rtla.rtm.ReachTaskModel.replan` at every instant.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Protocol

import numpy as np

from rtla.errors import ConfigurationError
from rtla.policy import RBFBasis
from rtla.rollout.controllers import servo_targets
from rtla.rollout.segments import integrate_segment


@dataclass(frozen=True)
class Reference:
    """A servo reference from a re-plan instant on: it starts at angles ``q`` and
    velocities ``qd`` ``(G, N)`` and follows ``accelerations`` ``(G, K, N)`` on the ``K``
    steps left (integrated like the policy, :func:`rtla.rollout.segments.integrate_segment`)."""

    q: np.ndarray
    qd: np.ndarray
    accelerations: np.ndarray


@dataclass(frozen=True)
class Samples:
    """What the arm measured and was commanded at its control rate (every physics step)
    during one executed segment, as a real robot's joint states arrive.

    Attributes
    ----------
    step : float
        The control (physics) step ``h`` (s).
    q, qd : numpy.ndarray
        Measured angles and velocities ``(G, I + 1, N)`` from the segment's start to its
        end, ``I`` control steps apart (``qd`` differenced gives the accelerations).
    targets_q, targets_qd : numpy.ndarray
        ``(G, I, N)`` the servos' angle and velocity targets of each control step (from
        ``q[:, i]`` to ``q[:, i + 1]``).
    """

    step: float
    q: np.ndarray
    qd: np.ndarray
    targets_q: np.ndarray
    targets_qd: np.ndarray


#: ``(q_S, q'_S, remaining time, current reference) -> new reference`` (None: keep it).
#: A planner that also has a method ``observe(samples: Samples)`` is handed the states
#: measured at the control rate after every executed segment (before the next re-plan).
Planner = Callable[[np.ndarray, np.ndarray, float, Reference], Reference | None]
#: How a re-plan's reference starts: at the reference's own state (the servos' tracking
#: error is kept) or at the measured state (it restarts from zero); "predictive": the
#: reference continues and its end moves by what the nominal simulator predicts it
#: misses (rtla.rollout.predictive).
ORIGINS = ("predictive", "reference", "state")


class ReplanningModel(Protocol):
    """What :func:`closed_loop_reaches` needs of a model (every ReachTaskModel)."""

    replan_origin: str

    def predict(self, goals: Any, starts: Any = None) -> np.ndarray: ...

    def kinematic_target(self, goals: np.ndarray, starts: np.ndarray) -> np.ndarray: ...

    def replan(
        self,
        states_q: np.ndarray,
        states_qd: np.ndarray,
        remaining_time: float,
        goals: np.ndarray,
        *,
        targets: np.ndarray | None = None,
        reference: Reference | None = None,
    ) -> np.ndarray: ...


@dataclass
class ClosedLoopRun:
    """A batch of reaches executed in closed loop.

    Attributes
    ----------
    t : numpy.ndarray
        The policy's time grid ``(M + 1,)``.
    q, qd : numpy.ndarray
        Simulated angles and velocities on the grid, ``(G, M + 1, N)``.
    reference : numpy.ndarray
        The servo reference angles on the grid, ``(G, M + 1, N)``: the open-loop plan
        up to the first re-plan, then each segment plan from its measured state.
    replan_steps : tuple of int
        Grid indices ``k_S`` of the re-plans.
    replan_seconds : list of float
        Wall time of each batched re-plan call (the planner only).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    reference: np.ndarray
    replan_steps: tuple[int, ...]
    replan_seconds: list[float] = field(default_factory=list)
    #: MuJoCo full physics states ``(G, nstate)`` at each re-plan step.
    states: dict[int, np.ndarray] = field(default_factory=dict)
    #: The servo reference being executed at each re-plan step, before the re-plan.
    references: dict[int, Reference] = field(default_factory=dict)
    #: The states measured at the control rate in each segment (:class:`Samples`).
    samples: list[Samples] = field(default_factory=list)
    #: Wall time of each batched ``planner.observe`` call (planners that have one).
    observe_seconds: list[float] = field(default_factory=list)

    @property
    def final_configuration(self) -> np.ndarray:
        """Simulated ``q(T)``, ``(G, N)``."""
        return self.q[:, -1]


def replan_steps(basis: RBFBasis, every: float) -> tuple[int, ...]:
    """Grid indices of the re-plans every ``every`` s: ``m, 2m, ... < M`` with
    ``m = every / dt`` (a positive integer) and at least 3 steps left after each."""
    try:
        seconds = float(every)
    except (TypeError, ValueError):
        raise ConfigurationError(
            f"--replan-every must be a number of seconds, got {every!r}"
        ) from None
    ratio = seconds / basis.step if np.isfinite(seconds) else np.nan
    multiple = round(ratio) if np.isfinite(ratio) else 0
    if not seconds > 0 or multiple < 1 or abs(ratio - multiple) > 1e-6:
        raise ConfigurationError(
            f"--replan-every must be a positive multiple of the policy's step "
            f"dt = {basis.step:g} s, got {every!r}"
        )
    steps = tuple(range(multiple, basis.n_steps - 2, multiple))
    if not steps:
        raise ConfigurationError(
            f"--replan-every {seconds:g} s leaves no re-plan before T - 3 dt "
            f"(T = {basis.duration:g} s, dt = {basis.step:g} s)"
        )
    return steps


def _initial_states(mujoco: Any, model: Any, starts: np.ndarray) -> np.ndarray:
    """Full physics states at rest at ``starts`` ``(G, N)``, without a loop over goals."""
    data = mujoco.MjData(model)
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, kind))
    mujoco.mj_getState(model, data, state, kind)
    initial = np.tile(state, (len(starts), 1))
    initial[:, 1 : 1 + starts.shape[1]] = starts  # the state is (time, qpos, qvel, ...)
    initial[:, 1 + model.nq : 1 + model.nq + model.nv] = 0.0
    return initial


@lru_cache(maxsize=1)
def _serial(mujoco: Any) -> Any:
    """One :class:`mujoco.rollout.Rollout` without threads, kept: a small batch runs in
    the calling thread without making one per call."""
    return mujoco.rollout.Rollout(nthread=0)


def simulate_steps(
    rollout: Any,
    states: np.ndarray,
    plan_q: np.ndarray,
    plan_qd: np.ndarray,
    models: list[Any] | None = None,
    substeps: int | None = None,
    lead: float = 1.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Simulate reaches from MuJoCo full physics states ``(G, nstate)`` with the servo
    reference ``plan_q``, ``plan_qd`` ``(G, K + 1, N)`` on the grid (first row: now):
    the simulated angles and velocities after each of the ``K substeps`` physics steps,
    ``(G, K substeps, N)``, the full states at the end and the servo targets of every
    step. Reach ``i`` runs on the roll-out's arm ``i`` (or on ``models[i]``, copies of
    the roll-out's model with other parameters, whose time step must then be
    ``dt / substeps``; default: the roll-out's substeps). ``lead``: the position
    targets are the plan's ``lead`` physics steps after each step's start (1: at its
    end, as the servos get them)."""
    from rtla.rollout.mujoco import _mujoco

    mujoco, model = _mujoco(), rollout.model
    sub = rollout.substeps if substeps is None else substeps
    n = plan_q.shape[-1]
    if models is None:
        models = model if rollout.perturbation is None else rollout.perturbed_models(len(states))
    targets = (servo_targets(plan_q, sub, lead), servo_targets(plan_qd, sub))
    control = np.ascontiguousarray(np.concatenate(targets, axis=-1))
    initial = np.ascontiguousarray(states)
    threads = rollout._thread_data
    if len(initial) >= 2 * len(threads):
        simulated, _ = mujoco.rollout.rollout(models, threads, initial, control)
    else:  # a small batch runs in the calling thread: no thread pool to start for it
        simulated, _ = _serial(mujoco).rollout(models, threads[0], initial, control)
    return (
        simulated[..., 1 : 1 + n],
        simulated[..., 1 + model.nq : 1 + model.nq + n],
        np.ascontiguousarray(simulated[:, -1]),
        targets,
    )


def simulate_plan(
    rollout: Any,
    states: np.ndarray,
    plan_q: np.ndarray,
    plan_qd: np.ndarray,
    models: list[Any] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`simulate_steps` on the grid: the simulated angles and velocities at the K
    grid points after now, ``(G, K, N)``, and the full states at the end."""
    q, qd, final, _ = simulate_steps(rollout, states, plan_q, plan_qd, models)
    grid = slice(rollout.substeps - 1, None, rollout.substeps)
    return q[:, grid], qd[:, grid], final


def execute_closed_loop(
    rollout: Any,
    accelerations: np.ndarray,
    starts: np.ndarray,
    planner: Planner,
    every: float,
) -> ClosedLoopRun:
    """Execute plans in MuJoCo, re-planned every ``every`` s from the measured state.

    Parameters
    ----------
    rollout
        A :class:`~rtla.rollout.mujoco.MujocoRollout` with the servo controller
        (nominal or perturbed: reach ``i`` runs on arm ``i`` in every segment).
    accelerations
        ``(G, M, N)`` the open-loop plans' reference accelerations of ``t_1..t_M``.
    starts
        ``(G, N)`` starts at rest.
    planner
        Called at every re-plan instant with the measured ``(G, N)`` angles and
        velocities, the remaining time and the current reference accelerations;
        returns the accelerations ``(G, K, N)`` of the ``K`` steps left. If it has a
        method ``observe``, that gets the :class:`Samples` of every segment executed
        (the states at the control rate), before the re-plan that follows it.
    every
        Re-plan interval (s), a positive multiple of ``dt``, below ``T``.
    """
    from rtla.rollout.mujoco import _mujoco

    if rollout.controller != "servo":
        raise ConfigurationError("closed-loop re-planning needs the servo controller")
    mujoco = _mujoco()
    basis, dt = rollout.basis, rollout.basis.step
    steps = replan_steps(basis, every)
    starts = np.ascontiguousarray(starts, dtype=float)
    g, n = starts.shape
    total = basis.n_steps
    accelerations = np.asarray(accelerations, dtype=float)
    if accelerations.shape != (g, total, n):
        raise ConfigurationError(
            f"accelerations must be {(g, total, n)}, got {accelerations.shape}"
        )
    model = rollout.model
    state = _initial_states(mujoco, model, starts)
    q = np.empty((g, total + 1, n))
    qd = np.empty_like(q)
    reference = np.empty_like(q)
    q[:, 0], qd[:, 0] = starts, 0.0
    plan_q, plan_qd = integrate_segment(starts, np.zeros_like(starts), accelerations, dt)
    plan_a = accelerations
    run = ClosedLoopRun(basis.times, q, qd, reference, steps)
    observe = getattr(planner, "observe", None)
    h = dt / rollout.substeps
    bounds = [0, *steps, total]
    for begin, end in itertools.pairwise(bounds):
        if begin > 0:  # re-plan from the measured state
            run.states[begin] = state
            current = Reference(plan_q[:, 0], plan_qd[:, 0], plan_a)
            run.references[begin] = current
            started = time.perf_counter()
            new = planner(q[:, begin], qd[:, begin], (total - begin) * dt, current)
            run.replan_seconds.append(time.perf_counter() - started)
            if new is not None:  # None: keep the current plan
                plan_a = np.asarray(new.accelerations, dtype=float)
                plan_q, plan_qd = integrate_segment(new.q, new.qd, plan_a, dt)
        length = end - begin
        reference[:, begin : end + 1] = plan_q[:, : length + 1]
        q_steps, qd_steps, state, targets = simulate_steps(
            rollout, state, plan_q[:, : length + 1], plan_qd[:, : length + 1]
        )
        grid = slice(rollout.substeps - 1, None, rollout.substeps)
        q[:, begin + 1 : end + 1], qd[:, begin + 1 : end + 1] = q_steps[:, grid], qd_steps[:, grid]
        measured = Samples(
            h,
            np.concatenate([q[:, begin, None], q_steps], axis=1),
            np.concatenate([qd[:, begin, None], qd_steps], axis=1),
            *targets,
        )
        run.samples.append(measured)
        if observe is not None and end < total:
            started = time.perf_counter()
            observe(measured)
            run.observe_seconds.append(time.perf_counter() - started)
        plan_q, plan_qd, plan_a = plan_q[:, length:], plan_qd[:, length:], plan_a[:, length:]
    return run


def closed_loop_reaches(
    model: ReplanningModel,
    rollout: Any,
    goals: np.ndarray,
    starts: np.ndarray,
    every: float,
    thetas: np.ndarray | None = None,
    origin: str | None = None,
    predictive: Any = None,
) -> ClosedLoopRun:
    """A model's reaches of ``goals`` from ``starts`` in closed loop: its open-loop plan
    (or ``thetas`` ``(G, B, N)``, e.g. refined ones) first, then a re-plan every
    ``every`` s towards the kinematic target of the reach (the posture its open-loop
    plan aims at). ``origin`` (one of :data:`ORIGINS`; default: the model's
    ``replan_origin``) says how: ``"predictive"`` by
    :class:`~rtla.rollout.predictive.PredictiveReplanner` on the roll-out's nominal
    model (``predictive``: its :class:`~rtla.rollout.predictive.PredictiveSettings`),
    the others by :meth:`~rtla.rtm.ReachTaskModel.replan`."""
    origin = model.replan_origin if origin is None else origin
    if origin not in ORIGINS:
        raise ConfigurationError(f"origin must be {' or '.join(ORIGINS)}, got {origin!r}")
    goals = np.asarray(goals, dtype=float)
    starts = np.ascontiguousarray(starts, dtype=float)
    if thetas is None:
        thetas = model.predict(goals, starts)
    accelerations = rollout.basis.accelerations(thetas)[:, 1:]
    targets = model.kinematic_target(goals, starts)
    if origin == "predictive":
        from rtla.rollout.predictive import PredictiveReplanner

        replanner = PredictiveReplanner(
            rollout.nominal(), targets, starts, accelerations, predictive
        )
        return execute_closed_loop(rollout, accelerations, starts, replanner, every)

    def planner(q: np.ndarray, qd: np.ndarray, remaining: float, now: Reference) -> Reference:
        if origin == "state":  # the reference restarts at the measured state, at rest in a
            plan = model.replan(q, qd, remaining, goals, targets=targets)
            return Reference(q, qd, plan)
        plan = model.replan(q, qd, remaining, goals, targets=targets, reference=now)
        return Reference(now.q, now.qd, plan)

    return execute_closed_loop(rollout, accelerations, starts, planner, every)


__all__ = [
    "ORIGINS",
    "ClosedLoopRun",
    "Planner",
    "Reference",
    "ReplanningModel",
    "Samples",
    "closed_loop_reaches",
    "execute_closed_loop",
    "replan_steps",
    "simulate_plan",
    "simulate_steps",
]
