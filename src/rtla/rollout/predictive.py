"""Predictive re-planning: the rest of a reach corrected through a simulator of the arm.

A closed-loop re-plan at ``t_S`` knows the measured state ``(q_S, q'_S)`` of the arm, the
servo reference being executed and the posture the reach must end at (the model's
:meth:`~rtla.rtm.ReachTaskModel.kinematic_target`). :class:`PredictiveReplanner`
continues that reference (so the servos' tracking error, which drives them, is kept)
and moves its end by an offset ``Delta`` with a rest-to-rest segment
(:func:`rtla.rollout.segments.segment_accelerations`). The offset comes from the arm's
dynamics: the remaining movement is simulated from the measured state on the arm's
MuJoCo model (every goal of the batch in one :func:`mujoco.rollout.rollout` call), and
``Delta`` is moved by the predicted miss, ``Delta <- Delta + (target - q_T)``, for
:attr:`PredictiveSettings.iterations` simulations.

Which model? The arm that executes is never exactly the nominal one. Each re-plan first
*identifies* it: the factors on the nominal model's :attr:`PredictiveSettings.identify`
parameters (servo gains by default) that explain the motion measured so far, for every
reach of the batch at once. By default (``identification="linear"``,
:mod:`rtla.rollout.linear_identification`) from the states measured at the control rate
(:meth:`PredictiveReplanner.observe`, :class:`~rtla.rollout.closed_loop.Samples`): the
servo torque is linear in the gain factors and the nominal inverse dynamics says what
torque each sample needed, so a least squares per joint fits them, accumulated over
every sample of the reach. ``identification="gauss_newton"``
(:mod:`rtla.rollout.identification`) fits them to the states at the re-plan instants of
the last :attr:`PredictiveSettings.window_s` seconds by simulating that window ``P + 1``
times per step (and can identify link masses). The prediction then runs on the
identified arm, with at most :attr:`PredictiveSettings.prediction_steps` physics steps
(the time step coarser while much of the reach is left, the executing arm's at the end).
With ``identify=()`` it runs on the nominal model, and successive re-plans can only
extrapolate how the nominal prediction drifts (:attr:`PredictiveSettings.drift`).

On the nominal arm the prediction is the execution, so the closed loop is the open
loop's quality or better and never compounds over successive re-plans: each one starts
from what the previous ones did.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtla.errors import ConfigurationError
from rtla.rollout.closed_loop import Reference, Samples, _initial_states, simulate_steps
from rtla.rollout.identification import ArmParameters, ModelPool, identify
from rtla.rollout.linear_identification import LinearIdentification
from rtla.rollout.segments import integrate_segment, segment_accelerations

#: How :class:`PredictiveReplanner` identifies the executing arm.
IDENTIFICATIONS = ("linear", "gauss_newton")


@dataclass(frozen=True)
class PredictiveSettings:
    """Settings of :class:`PredictiveReplanner`.

    Attributes
    ----------
    iterations
        Most simulations of the rest of the reach per re-plan (each moves the offset by
        the predicted miss).
    identify
        Parameter groups of the executing arm estimated online
        (:data:`rtla.rollout.identification.PARAMETER_GROUPS`; the linear
        identification: gains and damping); ``()``: predict on the nominal model.
    identification
        One of :data:`IDENTIFICATIONS`: ``"linear"`` (least squares on the states
        measured at the control rate) or ``"gauss_newton"`` (simulated windows fitted
        to the states at the re-plan instants).
    sample_stride
        The linear identification uses every ``sample_stride``-th control step of the
        measured states (each one's equations are exact; fewer cost less).
    prediction_steps
        Most physics steps a re-plan simulates: with ``K`` grid steps left its
        simulations run ``min(substeps, max(1, prediction_steps // K))`` per grid step
        (``None``: the executing arm's substeps always), and as many of the
        ``iterations`` as the budget holds (at least one).
    prediction_min_substeps
        The fewest physics steps per grid step of a prediction, whatever the budget (one
        step of the policy's ``dt`` diverges on the Panda's light wrist; a prediction
        that diverges anyway is run again at the arm's own step).
    matched_lead
        On a coarser time step than the arm's, give the simulated position servos the
        plan's angle one *arm's* physics step after each step's start (the lead the
        arm's servos have) instead of at the step's end: the coarse prediction's error
        is mostly that lead (on perturbed human arms its worst miss 17 -> 3 mm).
    window_s
        Seconds of measured motion (back from each re-plan) the Gauss-Newton
        identification fits (the linear one fits all of it).
    identification_steps
        Gauss-Newton steps per re-plan.
    ridge
        Weight of the pull of the estimates towards the nominal model.
    drift
        Without identification: the fraction of the drift of the predicted end
        between the last two re-plans, extrapolated over the time left, that is
        corrected in advance (0.5 was the best of 0, 0.5 and 1 on perturbed human arms
        re-planned every 0.04 s).
    """

    iterations: int = 1
    identify: tuple[str, ...] = ("gains",)
    identification: str = "linear"
    sample_stride: int = 5
    prediction_steps: int | None = 60
    prediction_min_substeps: int = 2
    matched_lead: bool = True
    window_s: float = 0.4
    identification_steps: int = 2
    ridge: float = 1e-3
    drift: float = 0.5

    def __post_init__(self) -> None:
        names = ("iterations", "identification_steps", "sample_stride", "prediction_min_substeps")
        for name in names:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigurationError(f"{name} must be an integer >= 1, got {value!r}")
        if self.identification not in IDENTIFICATIONS:
            raise ConfigurationError(
                f"identification must be {' or '.join(IDENTIFICATIONS)}, "
                f"got {self.identification!r}"
            )
        steps = self.prediction_steps
        if steps is not None and (
            isinstance(steps, bool) or not isinstance(steps, int) or steps < 1
        ):
            raise ConfigurationError(
                f"prediction_steps must be None or an integer >= 1, got {steps!r}"
            )
        if not 0.0 <= float(self.drift) <= 1.0:
            raise ConfigurationError(f"drift must be in [0, 1], got {self.drift!r}")
        if not float(self.window_s) > 0 or not float(self.ridge) > 0:
            raise ConfigurationError(
                f"window_s and ridge must be > 0, got {self.window_s!r} and {self.ridge!r}"
            )


def physics_states(
    rollout: Any, q: np.ndarray, qd: np.ndarray, template: np.ndarray | None = None
) -> np.ndarray:
    """MuJoCo full physics states ``(G, nstate)`` of ``rollout``'s model with the arm at
    angles ``q`` and velocities ``qd`` ``(G, N)`` (everything else at its default, or
    as in ``template``, one such state ``(nstate,)``: no ``MjData`` made)."""
    model = rollout.model
    if template is None:
        from rtla.rollout.mujoco import _mujoco

        states = _initial_states(_mujoco(), model, q)
    else:
        states = np.tile(template, (len(q), 1))
        states[:, 1 : 1 + q.shape[1]] = q
    states[:, 1 + model.nq : 1 + model.nq + q.shape[1]] = qd
    return states


@dataclass
class ReplanTimes:
    """Wall time (s) of the last re-plan's parts (identification: solving for the
    factors) and of the last :meth:`PredictiveReplanner.observe` (accumulating a
    segment's samples)."""

    observe: float = 0.0
    identification: float = 0.0
    prediction: float = 0.0
    plan: float = 0.0
    history: list[dict[str, float]] = field(default_factory=list)


def _needless(model: Any) -> int:
    """What a prediction on ``model`` need not compute: its sensors, and contacts when
    no geom can collide (rtla's arms have none); the motion is the same bit for bit."""
    import mujoco

    flags = mujoco.mjtDisableBit
    colliding = np.any(model.geom_contype != 0) or np.any(model.geom_conaffinity != 0)
    return int(flags.mjDSBL_SENSOR) | (0 if colliding else int(flags.mjDSBL_CONTACT))


class PredictiveReplanner:
    """A :data:`~rtla.rollout.closed_loop.Planner` that corrects the reference being
    executed through a simulator of the arm, identified online (module docstring).

    Parameters
    ----------
    predictor
        The nominal :class:`~rtla.rollout.mujoco.MujocoRollout` (servo controller);
        :meth:`MujocoRollout.nominal` of the executing roll-out.
    targets
        ``(G, N)`` the postures the reaches must end at.
    starts, accelerations
        ``(G, N)`` the starts (at rest) and ``(G, M, N)`` the open-loop reference
        accelerations being executed before the first re-plan.
    settings
        See :class:`PredictiveSettings`.
    """

    def __init__(
        self,
        predictor: Any,
        targets: np.ndarray,
        starts: np.ndarray,
        accelerations: np.ndarray,
        settings: PredictiveSettings | None = None,
    ) -> None:
        if getattr(predictor, "perturbation", None) is not None:
            raise ConfigurationError("the predictor must be the nominal model (no perturbation)")
        self.predictor = predictor
        self.targets = np.asarray(targets, dtype=float)
        self.settings = settings if settings is not None else PredictiveSettings()
        dt = predictor.basis.step
        starts = np.asarray(starts, dtype=float)
        g, n = starts.shape
        #: The servo reference executed so far and planned from now, ``(G, M + 1, N)``.
        self.reference_q, self.reference_qd = integrate_segment(
            starts, np.zeros_like(starts), np.asarray(accelerations, dtype=float), dt
        )
        self._start_states = physics_states(predictor, starts, np.zeros_like(starts))
        self._template = self._start_states[0].copy()
        self._measured: dict[int, np.ndarray] = {}
        self.parameters = ArmParameters(predictor.model, n, self.settings.identify)
        self.linear = (
            LinearIdentification(
                predictor.model,
                n,
                g,
                self.settings.identify,
                self.settings.ridge,
                self.settings.sample_stride,
                predictor.effort,
            )
            if self.settings.identification == "linear" and self.parameters.count
            else None
        )
        #: The current estimate of every reach's log-factors ``(G, P)``.
        self.log_factors = np.zeros((g, self.parameters.count))
        self._pool = ModelPool(self.parameters, _needless(predictor.model))
        # the models of the predictions (and of the Gauss-Newton probes), made once
        gauss_newton = self.linear is None and self.parameters.count
        self._pool.reserve(g * (self.parameters.count + 1) if gauss_newton else g)
        self._last_end: np.ndarray | None = None
        self._last_remaining: float | None = None
        #: Wall time of the last re-plan's identification, prediction and planning.
        self.times = ReplanTimes()

    def observe(self, samples: Samples) -> None:
        """Take the states measured at the control rate during the segment just executed
        (:func:`~rtla.rollout.closed_loop.execute_closed_loop` calls it). The linear
        identification accumulates them here, as a controller does while the samples
        arrive (:attr:`ReplanTimes.observe`); the next re-plan solves."""
        started = time.perf_counter()
        if self.linear is not None:
            self.linear.add(samples)
        self.times.observe = time.perf_counter() - started

    def _simulate(
        self,
        models: list[Any],
        states: np.ndarray,
        plan_q: np.ndarray,
        plan_qd: np.ndarray,
        substeps: int | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Simulated angles and velocities on the grid after the start, ``(R, K, N)``."""
        most = self.predictor.substeps
        sub = most if substeps is None else substeps
        for model in models:
            model.opt.timestep = self.predictor.basis.step / sub
        lead = sub / most if self.settings.matched_lead else 1.0
        q, qd, end, _ = simulate_steps(self.predictor, states, plan_q, plan_qd, models, sub, lead)
        q, qd = q[:, sub - 1 :: sub], qd[:, sub - 1 :: sub]
        # MuJoCo resets a simulation that diverges (its clock restarts): again at the
        # arm's own step, those alone
        elapsed = (plan_q.shape[1] - 1) * self.predictor.basis.step
        clock = np.abs(end[:, 0] - states[:, 0] - elapsed) > 1e-9
        diverged = np.flatnonzero(clock | ~np.isfinite(q[:, -1]).all(axis=-1))
        if sub < most and diverged.size:
            rows = [models[i] for i in diverged]
            again = (states[diverged], plan_q[diverged], plan_qd[diverged])
            q[diverged], qd[diverged] = self._simulate(rows, *again, most)
        return q, qd

    def _identify(self, step: int) -> None:
        """Refit the log-factors to the measurements up to ``step``."""
        if self.linear is not None:
            self.log_factors = self.linear.log_factors()
            return
        window = round(self.settings.window_s / self.predictor.basis.step)
        earlier = [k for k in self._measured if k <= step - window]
        origin = max(earlier, default=0)
        if origin == 0:
            states = self._start_states
        else:
            measured = self._measured[origin]
            states = physics_states(self.predictor, measured[:, 0], measured[:, 1], self._template)
        steps = np.array([k for k in sorted(self._measured) if origin < k <= step])
        data = np.stack([self._measured[k] for k in steps], axis=1)  # (G, m, 2, N)
        self.log_factors = identify(
            self._simulate,
            self._pool,
            self.log_factors,
            states,
            self.reference_q[:, origin : step + 1],
            self.reference_qd[:, origin : step + 1],
            steps - origin,
            data,
            iterations=self.settings.identification_steps,
            ridge=self.settings.ridge,
        )

    def prediction_substeps(self, steps: int) -> int:
        """Physics steps per grid step of a prediction over ``steps`` grid steps."""
        budget, most = self.settings.prediction_steps, self.predictor.substeps
        fewest = min(most, self.settings.prediction_min_substeps)
        return most if budget is None else min(most, max(fewest, budget // steps))

    def prediction_iterations(self, steps: int) -> int:
        """Simulations of a re-plan with ``steps`` grid steps left: up to
        :attr:`PredictiveSettings.iterations`, as many as its physics-step budget holds
        (at least one)."""
        budget, most = self.settings.prediction_steps, self.settings.iterations
        if budget is None:
            return most
        return min(most, max(1, budget // (steps * self.prediction_substeps(steps))))

    def predicted_end(
        self, states: np.ndarray, reference: Reference, accelerations: np.ndarray
    ) -> np.ndarray:
        """The predicted ``q(T)`` ``(G, N)`` from full states ``states`` under the
        reference that starts at ``reference``'s state with ``accelerations`` (on the
        identified arms, or the nominal one without identification)."""
        dt = self.predictor.basis.step
        plan_q, plan_qd = integrate_segment(reference.q, reference.qd, accelerations, dt)
        models = self._pool.models(self.log_factors)
        sub = self.prediction_substeps(accelerations.shape[1])
        return self._simulate(models, states, plan_q, plan_qd, sub)[0][:, -1]

    def __call__(
        self, q: np.ndarray, qd: np.ndarray, remaining: float, now: Reference
    ) -> Reference:
        """The new reference from the measured ``q``, ``qd`` ``(G, N)`` with ``remaining``
        seconds left, continuing ``now`` (the reference being executed)."""
        started = time.perf_counter()
        steps = now.accelerations.shape[1]
        step = self.reference_q.shape[1] - 1 - steps
        dt = self.predictor.basis.step
        if self.linear is None:  # the Gauss-Newton identification fits these
            self._measured[step] = np.stack([q, qd], axis=1)
        if self.parameters.count:
            self._identify(step)
        identified = time.perf_counter()
        states = physics_states(self.predictor, q, qd, self._template)
        rest = np.zeros_like(q)
        offset = np.zeros_like(q)
        plan = now.accelerations
        drift = np.zeros_like(q)
        simulating = 0.0
        for iteration in range(self.prediction_iterations(steps)):
            before = time.perf_counter()
            end = self.predicted_end(states, now, plan)
            simulating += time.perf_counter() - before
            if iteration == 0 and self._last_end is not None and not self.parameters.count:
                assert self._last_remaining is not None
                rate = (end - self._last_end) / (self._last_remaining - remaining)
                drift = self.settings.drift * rate * remaining
            offset = offset + (self.targets - drift - end)
            plan = now.accelerations + segment_accelerations(rest, rest, offset, steps, dt)
        # what the new reference is predicted to reach (the offset moves the end nearly
        # one to one): the next re-plan's prediction drifts from here
        self._last_end = self.targets - drift
        self._last_remaining = remaining
        new_q, new_qd = integrate_segment(now.q, now.qd, plan, dt)
        self.reference_q[:, step:], self.reference_qd[:, step:] = new_q, new_qd
        finished = time.perf_counter()
        times = self.times
        times.identification = identified - started
        times.prediction = simulating
        times.plan = finished - identified - simulating
        times.history.append(
            {
                "observe": times.observe,
                "identification": times.identification,
                "prediction": simulating,
                "plan": times.plan,
            }
        )
        times.observe = 0.0
        return Reference(now.q, now.qd, plan)


__all__ = [
    "IDENTIFICATIONS",
    "PredictiveReplanner",
    "PredictiveSettings",
    "ReplanTimes",
    "physics_states",
]
