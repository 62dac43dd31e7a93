"""bench_peers part (a): single-reach optimisers on rtla's own cost.

Every optimiser minimises the same function, :meth:`rtla.ReachTask.cost` of one goal
(the closed form of eq. 1-3 plus the joint-limit term on the Panda), from theta = 0,
with a budget of 2,000 roll-outs (PI^BB's 100 updates of K = 20). For each goal it
records the roll-outs (cost evaluations) and the wall time until the optimiser's
current solution (PI^BB and CMA-ES: the distribution mean; L-BFGS-B and Nelder-Mead:
the current iterate) is within R_c, and the final cost and distance after the whole
budget. Checking the current solution of CMA-ES and the scipy methods costs one extra
roll-out per iteration that is NOT counted (it favours them slightly).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

import rtla
from rtla.sampling import sample_goals

UPDATES, ROLLOUTS = 100, 20
BUDGET = UPDATES * ROLLOUTS
SIGMAS = (0.3, 1.0, 3.0, 10.0)
ARMS = {
    "planar 3-DOF": "planar:0.5,0.3,0.2",
    "planar 6-DOF (human)": "human",
    "planar 20-DOF": "planar:" + ",".join(["0.05"] * 20),
    "planar 50-DOF": "planar:" + ",".join(["0.02"] * 50),
    "panda (7-DOF)": "panda",
}


def goals_for(arm: rtla.Arm, count: int, seed: int) -> np.ndarray:
    """Area-uniform reachable goals (planar) or the forward kinematics of configurations
    uniform within the joint limits (robots)."""
    rng = np.random.default_rng(seed)
    if arm.dim == 2:
        return sample_goals(arm, count, rng)
    return arm.forward(rng.uniform(*arm.sampling_range().T, (count, arm.n_joints)))


def make_task(arm: rtla.Arm, goal: np.ndarray) -> rtla.ReachTask:
    return rtla.ReachTask(arm, goal, allow_unreachable=arm.dim == 3).prepare()


class Tracker:
    """Counts roll-outs and notes the first time the tracked solution is within R_c."""

    def __init__(self, task: rtla.ReachTask) -> None:
        self.task, self.rollouts = task, 0
        self.started = time.perf_counter()
        self.hit_rollouts: float = np.nan
        self.hit_time: float = np.nan

    def cost(self, thetas: np.ndarray) -> np.ndarray:
        self.rollouts += int(np.prod(thetas.shape[:-2]))
        return self.task.cost(thetas)

    def check(self, theta: np.ndarray) -> None:
        if np.isnan(self.hit_rollouts) and self.task.distance(theta) < self.task.radius:
            self.hit_rollouts = self.rollouts
            self.hit_time = time.perf_counter() - self.started

    def row(self, theta: np.ndarray) -> dict:
        outcome = self.task.evaluate(theta)
        return {
            "rollouts_to_rc": self.hit_rollouts,
            "time_to_rc_s": self.hit_time,
            "success": bool(np.isfinite(self.hit_rollouts)),
            "final_cost": float(outcome["cost"]),
            "final_distance_m": float(outcome["distance"]),
            "wall_time_s": time.perf_counter() - self.started,
            "rollouts": self.rollouts,
        }


def run_rtla(task: rtla.ReachTask, seed: int, preset: str = "default") -> dict:
    """rtla.solve with the settings of ``preset`` (the whole budget of 2,000 roll-outs,
    no early stop), timed per update via its progress hook."""
    stamps: list[float] = []
    settings = rtla.PIBBSettings.preset(preset)
    started = time.perf_counter()
    result = rtla.solve(
        task,
        seed=seed,
        settings=settings,
        progress=lambda u, n: stamps.append(time.perf_counter()),
    )
    wall = time.perf_counter() - started
    within = np.flatnonzero(result.history["distance_m"] < task.radius)
    hit = int(within[0]) if within.size else None
    stamps.append(time.perf_counter())
    return {
        "rollouts_to_rc": float(result.history["rollouts"][hit]) if hit is not None else np.nan,
        "time_to_rc_s": stamps[hit] - started if hit is not None else np.nan,
        "success": hit is not None,
        "final_cost": float(result.cost),
        "final_distance_m": float(result.final_distance),
        "wall_time_s": wall,
        "rollouts": int(result.history["rollouts"][-1]),
    }


def minimal_pibb(task: rtla.ReachTask, seed: int, updates: int = UPDATES) -> np.ndarray:
    """The overhead yardstick: PI^BB with rtla's default settings (K = 20, h = 30,
    diagonal covariance 2 I per joint, eigenvalues in [max(0.05, 0.05 max), 10], the
    mean as the first roll-out) in a dozen numpy lines, on ``task.cost``."""
    b, n = task.theta_shape
    rng = np.random.default_rng(seed)
    mean, variance = np.zeros((n, b)), np.full((n, b), 2.0)
    for _ in range(updates):
        offsets = rng.standard_normal((ROLLOUTS, n, b)) * np.sqrt(variance)
        offsets[0] = 0.0
        costs = task.cost((mean + offsets).swapaxes(-1, -2))
        span = costs.max() - costs.min()
        weights = np.exp(-30.0 * (costs - costs.min()) / (span if span > 0 else 1.0))
        weights /= weights.sum()
        mean = mean + np.tensordot(weights, offsets, 1)
        variance = np.tensordot(weights, offsets**2, 1)
        top = np.minimum(variance.max(axis=1, keepdims=True), 10.0)
        variance = np.clip(variance, np.maximum(0.05, 0.05 * top), 10.0)
    return mean.T


def minimal_pibb_inline(task: rtla.ReachTask, seed: int) -> np.ndarray:
    """The yardstick with its own closed-form cost of a planar arm from zeros (no rtla
    call in the loop): the matrix of the (prepared) task's closed form is read, then
    everything is inline. Like ``rtla.solve(task)`` it is given the prepared task, so
    neither timing includes building the task's matrices."""
    b, n = task.theta_shape
    matrix = task.closed_form.matrix_joint_major  # theta as (N, B) -> [q(T) - q0, accel.]
    goal, lengths = task.goal, task.arm.link_lengths
    reach_w, comfort_w = task.weights.reach_weight, task.weights.comfort_weight
    rng = np.random.default_rng(seed)
    mean, variance = np.zeros(n * b), np.full(n * b, 2.0)
    for _ in range(UPDATES):
        offsets = rng.standard_normal((ROLLOUTS, n * b)) * np.sqrt(variance)
        offsets[0] = 0.0
        rows = (mean + offsets) @ matrix
        q = rows[:, :n]
        absolute = np.cumsum(q, axis=1)
        position = np.stack([np.cos(absolute) @ lengths, np.sin(absolute) @ lengths], axis=1)
        costs = (
            reach_w * np.square(position - goal).sum(axis=1)
            + comfort_w * np.abs(q).max(axis=1)
            + np.square(rows[:, n:]).sum(axis=1)
        )
        span = costs.max() - costs.min()
        weights = np.exp(-30.0 * (costs - costs.min()) / (span if span > 0 else 1.0))
        weights /= weights.sum()
        mean = mean + weights @ offsets
        variance = (weights @ offsets**2).reshape(n, b)
        top = np.minimum(variance.max(axis=1, keepdims=True), 10.0)
        variance = np.clip(variance, np.maximum(0.05, 0.05 * top), 10.0).reshape(-1)
    return mean.reshape(n, b).T


