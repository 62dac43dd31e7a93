"""The reach task model (RTM) interface: ``(q_S, p_goal) -> theta`` (spec sec. 6).

Every model implements the same small interface so that babbling, evaluation, the
command line and the model files work with any of them:

* :meth:`ReachTaskModel.predict` -- batched: goals ``(G, p)`` and starts ``(G, N)`` give
  thetas ``(G, B, N)``. The base class validates and broadcasts the inputs and calls
  the subclass's :meth:`ReachTaskModel._predict` with clean ``(G, p)``/``(G, N)`` arrays.
* ``fit(...)`` -- specific to the model (a nearest-neighbour model takes examples, a
  model trained on the task cost takes a budget); returns ``self``.
* :meth:`ReachTaskModel.arrays` and :meth:`ReachTaskModel.config` -- the model's state as
  named numpy arrays and a JSON-able dict; :meth:`ReachTaskModel.from_config` rebuilds the
  model from them (this is what :func:`rtla.rtm.io.save_model` / ``load_model`` store:
  no pickle, nothing executable in a model file).
* :attr:`ReachTaskModel.arm` and :attr:`ReachTaskModel.settings` -- the arm and the
  :class:`rtla.ReachSettings` the model was trained for. A model refuses to predict for
  any other (:meth:`ReachTaskModel.check_compatible`).

Models register under a ``kind`` string with :func:`register_model`; ``load_model``
looks the kind up in :data:`MODEL_KINDS`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar, TypeVar

import numpy as np

from rtla._validate import finite_array
from rtla.arms.base import Arm
from rtla.errors import ConfigurationError
from rtla.registry import Registry
from rtla.rollout.kinematic import ClosedFormRollout
from rtla.rollout.segments import integrate_segment, segment_accelerations
from rtla.task import ReachSettings, ReachTask

#: Fields of :class:`rtla.ReachSettings` that change what a theta does or costs; a model
#: refuses to predict when one of them differs. ``radius`` (only the success test) and
#: ``allow_unreachable`` (only input validation) may differ.
MODEL_SETTINGS_FIELDS = (
    "n_basis",
    "duration",
    "dt",
    "width",
    "reach_weight",
    "comfort_weight",
    "acceleration_weight",
    "limit_weight",
)

#: kind string -> model class, filled by :func:`register_model`.
MODEL_KINDS = Registry("model kind", "kind", sort_known=True)

M = TypeVar("M", bound="type[ReachTaskModel]")


def register_model(cls: M) -> M:
    """Class decorator: make ``cls`` loadable under ``cls.kind``."""
    return MODEL_KINDS.register(cls)


def model_class(kind: str) -> type[ReachTaskModel]:
    """The registered model class of ``kind``; ConfigurationError names the known kinds."""
    return MODEL_KINDS.lookup(kind)


class ReachTaskModel(ABC):
    """A learned map from (start, goal) to the policy parameters theta.

    Parameters
    ----------
    arm
        The arm the model is for.
    settings
        The :class:`rtla.ReachSettings` (basis, costs) the model is for.

    Notes
    -----
    Subclasses set the class attribute ``kind``, implement :meth:`_predict`,
    :meth:`arrays`, :meth:`config` and :meth:`from_config` (and a ``fit``), and are
    decorated with :func:`register_model`.
    """

    kind: ClassVar[str] = ""
    #: How a closed-loop re-plan corrects the reach (rtla.rollout.closed_loop.ORIGINS):
    #: ``"predictive"`` continues the reference being executed and moves its end by the
    #: miss the nominal simulator predicts; ``"state"`` restarts it at the measured state
    #: (:meth:`replan`); ``"reference"`` continues it with a learnt offset.
    replan_origin: str = "predictive"

    def __init__(self, arm: Arm, settings: ReachSettings | None = None) -> None:
        self.arm = arm
        self.settings = settings if settings is not None else ReachSettings()
        #: JSON metadata of the model file it was loaded from ({} for a new model).
        self.metadata: dict[str, Any] = {}

    # ----------------------------------------------------------- interface
    @abstractmethod
    def _predict(self, goals: np.ndarray, starts: np.ndarray) -> np.ndarray:
        """Thetas ``(G, B, N)`` for validated goals ``(G, p)`` and starts ``(G, N)``."""

    @abstractmethod
    def arrays(self) -> dict[str, np.ndarray]:
        """The model's learned state as named numeric arrays (saved to ``model.npz``)."""

    @abstractmethod
    def config(self) -> dict[str, Any]:
        """The model's hyper-parameters as a JSON-able dict (saved to ``model.json``)."""

    @classmethod
    @abstractmethod
    def from_config(
        cls,
        config: dict[str, Any],
        arrays: dict[str, np.ndarray],
        arm: Arm,
        settings: ReachSettings,
    ) -> ReachTaskModel:
        """Rebuild a model from :meth:`config`, :meth:`arrays`, its arm and settings."""

    @property
    def is_fitted(self) -> bool:
        """Whether the model can predict (override if fitting is needed)."""
        return True

    # -------------------------------------------------------------- shapes
    @property
    def theta_shape(self) -> tuple[int, int]:
        """``(B, N)``: basis functions per joint (the settings') and joints (the arm's)."""
        return (self.n_basis, self.n_joints)

    @property
    def n_basis(self) -> int:
        """B."""
        return self.settings.n_basis

    @property
    def n_joints(self) -> int:
        """N."""
        return self.arm.n_joints

    def __repr__(self) -> str:
        return f"{type(self).__name__}(arm={self.arm.spec!r}, kind={self.kind!r})"

    # ----------------------------------------------------------- predicting
    def prepare(self, goals: Any, starts: Any = None) -> tuple[np.ndarray, np.ndarray, bool]:
        """Validate and broadcast inputs to goals ``(G, p)``, starts ``(G, N)``.

        Returns the two arrays and whether the input was a single goal ``(p,)``.
        Raises :class:`~rtla.errors.ConfigurationError` for a goal of the wrong
        dimension (a 3-D goal for a planar model), a start of the wrong length, NaN or
        inf, or mismatched batch sizes.
        """
        goals = np.asarray(goals, dtype=float) if not isinstance(goals, np.ndarray) else goals
        goals = finite_array(goals, "goal", last_dim=self.arm.dim)
        single = goals.ndim == 1
        goals = goals.reshape(-1, self.arm.dim)
        if starts is None:
            starts = self.arm.default_start()
        starts = finite_array(starts, "start", last_dim=self.n_joints)
        starts = starts.reshape(-1, self.n_joints)
        if starts.shape[0] not in (1, goals.shape[0]):
            raise ConfigurationError(
                f"{goals.shape[0]} goals but {starts.shape[0]} starts: "
                "give one start or one per goal"
            )
        starts = np.broadcast_to(starts, (goals.shape[0], self.n_joints))
        return goals, starts, single

    def predict(self, goals: Any, starts: Any = None) -> np.ndarray:
        """Policy parameters for reaching ``goals`` from ``starts`` (at rest).

        Parameters
        ----------
        goals
            ``(G, p)`` (or one goal ``(p,)``), in the world frame, metres.
        starts
            ``(G, N)``, one start ``(N,)``, or None for the arm's default start.

        Returns
        -------
        numpy.ndarray
            ``(G, B, N)`` (``(B, N)`` for a single goal).
        """
        if not self.is_fitted:
            raise ConfigurationError(f"{type(self).__name__} must be fitted before predicting")
        goals, starts, single = self.prepare(goals, starts)
        thetas = self._predict(goals, np.ascontiguousarray(starts))
        return thetas[0] if single else thetas

    def task(
        self, goals: Any, starts: Any = None, *, rollout: Any = None, **overrides: Any
    ) -> ReachTask:
        """A (batched) :class:`rtla.ReachTask` with the model's arm and settings.

        ``rollout`` executes the policies (the kinematic closed form by default, e.g. a
        :class:`rtla.rollout.mujoco.MujocoRollout`); ``overrides`` may change ``radius``
        or ``allow_unreachable`` only.
        """
        goals, starts, single = self.prepare(goals, starts)
        bad = sorted(set(overrides) - {"radius", "allow_unreachable"})
        if bad:
            raise ConfigurationError(
                f"a model's task may only override radius/allow_unreachable, got {bad}"
            )
        fields = {**self.settings.to_dict(), **overrides}
        settings = ReachSettings(**fields)
        if single:
            return ReachTask(self.arm, goals[0], starts[0], settings=settings, rollout=rollout)
        return ReachTask(self.arm, goals, starts, settings=settings, rollout=rollout)

    def predict_task(self, task: ReachTask) -> np.ndarray:
        """Predict for ``task`` after checking it is for this model's arm and settings."""
        self.check_compatible(task.arm, task.settings)
        return self.predict(task.goal, task.start)

    # ---------------------------------------------------------- re-planning
    def kinematic_target(self, goals: Any, starts: Any = None) -> np.ndarray:
        """The posture ``(G, N)`` the model's reach from ``starts`` aims at: ``q(T)`` of
        its prediction on the kinematic closed form (where the goal is reached)."""
        goals, starts, single = self.prepare(goals, starts)
        thetas = self.predict(goals, starts)
        target = ClosedFormRollout(self.settings.basis()).final_configuration(thetas, starts)
        return target[0] if single else target

    def segment_targets(
        self, states_q: np.ndarray, states_qd: np.ndarray, steps: int, targets: np.ndarray
    ) -> np.ndarray:
        """The angles a segment plan of ``steps`` grid steps that restarts at the moving
        states should end at for the executing arm to end at ``targets`` (all
        ``(G, N)``): the targets themselves here; a model of the servos' lag corrects them."""
        return targets

    def reference_offset(
        self,
        states_q: np.ndarray,
        states_qd: np.ndarray,
        reference: Any,
        steps: int,
        targets: np.ndarray,
    ) -> np.ndarray:
        """How far ``(G, N)`` to move the end of the current servo ``reference``
        (:class:`rtla.rollout.closed_loop.Reference`) for the arm to end at ``targets``.
        Here: assume the arm will still lag the reference by what it lags now, so it
        ends at ``q_S + (r_T - r_S)``; a model of the servos' lag knows better."""
        planned_end = integrate_segment(
            reference.q, reference.qd, reference.accelerations, self.settings.dt
        )[0][..., -1, :]
        return targets - (states_q + planned_end - reference.q)

    def replan(
        self,
        states_q: Any,
        states_qd: Any,
        remaining_time: float,
        goals: Any,
        *,
        targets: Any = None,
        reference: Any = None,
    ) -> np.ndarray:
        """The rest of a reach from a moving state: reference accelerations of the
        remaining steps of the policy's grid (closed-loop correction).

        Parameters
        ----------
        states_q, states_qd
            ``(G, N)`` measured angles and velocities at ``T - remaining_time``.
        remaining_time
            Time left (s), a multiple of ``dt`` of at least ``3 dt``.
        goals
            ``(G, p)``.
        targets
            ``(G, N)`` the posture to end at (the reach's :meth:`kinematic_target`);
            default: the kinematic target of a reach from ``states_q``.
        reference
            The servo reference being executed
            (:class:`rtla.rollout.closed_loop.Reference`: its state now and remaining
            accelerations ``(G, K, N)``). Given, the new plan continues it (from its
            state, the servos' tracking error kept): its accelerations plus a segment
            from rest to rest that moves its end by :meth:`reference_offset`. None: the
            plan restarts at the measured state and ends at rest at
            :meth:`segment_targets` (:func:`rtla.rollout.segments.segment_accelerations`).

        Returns
        -------
        numpy.ndarray
            ``(G, K, N)`` with ``K = remaining_time / dt``, integrated like the policy
            from the reference's state (``reference``) or the measured one. From rest
            with the whole duration left and no reference it is the open-loop plan: the
            accelerations of :meth:`predict` at ``t_1..t_M``.
        """
        basis = self.settings.basis()
        goals, q, single = self.prepare(goals, states_q)
        qd = finite_array(states_qd, "state velocity", last_dim=self.n_joints)
        qd = np.broadcast_to(qd.reshape(-1, self.n_joints), q.shape)
        ratio = float(remaining_time) / basis.step
        steps = round(ratio) if np.isfinite(ratio) else -1
        if abs(ratio - steps) > 1e-6 or not 3 <= steps <= basis.n_steps:
            raise ConfigurationError(
                f"remaining_time must be a multiple of dt = {basis.step:g} s between "
                f"{3 * basis.step:g} and {basis.duration:g} s, got {remaining_time!r}"
            )
        if reference is None and steps == basis.n_steps and not np.any(qd):
            plans = basis.accelerations(self.predict(goals, q))[:, 1:]
            return plans[0] if single else plans
        wanted = self.kinematic_target(goals, q) if targets is None else targets
        wanted = np.broadcast_to(np.asarray(wanted, dtype=float), q.shape)
        if reference is None:
            ends = self.segment_targets(q, qd, steps, wanted)
            plans = segment_accelerations(q, qd, ends, steps, basis.step)
        else:
            offset = self.reference_offset(q, qd, reference, steps, wanted)
            rest = np.zeros_like(offset)
            plans = reference.accelerations + segment_accelerations(
                rest, rest, offset, steps, basis.step
            )
        return plans[0] if single else plans

    # --------------------------------------------------------- compatibility
    def check_compatible(self, arm: Arm | str, settings: ReachSettings | None = None) -> None:
        """Raise ConfigurationError naming the difference if ``arm``/``settings`` are not
        the ones this model was trained for."""
        from rtla.arms import arm_from_spec

        spec = arm if isinstance(arm, str) else arm.spec
        try:
            other = arm_from_spec(spec) if isinstance(arm, str) else arm
        except ConfigurationError:
            other = None
        same = other is not None and _same_arm(self.arm, other)
        if not same:
            raise ConfigurationError(
                f"this {self.kind} model was trained for arm {self.arm.spec!r}, not {spec!r}"
            )
        if settings is not None:
            mine, theirs = self.settings.to_dict(), settings.to_dict()
            for name in MODEL_SETTINGS_FIELDS:
                if not _same_value(mine[name], theirs[name]):
                    raise ConfigurationError(
                        f"this {self.kind} model was trained with {name}={mine[name]!r}, "
                        f"not {name}={theirs[name]!r}"
                    )


def _same_value(a: Any, b: Any) -> bool:
    if a is None or b is None:
        return a is b
    return bool(np.isclose(float(a), float(b), rtol=1e-12, atol=0.0))


def _same_arm(a: Arm, b: Arm) -> bool:
    return a.same_kinematics(b)


def rebuild_settings(data: dict[str, Any]) -> ReachSettings:
    """ReachSettings from its :meth:`~rtla.ReachSettings.to_dict` form (unknown names fail)."""
    return ReachSettings.from_kwargs(**data)
