"""Predicted reaches: a reach task model's thetas for goals, optionally refined, rolled out.

:func:`predict_reaches` is what ``rtla predict`` does, as a library call: predict the
thetas of every (start, goal) pair with a trained model, refine them with a few PI^BB
updates if asked, and roll them out on the kinematic model or a simulator.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from rtla.arms.base import Arm
from rtla.execute.batch import executable_reaches
from rtla.execute.dynamics import InverseDynamics
from rtla.execute.plan import DEFAULT_CONTROL_RATE_HZ, ExecutableReach
from rtla.rollout.base import Rollout, Trajectory
from rtla.rollout.closed_loop import ClosedLoopRun, closed_loop_reaches
from rtla.rollout.kinematic import ClosedFormRollout
from rtla.rtm.base import ReachTaskModel
from rtla.task import ReachTask


@dataclass
class Predictions:
    """Predicted (and possibly refined) reaches of G goals.

    Attributes
    ----------
    task : ReachTask
        The batch of G tasks the reaches were judged on.
    thetas : numpy.ndarray
        ``(G, B, N)`` policy parameters.
    outcome : dict of numpy.ndarray
        :meth:`rtla.ReachTask.evaluate` of ``thetas`` (``cost``, ``distance``, ...).
    query_time_s : float
        Time of the model's batched prediction (refinement excluded).
    refine_updates : int
        PI^BB updates run from each prediction.
    closed_loop : ClosedLoopRun or None
        The reaches executed in closed loop (``replan_every``), else None.
    """

    task: ReachTask
    thetas: np.ndarray
    outcome: dict[str, np.ndarray]
    query_time_s: float
    refine_updates: int
    closed_loop: ClosedLoopRun | None = None

    @property
    def success(self) -> np.ndarray:
        """``(G,)``: final distance within R_c."""
        return np.asarray(self.outcome["distance"]) < self.task.radius

    def per_goal(self) -> list[dict[str, Any]]:
        """One plain-data record per goal (the ``predictions`` of ``rtla predict --json``)."""
        outcome = self.outcome
        records = [
            {
                "goal": self.task.goal[i],
                "start": self.task.start[i],
                "theta": self.thetas[i],
                "final_q": outcome["final_configuration"][i],
                "final_position": outcome["final_position"][i],
                "final_distance_m": outcome["distance"][i],
                "success": bool(self.success[i]),
                "cost": outcome["cost"][i],
            }
            for i in range(len(self.thetas))
        ]
        if self.closed_loop is not None:
            final = self.closed_loop.final_configuration
            position = self.task.arm.forward(final)
            distance = np.linalg.norm(position - self.task.goal, axis=-1)
            for i, record in enumerate(records):
                record["closed_loop"] = {
                    "final_q": final[i],
                    "final_position": position[i],
                    "final_distance_m": distance[i],
                    "success": bool(distance[i] < self.task.radius),
                }
        return records

    def closed_loop_table(self, index: int) -> tuple[list[str], np.ndarray]:
        """Goal ``index``'s closed-loop execution: ``t``, simulated ``q1..qN``,
        ``qd1..qdN`` and the servo reference ``ref1..refN`` on the grid."""
        run = self.closed_loop
        if run is None:
            raise ValueError("these reaches were not executed in closed loop")
        n = run.q.shape[-1]
        header = ["t", *(f"{kind}{j + 1}" for kind in ("q", "qd", "ref") for j in range(n))]
        return header, np.column_stack([run.t, run.q[index], run.qd[index], run.reference[index]])

    def executables(
        self,
        *,
        duration: float | str | None = None,
        control_rate_hz: float = DEFAULT_CONTROL_RATE_HZ,
        dynamics: InverseDynamics | None = None,
        arm: Arm | None = None,
        self_collision: bool = False,
    ) -> list[ExecutableReach]:
        """Each predicted reach made executable (:func:`rtla.execute.executable_reach`):
        at the model's duration, a given one, or per goal the shortest safe one
        (``duration="auto"``), resampled at the control rate with its limits judged
        (those of ``arm``: the task's arm with other limits, e.g. ``--limits``).
        Computed for all goals at once (:func:`rtla.execute.batch.executable_reaches`),
        equal to the goal-at-a-time results bit for bit."""
        arm = self.task.arm if arm is None else arm
        starts = np.broadcast_to(self.task.start, (len(self.thetas), self.task.n_joints))
        return executable_reaches(
            arm,
            self.task.settings,
            starts,
            self.thetas,
            duration=duration,
            control_rate_hz=control_rate_hz,
            dynamics=dynamics,
            self_collision=self_collision,
        )

    def trajectory_table(self, index: int) -> tuple[list[str], np.ndarray]:
        """The roll-out of goal ``index`` as a table (the columns of ``trajectory.csv``).

        With the kinematic closed form, the roll-outs of every goal are computed once
        (the same numbers as goal by goal); a simulator rolls out goal ``index`` alone."""
        batch = self._closed_form_trajectories
        if batch is None:
            return self.task.subset(index).trajectory(self.thetas[index]).table()
        return Trajectory(batch.t, batch.q[index], batch.qd[index], batch.qdd[index]).table()

    @cached_property
    def _closed_form_trajectories(self) -> Trajectory | None:
        """Every goal's kinematic roll-out ``(G, M + 1, N)`` (None for a simulator)."""
        if not isinstance(self.task.rollout, ClosedFormRollout) or self.thetas.ndim != 3:
            return None
        starts = np.broadcast_to(self.task.start, (len(self.thetas), self.task.n_joints))
        return self.task.rollout.trajectory(self.thetas, starts)


def predict_reaches(
    model: ReachTaskModel,
    goals: np.ndarray,
    starts: np.ndarray | None = None,
    *,
    refine_updates: int = 0,
    refine_space: str = "posture",
    seed: int | None = 0,
    rollout: Rollout | None = None,
    allow_unreachable: bool = False,
    replan_every: float | None = None,
) -> Predictions:
    """Predict, optionally refine, and roll out the reaches of ``goals`` ``(G, p)``.

    Parameters
    ----------
    model
        A trained reach task model.
    goals, starts
        ``(G, p)`` goals and ``(G, N)`` starts (``None``: the arm's default start).
    refine_updates, refine_space, seed
        PI^BB updates from each prediction (0: one-shot), where they search
        (``"posture"`` or ``"theta"``, see :func:`rtla.rtm.refine`) and their seed.
    rollout
        The roll-out that executes the reaches (``None``: the kinematic closed form).
    allow_unreachable
        Accept goals outside the reachable set.
    replan_every
        With a MuJoCo ``rollout``: also execute the reaches in closed loop, re-planned
        every ``replan_every`` s from the simulated state
        (:func:`rtla.rollout.closed_loop.closed_loop_reaches`).
    """
    from rtla.rtm import refine

    goals = np.asarray(goals, dtype=float)
    if starts is None:
        starts = np.broadcast_to(model.arm.default_start(), (len(goals), model.n_joints))
    task = model.task(goals, starts, rollout=rollout, allow_unreachable=allow_unreachable)
    started = time.perf_counter()
    thetas = model.predict(goals, starts)
    query_time_s = time.perf_counter() - started
    if refine_updates > 0:
        thetas = refine(thetas, task, refine_updates, seed=seed, space=refine_space).theta
    closed = None
    if replan_every is not None:
        goals_, starts_ = np.atleast_2d(task.goal), np.atleast_2d(task.start)
        closed = closed_loop_reaches(model, rollout, goals_, starts_, replan_every, thetas)
    outcome = task.evaluate(thetas)
    return Predictions(task, thetas, outcome, query_time_s, refine_updates, closed)


__all__ = ["Predictions", "predict_reaches"]