def run_minimal(task: rtla.ReachTask, seed: int) -> dict:
    """The yardstick with the same bookkeeping as the others (mean checked each update)."""
    tracker = Tracker(task)
    b, n = task.theta_shape
    rng = np.random.default_rng(seed)
    mean, variance = np.zeros((n, b)), np.full((n, b), 2.0)
    for _ in range(UPDATES):
        offsets = rng.standard_normal((ROLLOUTS, n, b)) * np.sqrt(variance)
        offsets[0] = 0.0
        outcome = task.evaluate((mean + offsets).swapaxes(-1, -2))
        tracker.rollouts += ROLLOUTS
        if np.isnan(tracker.hit_rollouts) and outcome["distance"][0] < task.radius:
            tracker.hit_rollouts = tracker.rollouts - ROLLOUTS + 1
            tracker.hit_time = time.perf_counter() - tracker.started
        costs = outcome["cost"]
        span = costs.max() - costs.min()
        weights = np.exp(-30.0 * (costs - costs.min()) / (span if span > 0 else 1.0))
        weights /= weights.sum()
        mean = mean + np.tensordot(weights, offsets, 1)
        variance = np.tensordot(weights, offsets**2, 1)
        top = np.minimum(variance.max(axis=1, keepdims=True), 10.0)
        variance = np.clip(variance, np.maximum(0.05, 0.05 * top), 10.0)
    return tracker.row(mean.T)


