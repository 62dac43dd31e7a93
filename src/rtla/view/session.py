"""The computations behind the viewer, without any user interface.

A :class:`ReachSession` holds an arm, optionally a trained reach task model, and the
reach settings; it turns a goal into a :class:`Plan` (a joint trajectory and what a
person wants to know about it) in the ways the viewer offers: one-shot prediction
with the model (:meth:`ReachSession.predict`), PI^BB from scratch with a callback per
update (:meth:`ReachSession.learn`), a few PI^BB updates from the current plan
(:meth:`ReachSession.refine`), the plan tracked in MuJoCo
(:meth:`ReachSession.simulate`), and the export of the trajectory files
(:meth:`ReachSession.export`, the formats of ``--out --control-rate``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from rtla.arms.base import Arm
from rtla.execute.formats import to_csv_text, to_json_document, to_ros_yaml
from rtla.execute.plan import DEFAULT_CONTROL_RATE_HZ, executable_reach
from rtla.pibb import PIBB, PIBBSettings
from rtla.reach_settings import ReachSettings
from rtla.rtm.base import ReachTaskModel
from rtla.task import ReachTask

#: Cost terms a plan reports (the keys of :meth:`rtla.ReachTask.evaluate`).
COST_TERMS = ("reach", "comfort", "acceleration", "limits", "rest")

#: Called after every PI^BB update with (update, the mean's plan).
LearnCallback = Callable[[int, "Plan"], None]


@dataclass(frozen=True, eq=False)
class Plan:
    """One reach: its trajectory and its outcome.

    Attributes
    ----------
    source : str
        How it was made: ``model``, ``pibb``, ``refined``, ``mujoco`` or ``store`` (a
        babbling store's reach).
    goal, start, theta : numpy.ndarray
        ``(p,)``, ``(N,)`` and ``(B, N)``.
    t, q : numpy.ndarray
        Times ``(M + 1,)`` (s) and joint positions ``(M + 1, N)`` of the roll-out.
    distance_m, cost : float
        Final distance to the goal and the total cost (eq. 3 and the limit terms).
    success : bool
        ``distance_m < R_c``.
    costs : dict of float
        The cost terms (:data:`COST_TERMS`).
    compute_s : float
        Time spent making the plan (a model's query, or the learning).
    updates : int
        PI^BB updates behind it (0 for a one-shot prediction).
    """

    source: str
    goal: np.ndarray
    start: np.ndarray
    theta: np.ndarray
    t: np.ndarray
    q: np.ndarray
    distance_m: float
    success: bool
    cost: float
    costs: dict[str, float]
    compute_s: float
    updates: int = 0
    table: tuple[list[str], np.ndarray] | None = field(default=None, repr=False)

    @property
    def duration_s(self) -> float:
        """The planned duration T (s)."""
        return float(self.t[-1])


@dataclass(frozen=True)
class Execution:
    """What the robot would execute of a plan: duration, whether every limit holds, and
    the worst violations in brief (``velocity of joint 2 (2.54 > 2.18)``)."""

    duration_s: float
    limits_hold: bool
    violations: list[str]


class ReachSession:
    """Plans reaches of ``arm`` to goals the viewer is given.

    Parameters
    ----------
    arm
        The arm.
    model
        A trained reach task model for that arm (its settings are used), or ``None``.
    settings
        Reach settings without a model (default :class:`rtla.ReachSettings`).
    pibb
        PI^BB settings of :meth:`learn`.
    seed
        Seed of PI^BB and of the refinement.
    """

    def __init__(
        self,
        arm: Arm,
        model: ReachTaskModel | None = None,
        *,
        settings: ReachSettings | None = None,
        pibb: PIBBSettings | None = None,
        seed: int = 0,
    ) -> None:
        self.arm = model.arm if model is not None else arm
        self.model = model
        base = model.settings if model is not None else (settings or ReachSettings())
        self.settings = replace(base, allow_unreachable=True)  # the gizmo goes anywhere
        self.pibb = pibb or PIBBSettings()
        self.seed = seed
        self.start = self.arm.default_start()

    def task(self, goal: Any, rollout: Any = None, start: Any = None) -> ReachTask:
        """The reach task to ``goal`` from ``start`` (default: the session's start)."""
        goal = np.asarray(goal, dtype=float).reshape(-1)[: self.arm.dim]
        start = self.start if start is None else np.asarray(start, dtype=float)
        return ReachTask(self.arm, goal, start, settings=self.settings, rollout=rollout)

    def outside(self, goal: Any) -> float:
        """How far ``goal`` lies outside the reachable set (m; 0 inside)."""
        return float(self.arm.distance_outside(np.asarray(goal, dtype=float)[: self.arm.dim]))

    def plan(
        self, task: ReachTask, theta: np.ndarray, source: str, compute_s: float, updates: int = 0
    ) -> Plan:
        """The :class:`Plan` of ``theta`` on ``task``."""
        outcome = task.evaluate(theta)
        trajectory = task.trajectory(theta)
        return Plan(
            source=source,
            goal=np.asarray(task.goal, dtype=float),
            start=np.asarray(task.start, dtype=float),
            theta=np.asarray(theta, dtype=float),
            t=np.asarray(trajectory.t, dtype=float),
            q=np.asarray(trajectory.q, dtype=float),
            distance_m=float(outcome["distance"]),
            success=bool(outcome["distance"] < task.radius),
            cost=float(outcome["cost"]),
            costs={term: float(outcome[term]) for term in COST_TERMS},
            compute_s=compute_s,
            updates=updates,
            table=trajectory.table(),
        )

    @property
    def radius(self) -> float:
        """R_c (m)."""
        return float(self.settings.convergence_radius(self.arm))

    def predict(self, goal: Any) -> Plan:
        """The model's one-shot reach to ``goal`` (needs a model)."""
        if self.model is None:
            raise RuntimeError("predict needs a model (rtla view --model DIR)")
        task = self.task(goal)
        started = time.perf_counter()
        theta = self.model.predict(task.goal[None], self.start[None])[0]
        return self.plan(task, theta, "model", time.perf_counter() - started)

    def learn(self, goal: Any, on_update: LearnCallback | None = None) -> Plan:
        """PI^BB from scratch to ``goal``; ``on_update`` sees the mean after each update."""
        task = self.task(goal)
        settings = self.pibb
        optimiser = PIBB(np.zeros(task.theta_shape), settings=settings, seed=self.seed)
        elapsed = 0.0  # the learning's time, not the showing of it
        for update in range(settings.updates):
            started = time.perf_counter()
            samples = optimiser.ask()
            optimiser.tell(task.cost(samples))
            elapsed += time.perf_counter() - started
            if on_update is not None:
                on_update(update + 1, self.plan(task, optimiser.mean, "pibb", 0.0, update + 1))
        return self.plan(task, optimiser.mean, "pibb", elapsed, settings.updates)

    def refine(self, plan: Plan, updates: int = 20) -> Plan:
        """``updates`` PI^BB updates (over the final posture) from ``plan``."""
        from rtla.rtm import refine

        task = self.task(plan.goal, start=plan.start)
        started = time.perf_counter()
        result = refine(plan.theta[None], task.as_batch(), updates, seed=self.seed)
        theta = np.asarray(result.theta)[0]
        return self.plan(task, theta, "refined", time.perf_counter() - started, updates)

    def simulate(self, plan: Plan) -> Plan:
        """The plan's policy executed by the servo-driven arm in MuJoCo."""
        from rtla.rollout.mujoco import MujocoRollout

        rollout = MujocoRollout.for_arm(self.arm, self.settings.basis())
        task = self.task(plan.goal, rollout=rollout, start=plan.start)
        started = time.perf_counter()
        simulated = self.plan(task, plan.theta, "mujoco", 0.0, plan.updates)
        return replace(simulated, compute_s=time.perf_counter() - started)

    def execution(self, plan: Plan, control_rate_hz: float = DEFAULT_CONTROL_RATE_HZ) -> Execution:
        """The plan at its learnt duration, resampled at the control rate, limits judged."""
        executable = executable_reach(
            self.arm, self.settings, plan.start, plan.theta, control_rate_hz=control_rate_hz
        )
        held = executable.limits
        brief = [
            f"{v.kind} of joint {v.joint} ({abs(v.value):.3g} > {abs(v.limit):.3g})"
            for v in held.violations[:3]
        ]
        return Execution(executable.duration_s, held.holds, brief)

    def export(
        self, plan: Plan, out: str | Path, control_rate_hz: float = DEFAULT_CONTROL_RATE_HZ
    ) -> list[Path]:
        """Write the plan as rtla's trajectory files into ``out``: ``trajectory.csv`` (the
        policy grid), ``trajectory_<HZ>hz.csv`` and ``.json`` and ``joint_trajectory.yaml``
        (the control rate, as ``rtla reach --out --control-rate``)."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        executable = executable_reach(
            self.arm, self.settings, plan.start, plan.theta, control_rate_hz=control_rate_hz
        )
        label = f"{control_rate_hz:g}"  # the file names of rtla reach --control-rate
        trajectory = executable.trajectory
        written = []
        if plan.table is not None:
            header, rows = plan.table
            lines = [",".join(header)] + [",".join(repr(float(v)) for v in row) for row in rows]
            written.append(out / "trajectory.csv")
            written[-1].write_text("\n".join(lines) + "\n")
        written.append(out / f"trajectory_{label}hz.csv")
        written[-1].write_text(to_csv_text(trajectory))
        document = to_json_document(
            trajectory,
            control_rate_hz=control_rate_hz,
            duration_s=executable.duration_s,
            arm=self.arm.spec,
            goal=plan.goal.tolist(),
        )
        written.append(out / f"trajectory_{label}hz.json")
        written[-1].write_text(json.dumps(document) + "\n")
        written.append(out / "joint_trajectory.yaml")
        written[-1].write_text(to_ros_yaml(trajectory))
        return written


__all__ = ["COST_TERMS", "Execution", "LearnCallback", "Plan", "ReachSession"]
