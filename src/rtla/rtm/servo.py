"""A reach task model for the servo-driven arm: a kinematic model plus its learnt servo lag.

A reach task model trained on the kinematic closed form predicts a plan; the PD servos
of the simulated (or real) arm track it with a lag, so the arm ends elsewhere. The lag
is a smooth function of the planned motion: for a start ``q0`` and a minimum-effort plan
that moves the joints by ``d`` (``theta = d v``, :attr:`ClosedFormRollout.minimum_effort_profile`),
the servo-driven arm moves them by ``s(q0, d)``. :class:`ServoCorrectedRTM` learns the
inverse of that map from executed roll-outs and commands, for the kinematic model's
wanted displacement ``d*``, the plan ``d = d* + c(q0, d*)`` whose *execution* moves the
joints by ``d*``:

1. babble around the current inverse estimate (goal babbling in the manner of Rolf,
   Steil & Gienger 2010): goals uniform over the reachable set, the kinematic model's
   ``d*``, commands ``d* + c(q0, d*)`` plus exploration noise, executed by the roll-out
   (MuJoCo); each execution is an example ``(q0, executed d) -> command d``;
2. fit the correction ``c`` (a small MLP, numpy) to every example so far by regression:
   the executed displacement is the input and the command minus it the target;
3. repeat with a smaller noise: the examples concentrate where the model commands.

The servos' lag is learnt, not removed (no feed-forward torque): the correction is
what the executed outcomes teach, and the simulator gives roll-outs only, no gradients.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from rtla._validate import integer, positive
from rtla.arms.base import Arm
from rtla.errors import ConfigurationError
from rtla.rollout.base import Rollout
from rtla.rollout.kinematic import ClosedFormRollout
from rtla.rollout.segments import integrate_segment
from rtla.rtm.amortised.network import MLP
from rtla.rtm.base import ReachTaskModel, register_model
from rtla.rtm.segment_lag import SegmentLag, fit_mlp
from rtla.rtm.segment_training import fit_segment_lag
from rtla.sampling import sample_goals
from rtla.task import ReachSettings

#: Plan profiles of the commands: minimum effort (ends at its peak velocity; the
#: default, and that of every file without the key), rest to rest (ends at rest) or
#: zero vibration (leaves the servo-driven arm's slowest mode unexcited at T).
PROFILES = ("minimum_effort", "rest_to_rest", "zero_vibration")
#: Roll-outs per simulator call while babbling (bounds the memory of a dynamic roll-out).
SLICE = 1024
#: Called after every babbling round with (round, rounds, record dict).
CorrectionProgress = Callable[[int, int, dict[str, float]], None]


class ServoCorrectedRTM(ReachTaskModel):
    """A kinematic reach task model with a learnt correction for the executing servos.

    Parameters
    ----------
    arm, settings
        As every model (the base model's).
    base
        The kinematic reach task model (e.g. the default amortised one), trained.
    rounds, samples, noise, hidden, steps
        Babbling rounds, executed roll-outs per round, exploration noise of the first
        round (rad, halved every round), width of the correction's two hidden layers and
        its gradient steps per fit.
    profile
        The commands' plan profile, one of :data:`PROFILES`: ``"minimum_effort"``
        (:attr:`ClosedFormRollout.minimum_effort_profile`) or ``"rest_to_rest"``
        (:attr:`ClosedFormRollout.rest_to_rest_profile`, ends at rest) or
        ``"zero_vibration"`` (:meth:`ClosedFormRollout.zero_vibration_profile` for the
        slowest oscillating mode of the executing arm held by its servos,
        :func:`~rtla.rollout.controllers.slowest_servo_mode` at the default start,
        found by :meth:`fit`; its frequency scaled by ``mode_scale``).
    mode_scale
        Factor on the frequency of the zero-vibration profile's mode (the reach moves
        the arm away from where the mode is linearised; 0.9 made the human arm's end
        least sensitive to perturbed arms, among 0.6-1.0, on goals and arms other than
        the benchmark's).
    """

    kind = "servo_corrected"

    def __init__(
        self,
        arm: Arm,
        settings: ReachSettings | None = None,
        *,
        base: ReachTaskModel | None = None,
        rounds: int = 3,
        samples: int = 4000,
        noise: float = 0.05,
        hidden: int = 128,
        steps: int = 3000,
        profile: str = "minimum_effort",
        mode_scale: float = 0.9,
    ) -> None:
        super().__init__(arm, settings)
        if profile not in PROFILES:
            raise ConfigurationError(f"profile must be {' or '.join(PROFILES)}, got {profile!r}")
        self.profile = profile
        self.base = base
        self.rounds = integer(rounds, "rounds", minimum=1)
        self.samples = integer(samples, "samples", minimum=10)
        self.noise = positive(noise, "noise", allow_zero=True)
        self.hidden = integer(hidden, "hidden", minimum=1)
        self.steps = integer(steps, "steps", minimum=1)
        self.closed = ClosedFormRollout(self.settings.basis())
        self.mode_scale = positive(mode_scale, "mode_scale")
        #: The servo mode of the zero-vibration profile (rad/s; found by :meth:`fit`).
        self.mode: complex | None = None
        self.network: MLP | None = None
        self.scales: dict[str, np.ndarray] = {}
        self.history: list[dict[str, float]] = []
        #: The servos' lag on closed-loop segments (:meth:`fit_segments`); None: not learnt.
        self.segments: SegmentLag | None = None

    # --------------------------------------------------------------- the map
    @property
    def _profile(self) -> np.ndarray:
        if self.profile == "minimum_effort":
            return self.closed.minimum_effort_profile
        if self.profile == "rest_to_rest":
            return self.closed.rest_to_rest_profile
        if self.mode is None:
            raise ConfigurationError("the zero-vibration profile's mode is found by fit()")
        scaled = self.mode * self.mode_scale
        return self.closed.zero_vibration_profile(scaled)

    @property
    def is_fitted(self) -> bool:
        """Whether the correction has been learnt."""
        return self.network is not None and self.base is not None

    def _inputs(self, starts: np.ndarray, moves: np.ndarray) -> np.ndarray:
        raw = np.concatenate([np.sin(starts), np.cos(starts), moves], axis=-1)
        return ((raw - self.scales["input_mean"]) / self.scales["input_scale"]).astype(np.float32)

    def correction(self, starts: np.ndarray, moves: np.ndarray) -> np.ndarray:
        """``c(q0, d)``: what to add to the wanted displacement ``d`` ``(G, N)``."""
        if self.network is None:
            return np.zeros_like(moves)
        out = self.network.infer(self._inputs(starts, moves)).astype(float)
        return out * self.scales["output_scale"]

    def wanted_moves(self, goals: np.ndarray, starts: np.ndarray) -> np.ndarray:
        """The base model's displacement ``d* = q(T) - q0`` for each goal, ``(G, N)``."""
        assert self.base is not None
        thetas = self.base.predict(goals, starts)
        return self.closed.final_configuration(thetas, starts) - starts

    def kinematic_target(self, goals: Any, starts: Any = None) -> np.ndarray:
        """The base model's final posture ``q0 + d*`` (where the goal is reached)."""
        goals, starts, single = self.prepare(goals, starts)
        target = starts + self.wanted_moves(goals, starts)
        return target[0] if single else target

    def _predict(self, goals: np.ndarray, starts: np.ndarray) -> np.ndarray:
        if not self.is_fitted:
            raise ConfigurationError("the servo correction is not fitted: call fit() first")
        moves = self.wanted_moves(goals, starts)
        return self.closed.thetas_for_moves(moves + self.correction(starts, moves), self._profile)

    # ------------------------------------------------------------- learning
    def _fit_network(self, inputs: np.ndarray, targets: np.ndarray, seed: int) -> None:
        self.network, scales = fit_mlp(inputs, targets, self.hidden, self.steps, seed)
        # the open-loop correction is not clipped (its files and figures stay as they were)
        self.scales = {k: scales[k] for k in ("input_mean", "input_scale", "output_scale")}

    def fit(
        self,
        rollout: Rollout,
        *,
        start_sampler: Callable[[int, np.random.Generator], np.ndarray] | None = None,
        seed: int | np.random.Generator | None = 0,
        progress: CorrectionProgress | None = None,
    ) -> ServoCorrectedRTM:
        """Learn the correction from roll-outs executed by ``rollout`` (e.g. MuJoCo).

        Parameters
        ----------
        rollout
            The executing roll-out (same basis as the settings).
        start_sampler
            ``(n, rng) -> (n, N)`` starts of the babbled reaches; the arm's default
            start by default.
        seed
            Seed of the goals, starts and exploration noise.
        progress
            Called after every round.
        """
        if self.base is None:
            raise ConfigurationError("a servo-corrected model needs a trained base model")
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        n = self.n_joints
        if self.profile == "zero_vibration" and self.mode is None:
            if not hasattr(rollout, "model"):
                raise ConfigurationError("the zero-vibration profile needs a MuJoCo roll-out")
            from rtla.rollout.controllers import slowest_servo_mode

            self.mode = slowest_servo_mode(rollout.model, self.arm.default_start())
        inputs, targets = [], []
        for round_index in range(self.rounds):
            started = time.perf_counter()
            goals = sample_goals(self.arm, self.samples, rng)
            if start_sampler is None:
                starts = np.broadcast_to(self.arm.default_start(), (self.samples, n)).copy()
            else:
                starts = np.asarray(start_sampler(self.samples, rng), dtype=float)
            moves = self.wanted_moves(goals, starts)
            noise = self.noise / 2**round_index
            command = moves + self.correction(starts, moves)
            command = command + rng.normal(scale=noise, size=command.shape)
            plans = self.closed.thetas_for_moves(command, self._profile)
            executed = np.concatenate(  # slices: a simulator keeps every physics step
                [
                    rollout.final_configuration(plans[i : i + SLICE], starts[i : i + SLICE])
                    for i in range(0, len(plans), SLICE)
                ]
            )
            done = executed - starts
            inputs.append(np.concatenate([np.sin(starts), np.cos(starts), done], axis=-1))
            targets.append(command - done)
            self._fit_network(
                np.concatenate(inputs), np.concatenate(targets), int(rng.integers(2**31))
            )
            lag = np.abs(command - done).max(axis=-1)
            record = {
                "round": round_index + 1,
                "examples": float(sum(len(t) for t in targets)),
                "median_lag_rad": float(np.median(lag)),
                "seconds": time.perf_counter() - started,
            }
            self.history.append(record)
            if progress is not None:
                progress(round_index + 1, self.rounds, record)
        return self

    # ------------------------------------------------------------ closed loop
    def segment_targets(
        self, states_q: np.ndarray, states_qd: np.ndarray, steps: int, targets: np.ndarray
    ) -> np.ndarray:
        """The end of a segment plan from the moving states that the servos turn into
        ``targets``: ``q_S + d + c(q_S, q'_S, tau, d)`` with ``d = targets - q_S`` once
        :meth:`fit_segments` has learnt the segments' lag, else ``targets``."""
        if self.segments is None or self.segments.origin != "state":
            return targets
        moves = targets - states_q
        remaining = steps * self.settings.dt
        return states_q + moves + self.segments(states_q, states_qd, remaining, moves)

    def reference_offset(
        self,
        states_q: np.ndarray,
        states_qd: np.ndarray,
        reference: Any,
        steps: int,
        targets: np.ndarray,
    ) -> np.ndarray:
        """How far to move the end of the servo reference being executed: none until
        the lag of its continuation is learnt (the open-loop plan is right for the
        nominal arm)."""
        if self.segments is None or self.segments.origin != "reference":
            return np.zeros_like(targets)
        dt = self.settings.dt
        planned_end = integrate_segment(reference.q, reference.qd, reference.accelerations, dt)
        features = (reference.q, reference.qd, planned_end[0][..., -1, :])
        moves = targets - states_q
        return self.segments(states_q, states_qd, steps * dt, moves, features)

    @property
    def replan_origin(self) -> str:  # type: ignore[override]
        """How a closed-loop re-plan corrects the reach: the learnt segments' origin
        (:meth:`fit_segments`), ``"predictive"`` without them."""
        return "predictive" if self.segments is None else self.segments.origin

    def fit_segments(
        self,
        rollout: Rollout,
        every: float,
        *,
        origin: str = "reference",
        rounds: int = 3,
        samples: int = 2000,
        noise: float = 0.05,
        seed: int | np.random.Generator | None = 0,
        progress: CorrectionProgress | None = None,
    ) -> ServoCorrectedRTM:
        """Learn the servos' lag on closed-loop segments re-planned every ``every`` s
        (:mod:`rtla.rtm.segment_lag`) from segments simulated by ``rollout`` (MuJoCo,
        servo controller) from the states this model's closed-loop reaches visit.

        Parameters
        ----------
        rollout
            The executing roll-out (nominal or perturbed).
        every
            The re-plan interval the segments are learnt at (s).
        origin
            ``"reference"``: learn the offset of the executed reference's end (it is
            continued, the servos' tracking error kept); ``"state"``: learn the
            correction of a segment that restarts at the measured state.
        rounds, samples, noise
            Babbling rounds, reaches per round (each gives one segment per re-plan
            instant) and the first round's exploration noise (rad, halved each round).
        seed
            Seed of the goals and the noise.
        progress
            Called after every round.
        """
        if not self.is_fitted:
            raise ConfigurationError("fit the servo correction before its segments")
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        if origin not in ("reference", "state"):
            raise ConfigurationError(f"origin must be reference or state, got {origin!r}")
        lag = SegmentLag(self.hidden, self.steps, origin)
        self.segments = lag
        fit_segment_lag(self, lag, rollout, every, rounds, samples, noise, rng, progress)
        return self

    # ------------------------------------------------------------- storage
    def arrays(self) -> dict[str, np.ndarray]:
        if not self.is_fitted:
            raise ConfigurationError("the servo correction is not fitted")
        assert self.network is not None and self.base is not None
        out = {f"base.{name}": value for name, value in self.base.arrays().items()}
        out.update({f"correction.w{i}": w for i, w in enumerate(self.network.weights)})
        out.update({f"correction.{name}": value for name, value in self.scales.items()})
        if self.segments is not None:
            out.update(self.segments.arrays("segments"))
        return out

    def config(self) -> dict[str, Any]:
        assert self.base is not None
        return {
            "base_kind": self.base.kind,
            "base_config": self.base.config(),
            "rounds": self.rounds,
            "samples": self.samples,
            "noise": self.noise,
            "hidden": self.hidden,
            "steps": self.steps,
            "profile": self.profile,
            "mode_scale": self.mode_scale,
            "mode": None if self.mode is None else [self.mode.real, self.mode.imag],
            "layers": len(self.network.weights) // 2 if self.network is not None else 0,
            "history": self.history,
            **({} if self.segments is None else {"segments": self.segments.config()}),
        }

    @classmethod
    def from_config(
        cls,
        config: dict[str, Any],
        arrays: dict[str, np.ndarray],
        arm: Arm,
        settings: ReachSettings,
    ) -> ServoCorrectedRTM:
        from rtla.rtm.base import model_class

        try:
            base_class = model_class(str(config["base_kind"]))
            base_arrays = {k[5:]: v for k, v in arrays.items() if k.startswith("base.")}
            base = base_class.from_config(config["base_config"], base_arrays, arm, settings)
            options = {k: config[k] for k in ("rounds", "samples", "noise", "hidden", "steps")}
            options["profile"] = str(config.get("profile", "minimum_effort"))  # added later
            if "mode_scale" in config:
                options["mode_scale"] = float(config["mode_scale"])
            mode = config.get("mode")  # added with the zero-vibration profile
            layers = int(config["layers"])
            weights = [
                np.asarray(arrays[f"correction.w{i}"], dtype=np.float32) for i in range(2 * layers)
            ]
            scales = {
                name: np.asarray(arrays[f"correction.{name}"], dtype=float)
                for name in ("input_mean", "input_scale", "output_scale")
            }
            segments = config.get("segments")  # added with closed-loop re-planning
            lag = None if segments is None else SegmentLag.from_config(segments, arrays, "segments")
        except (KeyError, TypeError, ValueError) as error:
            raise ConfigurationError(f"servo-corrected model file is incomplete: {error}") from None
        model = cls(arm, settings, base=base, **options)
        model.network, model.scales, model.segments = MLP(weights), scales, lag
        model.mode = None if mode is None else complex(float(mode[0]), float(mode[1]))
        model.history = list(config.get("history", []))
        return model


register_model(ServoCorrectedRTM)

__all__ = ["CorrectionProgress", "ServoCorrectedRTM"]