def run_cma(task: rtla.ReachTask, seed: int, sigma0: float, restarts: bool) -> dict:
    """pycma from theta = 0, its default population, the population evaluated in one
    vectorised call; with ``restarts`` IPOP restarts (population doubled) until the
    budget is used."""
    import cma

    tracker = Tracker(task)
    shape = task.theta_shape
    popsize, best_theta, best_cost = None, np.zeros(shape), np.inf
    run = 0
    while tracker.rollouts < BUDGET:
        options = {
            "seed": seed * 100 + run + 1,
            "verbose": -9,
            "maxfevals": BUDGET - tracker.rollouts,
        }
        if popsize:
            options["popsize"] = popsize
        es = cma.CMAEvolutionStrategy(np.zeros(int(np.prod(shape))), sigma0, options)
        while not es.stop() and tracker.rollouts < BUDGET:
            x = es.ask()
            es.tell(x, tracker.cost(np.asarray(x).reshape(-1, *shape)).tolist())
            tracker.check(es.mean.reshape(shape))
        mean = es.mean.reshape(shape)
        cost = float(task.cost(mean))
        if cost < best_cost:
            best_theta, best_cost = mean, cost
        if not restarts:
            break
        popsize, run = 2 * es.popsize, run + 1
    return tracker.row(best_theta)


def closed_form_value_and_gradient(task: rtla.ReachTask) -> Callable:
    """``theta (BN,) -> (cost, gradient)`` of the closed form (B, N row-major), written
    here from the cost's matrices: reach through the arm's Jacobian, the comfort
    subgradient of the largest angle, the quadratic acceleration term and the position
    limit term through the time step where each joint is furthest out."""
    cf, arm = task.closed_form, task.arm
    n, b = task.n_joints, task.n_basis
    matrix = cf.matrix
    displacement, acceleration = matrix[:, :n], matrix[:, n : n + b * n]
    start, goal, w = task.start, task.goal, task.weights
    positions = cf.position_matrix  # (BN, M N) or None
    limits = task.limits

    def value_and_gradient(x: np.ndarray) -> tuple[float, np.ndarray]:
        q = start + x @ displacement
        accel = x @ acceleration
        p, jacobian = arm.forward_and_jacobian(q)
        error = p - goal
        largest = int(np.argmax(np.abs(q)))
        cost = w.reach_weight * error @ error + w.comfort_weight * abs(q[largest]) + accel @ accel
        grad_q = 2.0 * w.reach_weight * (jacobian.T @ error)
        grad_q[largest] += w.comfort_weight * np.sign(q[largest])
        grad = displacement @ grad_q + 2.0 * (acceleration @ accel)
        if positions is not None and limits is not None:
            path = (x @ positions).reshape(-1, n) + start  # (M, N)
            upper, lower = path.max(axis=0) - limits[:, 1], limits[:, 0] - path.min(axis=0)
            excess = np.maximum(np.maximum(upper, lower), 0.0)
            cost += w.limit_weight * excess @ excess
            for joint in np.flatnonzero(excess > 0):
                if upper[joint] >= lower[joint]:
                    step, sign = int(np.argmax(path[:, joint])), 1.0
                else:
                    step, sign = int(np.argmin(path[:, joint])), -1.0
                column = positions[:, step * n + joint]
                grad += 2.0 * w.limit_weight * excess[joint] * sign * column
        return float(cost), grad

    return value_and_gradient


