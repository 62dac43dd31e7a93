"""Babbling of closed-loop segments: the data :class:`~rtla.rtm.segment_lag.SegmentLag`
learns from.

Each round: goals uniform over the reachable set, the model's closed-loop reaches
(:func:`rtla.rollout.closed_loop.closed_loop_reaches`, with the segment lag learnt so
far) executed by the roll-out; from the full physics state at every re-plan instant,
one more segment commanded by the current inverse estimate plus exploration noise is
simulated to ``T`` without further re-plans; each is an example ``(q_S, q'_S, tau,
executed d) -> command - executed d``. The lag is refitted to every example so far.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from rtla.rollout.closed_loop import closed_loop_reaches, simulate_plan
from rtla.rollout.segments import integrate_segment, segment_accelerations
from rtla.rtm.segment_lag import SegmentLag, segment_features
from rtla.sampling import sample_goals


def fit_segment_lag(
    model: Any,
    lag: SegmentLag,
    rollout: Any,
    every: float,
    rounds: int,
    samples: int,
    noise: float,
    rng: np.random.Generator,
    progress: Callable[[int, int, dict[str, float]], None] | None = None,
) -> None:
    """Babble segments with ``model`` (whose ``segment_targets`` uses ``lag``) and fit
    ``lag`` after every round (see the module docstring)."""
    basis = rollout.basis
    dt, total = basis.step, basis.n_steps
    lag.every = float(every)
    inputs: list[np.ndarray] = []
    targets: list[np.ndarray] = []
    n = model.n_joints
    for round_index in range(rounds):
        started = time.perf_counter()
        goals = sample_goals(model.arm, samples, rng)
        starts = np.broadcast_to(model.arm.default_start(), (samples, n)).copy()
        run = closed_loop_reaches(model, rollout, goals, starts, every)
        wanted_end = model.kinematic_target(goals, starts)
        scale = noise / 2**round_index
        misses = []
        for k in run.replan_steps:
            q, qd = run.q[:, k], run.qd[:, k]
            remaining, steps = (total - k) * dt, total - k
            wanted = wanted_end - q
            shift = rng.normal(scale=scale, size=q.shape)
            if lag.origin == "state":
                command = wanted + lag(q, qd, remaining, wanted) + shift
                origin_q, origin_qd = q, qd
                plan = segment_accelerations(q, qd, q + command, steps, dt)
            else:
                now = run.references[k]
                planned_end = integrate_segment(now.q, now.qd, now.accelerations, dt)[0][:, -1]
                features = (now.q, now.qd, planned_end)
                command = lag(q, qd, remaining, wanted, features) + shift
                origin_q, origin_qd = now.q, now.qd
                rest = np.zeros_like(q)
                plan = now.accelerations + segment_accelerations(rest, rest, command, steps, dt)
            plan_q, plan_qd = integrate_segment(origin_q, origin_qd, plan, dt)
            executed = simulate_plan(rollout, run.states[k], plan_q, plan_qd)[0][:, -1]
            done = executed - q
            reference = None if lag.origin == "state" else features
            inputs.append(segment_features(q, qd, np.asarray(remaining), done, reference))
            targets.append(command - (done if lag.origin == "state" else 0.0))
        misses.append(np.abs(run.final_configuration - wanted_end).max(axis=-1))
        lag.fit(np.concatenate(inputs), np.concatenate(targets), int(rng.integers(2**31)))
        record = {
            "round": round_index + 1,
            "examples": float(sum(len(t) for t in targets)),
            "median_closed_loop_miss_rad": float(np.median(misses[-1])),
            "seconds": time.perf_counter() - started,
        }
        lag.history.append(record)
        if progress is not None:
            progress(round_index + 1, rounds, record)


__all__ = ["fit_segment_lag"]
