"""bench_peers part (e): PI^BB from scratch on spatial arms (issue 11 item 5).

The held-out goals of part (b) (the forward kinematics of configurations uniform within
the joint limits, seed 2026), every goal solved by :func:`rtla.solve` from theta = 0 in
one batch with rtla's defaults (100 updates, K = 20; on a task that charges position
limits the default is 9 restarts in the same batch, :mod:`rtla.restarts`, which collapse
onto each goal's best candidate halfway), with 4 restarts (collapsing, and running apart
to the end as the defaults did before; collapsing at 0.3 or 0.7 of the budget; K = 30),
and with a PI^BB option that lets the exploration floor decay for precision
(``final_min_eigenvalue``), to show what limits the tail.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import numpy as np

import rtla
from rtla.pibb import PIBBSettings

#: The runs of each robot: a label and the PI^BB settings (None: rtla's defaults).
VARIANTS: dict[str, dict] = {
    "rtla.solve, defaults": {},
    "rtla.solve, restarts = 4": {"restarts": 4},
    "rtla.solve, restarts = 4, restart_collapse = None": {"restarts": 4, "restart_collapse": None},
    "rtla.solve, restarts = 4, restart_collapse = 0.3": {"restarts": 4, "restart_collapse": 0.3},
    "rtla.solve, restarts = 4, restart_collapse = 0.7": {"restarts": 4, "restart_collapse": 0.7},
    "rtla.solve, restarts = 4, K = 30": {"restarts": 4, "rollouts": 30},
    "rtla.solve, final_min_eigenvalue = 1e-3": {"final_min_eigenvalue": 1e-3},
}


def held_out_goals(arm: rtla.Arm, n_goals: int) -> np.ndarray:
    """Part (b)'s held-out goals (the same draws)."""
    rng = np.random.default_rng(2026)
    return arm.forward(rng.uniform(*arm.sampling_range().T, (n_goals, arm.n_joints)))


def from_scratch(
    robots: tuple[str, ...], n_goals: int, log: Callable[[str], None], variants=None
) -> dict:
    """Every robot's goals solved from scratch, per variant: success and timing."""
    report: dict = {}
    for name in robots:
        arm = rtla.arm_from_spec(name)
        goals = held_out_goals(arm, n_goals)
        task = rtla.ReachTask(
            arm, goals, np.broadcast_to(arm.default_start(), (n_goals, arm.n_joints))
        )
        rows: dict = {"goals": n_goals, "radius_m": float(task.radius)}
        for label, overrides in (variants or VARIANTS).items():
            settings = PIBBSettings(**overrides)
            began = time.perf_counter()
            result = rtla.solve(task, seed=1, settings=settings)
            seconds = time.perf_counter() - began
            distance = np.asarray(result.final_distance)
            restarts = settings.restarts_for(
                position_limits=task.limits is not None, from_scratch=True
            )
            rows[label] = {
                "settings": settings.to_dict(),
                "restarts": restarts,
                "updates": settings.updates,
                "within_rc": float(np.mean(distance < task.radius)),
                "within_5mm": float(np.mean(distance < 0.005)),
                "within_1mm": float(np.mean(distance < 0.001)),
                "median_distance_m": float(np.median(distance)),
                "p99_distance_m": float(np.percentile(distance, 99)),
                "rollouts_per_goal": (restarts + 1) * (settings.updates * settings.rollouts + 1),
                "time_per_goal_s": seconds / n_goals,
                "load_average": os.getloadavg()[0],
            }
            log(f"(e) {name}: {label} done")
        report[name] = rows
    return report