def gradient_check(task: rtla.ReachTask, seed: int = 0) -> dict:
    """The analytic gradient and value against task.cost and central differences."""
    f = closed_form_value_and_gradient(task)
    x = np.random.default_rng(seed).normal(0.0, 0.3, task.n_basis * task.n_joints)
    value, grad = f(x)
    step = 1e-6
    numeric = np.array(
        [(f(x + step * e)[0] - f(x - step * e)[0]) / (2 * step) for e in np.eye(x.size)]
    )
    return {
        "value_relative_difference": abs(value - float(task.cost(x.reshape(task.theta_shape))))
        / abs(value),
        "gradient_relative_difference": float(
            np.linalg.norm(grad - numeric) / np.linalg.norm(numeric)
        ),
    }


def run_scipy(task: rtla.ReachTask, method: str) -> dict:
    from scipy.optimize import minimize

    tracker = Tracker(task)
    shape = task.theta_shape
    if method == "L-BFGS-B":
        f = closed_form_value_and_gradient(task)

        def objective(x: np.ndarray) -> tuple[float, np.ndarray]:
            tracker.rollouts += 1
            return f(x)

        options = {"maxfun": BUDGET, "maxiter": BUDGET}
        jac = True
    else:

        def objective(x: np.ndarray) -> float:  # type: ignore[misc]
            return float(tracker.cost(x.reshape(shape)))

        options = {"maxfev": BUDGET, "xatol": 1e-10, "fatol": 1e-12}
        jac = False
    result = minimize(
        objective,
        np.zeros(int(np.prod(shape))),
        jac=jac,
        method=method,
        options=options,
        callback=lambda xk: tracker.check(np.reshape(xk, shape)),
    )
    return tracker.row(result.x.reshape(shape))


def batched_rtla(arm: rtla.Arm, goals: np.ndarray, seed: int, preset: str = "default") -> dict:
    """All goals of an arm in one rtla.solve with the settings of ``preset``, stopping
    each at R_c: time per goal."""
    task = rtla.ReachTask(arm, goals, allow_unreachable=arm.dim == 3)
    settings = rtla.PIBBSettings.preset(preset, stop_on_success=True)
    rtla.solve(rtla.ReachTask(arm, goals[:2], allow_unreachable=arm.dim == 3), seed=0, updates=2)
    started = time.perf_counter()
    result = rtla.solve(task, seed=seed, settings=settings)
    seconds = time.perf_counter() - started
    return {
        "goals": len(goals),
        "time_per_goal_s": seconds / len(goals),
        "success_rate": float(np.mean(result.success)),
        "median_rollouts": float(np.median(np.nanmax(result.history["rollouts"], axis=0))),
    }


def summarise(rows: list[dict]) -> dict:
    hits = np.array([r["rollouts_to_rc"] for r in rows], dtype=float)
    times = np.array([r["time_to_rc_s"] for r in rows], dtype=float)
    # a goal never within R_c counts as needing more than the budget (inf) in the median
    return {
        "goals": len(rows),
        "success_rate": float(np.mean(np.isfinite(hits))),
        "median_rollouts_to_rc": float(np.median(np.where(np.isfinite(hits), hits, np.inf))),
        "median_time_to_rc_s": float(np.median(np.where(np.isfinite(times), times, np.inf))),
        "median_final_cost": float(np.median([r["final_cost"] for r in rows])),
        "median_final_distance_m": float(np.median([r["final_distance_m"] for r in rows])),
        "median_wall_time_s": float(np.median([r["wall_time_s"] for r in rows])),
    }


