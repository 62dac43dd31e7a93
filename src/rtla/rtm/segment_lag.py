"""The servos' lag on closed-loop segments, learnt from simulated segments.

A closed-loop re-plan at ``t_S`` restarts the servo reference at the measured state
``(q_S, q'_S)`` and plans the rest of the reach to end at rest
(:mod:`rtla.rollout.segments`). The servo-driven arm does not follow it exactly: from
a moving state, in the time ``tau = T - t_S`` left, a segment commanded to move the
joints by ``d`` moves them by ``s(q_S, q'_S, tau, d)``. Since the reference restarts at
the measured state, the tracking error restarts too, and that map depends on the state,
the time left and the command only. :class:`SegmentLag` learns its inverse the way
:class:`~rtla.rtm.servo.ServoCorrectedRTM` learns the open-loop one: each simulated
segment is an example ``(q_S, q'_S, tau, executed d) -> command - executed d``, fitted by
a small numpy MLP; the segments start from the states the model's own closed-loop
reaches visit (goal babbling around the current inverse estimate).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rtla.rtm.amortised.network import MLP, Adam, one_cycle_learning_rate

#: Scale of the joint velocities in the inputs (rad/s).
VELOCITY_SCALE = 10.0


def fit_mlp(
    inputs: np.ndarray, targets: np.ndarray, hidden: int, steps: int, seed: int
) -> tuple[MLP, dict[str, np.ndarray]]:
    """A two-hidden-layer MLP fitted by regression (Adam, one-cycle rate), and the
    input / output scales it was fitted with."""
    rng = np.random.default_rng(seed)
    mean, scale = inputs.mean(axis=0), inputs.std(axis=0) + 1e-6
    output_scale = targets.std(axis=0) + 1e-9
    scales = {
        "input_mean": mean,
        "input_scale": scale,
        "output_scale": output_scale,
        # the range of the corrections seen: a prediction is held inside it (an MLP
        # extrapolates badly: 0.13 rad at a Panda's last re-plan, a 94 mm miss)
        "output_low": targets.min(axis=0),
        "output_high": targets.max(axis=0),
    }
    x = ((inputs - mean) / scale).astype(np.float32)
    y = (targets / output_scale).astype(np.float32)
    network = MLP.initialise([x.shape[1], hidden, hidden, y.shape[1]], rng, 0.1)
    optimiser = Adam(network.weights)
    batch = min(1024, x.shape[0])
    for step in range(steps):
        rows = rng.integers(0, x.shape[0], batch)
        out, cache = network.forward(x[rows], keep=True)
        grads = network.backward((2.0 / batch) * (out - y[rows]), cache)
        optimiser.step(
            network.weights, grads, one_cycle_learning_rate(step / steps, 3e-3, 0.05, 0.02)
        )
    return network, scales


def segment_features(
    q: np.ndarray,
    qd: np.ndarray,
    remaining: np.ndarray,
    moves: np.ndarray,
    reference: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Raw inputs: ``sin q, cos q, q' / 10, tau, d`` and, for a reference that is
    continued, its tracking error ``r_S - q_S``, ``(r'_S - q'_S) / 10`` and its planned
    end relative to the arm ``r_T - q_S`` (``reference = (r_S, r'_S, r_T)``)."""
    tau = np.broadcast_to(np.asarray(remaining, dtype=float), q.shape[:-1])[..., None]
    parts = [np.sin(q), np.cos(q), qd / VELOCITY_SCALE, tau, moves]
    if reference is not None:
        r, rd, end = reference
        parts += [r - q, (rd - qd) / VELOCITY_SCALE, end - q]
    return np.concatenate(parts, axis=-1)


class SegmentLag:
    """``c(q_S, q'_S, tau, d)``: what to add to a segment's wanted displacement ``d``.

    Parameters
    ----------
    hidden, steps
        Width of the two hidden layers and gradient steps per fit.
    """

    def __init__(self, hidden: int = 128, steps: int = 3000, origin: str = "reference") -> None:
        #: ``"reference"``: the offset of a continued reference's end; ``"state"``: the
        #: correction of a segment that restarts at the measured state.
        self.origin = origin
        self.hidden = hidden
        self.steps = steps
        self.network: MLP | None = None
        self.scales: dict[str, np.ndarray] = {}
        self.history: list[dict[str, float]] = []
        self.every: float | None = None

    def __call__(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        remaining: float,
        moves: np.ndarray,
        reference: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """The correction ``(G, N)`` (zero before the first fit)."""
        if self.network is None:
            return np.zeros_like(moves)
        raw = segment_features(q, qd, np.asarray(remaining), moves, reference)
        x = ((raw - self.scales["input_mean"]) / self.scales["input_scale"]).astype(np.float32)
        out = self.network.infer(x).astype(float) * self.scales["output_scale"]
        if "output_low" in self.scales:
            out = np.clip(out, self.scales["output_low"], self.scales["output_high"])
        return out

    def fit(self, inputs: np.ndarray, targets: np.ndarray, seed: int) -> None:
        """Fit to raw features (:func:`segment_features`) and corrections."""
        self.network, self.scales = fit_mlp(inputs, targets, self.hidden, self.steps, seed)

    # ------------------------------------------------------------- storage
    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        """The learnt state under ``prefix.`` names (none before a fit)."""
        if self.network is None:
            return {}
        out = {f"{prefix}.w{i}": w for i, w in enumerate(self.network.weights)}
        out.update({f"{prefix}.{name}": value for name, value in self.scales.items()})
        return out

    def config(self) -> dict[str, Any]:
        """Hyper-parameters, layers, the re-plan interval it was learnt for, history."""
        layers = len(self.network.weights) // 2 if self.network is not None else 0
        return {
            "origin": self.origin,
            "hidden": self.hidden,
            "steps": self.steps,
            "layers": layers,
            "every": self.every,
            "history": self.history,
        }

    @classmethod
    def from_config(
        cls, config: dict[str, Any], arrays: dict[str, np.ndarray], prefix: str
    ) -> SegmentLag:
        """Rebuild from :meth:`config` and :meth:`arrays` (KeyError when incomplete)."""
        lag = cls(int(config["hidden"]), int(config["steps"]), str(config["origin"]))
        layers = int(config["layers"])
        if layers:
            lag.network = MLP(
                [np.asarray(arrays[f"{prefix}.w{i}"], dtype=np.float32) for i in range(2 * layers)]
            )
            lag.scales = {
                name: np.asarray(arrays[f"{prefix}.{name}"], dtype=float)
                for name in ("input_mean", "input_scale", "output_scale")
            }
            for name in ("output_low", "output_high"):  # absent from the first files
                if f"{prefix}.{name}" in arrays:
                    lag.scales[name] = np.asarray(arrays[f"{prefix}.{name}"], dtype=float)
        lag.every = None if config.get("every") is None else float(config["every"])
        lag.history = list(config.get("history", []))
        return lag


__all__ = ["VELOCITY_SCALE", "SegmentLag", "fit_mlp", "segment_features"]