RTLA_ROWS = {"rtla PI^BB (rtla.solve)": "default", "rtla PI^BB, preset fast": "fast"}


def optimisers(
    n_goals: int,
    arms: dict[str, str],
    log: Callable[[str], None],
    sweep_goals: int = 20,
    nelder_mead_goals: int = 10,
) -> dict:
    """Part (a) for every arm: per-optimiser summaries and the CMA-ES sigma0 sweep.

    rtla (default settings and the ``fast`` preset), the minimal PI^BB, L-BFGS-B and
    the best CMA-ES sigma0 run on all ``n_goals`` goals; the sigma0 sweep that picks
    the best (lowest median roll-outs to R_c) and IPOP restarts run on the first
    ``sweep_goals``, Nelder-Mead on the first ``nelder_mead_goals`` (each CMA-ES or
    Nelder-Mead run takes seconds here; their goal counts are in the report)."""
    report: dict = {}
    for label, spec in arms.items():
        arm = rtla.arm_from_spec(spec)
        goals = goals_for(arm, n_goals, seed=11)
        tasks = [make_task(arm, g) for g in goals]
        run_rtla(tasks[0], 0)  # warm-up
        methods: dict[str, tuple[Callable[[rtla.ReachTask, int], dict], int]] = {
            name: (lambda t, i, p=preset: run_rtla(t, i, p), n_goals)
            for name, preset in RTLA_ROWS.items()
        }
        methods["minimal PI^BB (yardstick)"] = (run_minimal, n_goals)
        for sigma in SIGMAS:
            methods[f"CMA-ES sigma0={sigma:g}"] = (
                lambda t, i, s=sigma: run_cma(t, i, s, restarts=False),
                min(sweep_goals, n_goals),
            )
        methods["L-BFGS-B (analytic gradient)"] = (lambda t, i: run_scipy(t, "L-BFGS-B"), n_goals)
        methods["Nelder-Mead"] = (
            lambda t, i: run_scipy(t, "Nelder-Mead"),
            min(nelder_mead_goals, n_goals),
        )
        rows: dict[str, list[dict]] = {name: [] for name in methods}
        for name, (method, count) in methods.items():
            for i, task in enumerate(tasks[:count]):
                try:
                    rows[name].append(method(task, i))
                except Exception as error:  # a peer that crashes is recorded, not fatal
                    rows[name].append({"error": repr(error)})
        sweep = {
            name: summarise(results)
            for name, results in rows.items()
            if name.startswith("CMA-ES") and all("error" not in r for r in results)
        }
        best = (
            min(
                sweep,
                key=lambda k: (sweep[k]["median_rollouts_to_rc"], sweep[k]["median_time_to_rc_s"]),
            )
            if sweep
            else None
        )
        if best is not None:  # the best sigma0 on every goal, the sweep's runs reused
            sigma = float(best.split("=")[1])
            rows[best] += [
                run_cma(t, i, sigma, restarts=False)
                for i, t in enumerate(tasks)
                if i >= len(rows[best])
            ]
            rows[f"CMA-ES IPOP restarts sigma0={sigma:g}"] = [
                run_cma(t, i, sigma, restarts=True)
                for i, t in enumerate(tasks[: min(sweep_goals, n_goals)])
            ]
        summary = {}
        for name, results in rows.items():
            good = [r for r in results if "error" not in r]
            summary[name] = summarise(good) if good else {"error": results[0]["error"]}
        report[label] = {
            "spec": spec,
            "n_joints": arm.n_joints,
            "convergence_radius_m": tasks[0].radius,
            "methods": summary,
            "best_cma_sigma0": best,
            "rtla_batched": batched_rtla(arm, goals, seed=1),
            "rtla_batched_fast": batched_rtla(arm, goals, seed=1, preset="fast"),
            "gradient_check": gradient_check(tasks[0]),
        }
        log(f"(a) {label}: done")
    return report
