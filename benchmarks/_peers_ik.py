"""bench_peers part (b): whole-workspace reaching on spatial arms, rtla against IK solvers.

Goals: the forward kinematics of configurations uniform within the joint limits (held
out: another seed than any training), positions only. Every method starts from the
robot's default start. The IK solvers are used as they are meant to be: the solver's
own position-only mode from the same start, its joint limits on, one goal per call
(none of them takes a batch); ruckig then plans the time-optimal jerk-limited motion
to its solution under the robot's velocity/acceleration/jerk limits. All of them load
the same URDF as rtla (visual/collision elements stripped for the parsers that would
look for mesh packages), and their forward kinematics is checked against rtla's.
"""

from __future__ import annotations

import re
import time
import warnings
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

import rtla
from _peers_cache import CACHE, cached_rtm
from rtla.arms.robots import ROBOT_PRESETS, robot_urdf
from rtla.rtm import refine

ROBOTS = ("panda", "ur5", "iiwa")
TOLERANCES_M = (0.005, 0.001)
#: Training steps of a robot's model where they differ from the run's (the UR5's elbow
#: limit makes its branches the hardest: 12,000 steps, as in bench_limits).
RTM_STEPS = {"ur5": 12000}
#: Batched timings: the fastest of this many calls of the model on all goals, and of
#: this many passes of roboticstoolbox's ik_LM over all goals (a shared machine).
BATCHED_PASSES = 5
IK_PASSES = {"roboticstoolbox ik_LM (C++)": 3}


def stripped_urdf(name: str) -> Path:
    """The robot's URDF without visual/collision elements (no mesh packages needed)."""
    path = CACHE / f"{name}-kinematic.urdf"
    if not path.exists():
        CACHE.mkdir(parents=True, exist_ok=True)
        text = Path(robot_urdf(name)).read_text()
        path.write_text(re.sub(r"<(visual|collision)\b.*?</\1>", "", text, flags=re.S))
    return path


def ruckig_duration(arm: rtla.Arm, start: np.ndarray, final: np.ndarray) -> float:
    """Time-optimal rest-to-rest duration under the robot's kinetic limits (s)."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    n = arm.n_joints
    p = InputParameter(n)
    p.current_position, p.target_position = list(map(float, start)), list(map(float, final))
    p.current_velocity = p.current_acceleration = [0.0] * n
    p.target_velocity = p.target_acceleration = [0.0] * n
    p.max_velocity = list(map(float, arm.limits.velocity))
    p.max_acceleration = list(map(float, arm.limits.acceleration))
    p.max_jerk = list(map(float, arm.limits.jerk))
    trajectory = Trajectory(n)
    result = Ruckig(n).calculate(p, trajectory)
    return float(trajectory.duration) if result in (Result.Working, Result.Finished) else np.nan


# ------------------------------------------------------------------ IK solvers
def rtb_solver(name: str, arm: rtla.Arm) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """roboticstoolbox-python's C++ Levenberg-Marquardt ``ik_LM`` (position mask)."""
    import roboticstoolbox as rtb

    preset = ROBOT_PRESETS[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = rtb.Robot.URDF(str(stripped_urdf(name)))
    ets = robot.ets(start=preset.base_link, end=preset.tip_link)
    mask = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    target = np.eye(4)

    def solve(goal: np.ndarray, start: np.ndarray) -> np.ndarray:
        target[:3, 3] = goal
        solution = ets.ik_LM(
            target, q0=start, ilimit=30, slimit=100, tol=1e-12, mask=mask, joint_limits=True
        )
        return np.asarray(solution.q, dtype=float)

    return solve


def _pinocchio_model(name: str, arm: rtla.Arm):
    """The arm's joints as a reduced pinocchio model (others locked at neutral), the
    tip frame, and the base frame's pose (goals are given in the base frame)."""
    import pinocchio as pin

    preset = ROBOT_PRESETS[name]
    full = pin.buildModelFromUrdf(str(robot_urdf(name)))
    keep = {full.getJointId(j) for j in arm.joint_names}
    lock = [j for j in range(1, full.njoints) if j not in keep]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    data = model.createData()
    order = [model.joints[model.getJointId(j)].idx_q for j in arm.joint_names]
    tip, base = model.getFrameId(preset.tip_link), model.getFrameId(preset.base_link)
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    return model, data, order, tip, data.oMf[base].copy()


def pinocchio_clik(name: str, arm: rtla.Arm) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Closed-loop IK in pinocchio's API (its documented damped-least-squares CLIK),
    position rows of the frame Jacobian, configurations clipped to the limits."""
    import pinocchio as pin

    model, data, order, tip, base = _pinocchio_model(name, arm)
    low, high = arm.joint_limits[:, 0], arm.joint_limits[:, 1]

    def solve(goal: np.ndarray, start: np.ndarray) -> np.ndarray:
        world_goal = base.act(goal)
        q = pin.neutral(model)
        q[order] = start
        for _ in range(1000):
            pin.framesForwardKinematics(model, data, q)
            error = data.oMf[tip].translation - world_goal
            if error @ error < 1e-12:
                break
            jacobian = pin.computeFrameJacobian(model, data, q, tip, pin.LOCAL_WORLD_ALIGNED)[:3]
            step = -jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + 1e-6 * np.eye(3), error)
            q = pin.integrate(model, q, step)
            q[order] = np.clip(q[order], low, high)
        return q[order]

    return solve


def pink_solver(name: str, arm: rtla.Arm) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """pin-pink: a FrameTask on the tip position (no orientation cost), the QP of
    differential IK with pink's configuration limits, DAQP, integrated to convergence."""
    import pink
    import pinocchio as pin
    from pink.tasks import FrameTask

    model, data, order, tip, base = _pinocchio_model(name, arm)
    frame = model.frames[tip].name
    task = FrameTask(frame, position_cost=1.0, orientation_cost=0.0)

    def solve(goal: np.ndarray, start: np.ndarray) -> np.ndarray:
        q = pin.neutral(model)
        q[order] = start
        configuration = pink.Configuration(model, data, q)
        target = configuration.get_transform_frame_to_world(frame).copy()
        target.translation = base.act(goal)
        task.set_target(target)
        dt = 0.1
        for _ in range(300):
            error = (
                configuration.get_transform_frame_to_world(frame).translation - target.translation
            )
            if error @ error < 1e-12:
                break
            velocity = pink.solve_ik(configuration, [task], dt, solver="daqp", damping=1e-8)
            configuration.integrate_inplace(velocity, dt)
        return configuration.q[order]

    return solve


def ikpy_solver(name: str, arm: rtla.Arm) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """ikpy's ``inverse_kinematics`` (scipy least squares, bounds = joint limits)."""
    from ikpy.chain import Chain

    preset = ROBOT_PRESETS[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chain = Chain.from_urdf_file(str(stripped_urdf(name)), base_elements=[preset.base_link])
        # ikpy's chain ends at the last joint it follows; keep the arm's revolute joints only
        names = [link.name for link in chain.links]
        active = [n in arm.joint_names for n in names]
        chain = Chain.from_urdf_file(
            str(stripped_urdf(name)), base_elements=[preset.base_link], active_links_mask=active
        )
    index = [names.index(j) for j in arm.joint_names]

    def solve(goal: np.ndarray, start: np.ndarray) -> np.ndarray:
        initial = np.zeros(len(chain.links))
        initial[index] = start
        return chain.inverse_kinematics(goal, initial_position=initial)[index]

    def forward(q: np.ndarray) -> np.ndarray:
        full = np.zeros(len(chain.links))
        full[index] = q
        return chain.forward_kinematics(full)[:3, 3]

    solve.forward = forward  # type: ignore[attr-defined]
    return solve


SOLVERS = {
    "roboticstoolbox ik_LM (C++)": rtb_solver,
    "pinocchio CLIK": pinocchio_clik,
    "pin-pink (DAQP)": pink_solver,
    "ikpy": ikpy_solver,
}


# ----------------------------------------------------------------- measuring
def _within(distance: np.ndarray) -> dict:
    return {f"within_{1000 * t:g}mm": float(np.mean(distance < t)) for t in TOLERANCES_M}


def run_ik(
    name: str, arm: rtla.Arm, maker, goals: np.ndarray, start: np.ndarray, loops: int = 1
) -> dict:
    """One solver on every goal, one call per goal; the batched figure is the fastest of
    ``loops`` passes over all goals (the solutions and single-goal times: the first)."""
    solve = maker(name, arm)
    solve(goals[0], start)  # warm-up
    times, finals = [], []
    began = time.perf_counter()
    for goal in goals:
        t0 = time.perf_counter()
        finals.append(solve(goal, start))
        times.append(time.perf_counter() - t0)
    total = time.perf_counter() - began
    for _ in range(loops - 1):
        began = time.perf_counter()
        for goal in goals:
            solve(goal, start)
        total = min(total, time.perf_counter() - began)
    finals = np.array(finals)
    distance = np.linalg.norm(arm.forward(finals) - goals, axis=-1)
    inside = np.all(
        (finals >= arm.joint_limits[:, 0] - 1e-9) & (finals <= arm.joint_limits[:, 1] + 1e-9),
        axis=-1,
    )
    t0 = time.perf_counter()
    durations = np.array([ruckig_duration(arm, start, f) for f in finals])
    ruckig_s = (time.perf_counter() - t0) / len(goals)
    row = {
        "goals": len(goals),
        **_within(distance),
        "median_distance_m": float(np.median(distance)),
        "within_joint_limits": float(np.mean(inside)),
        "time_per_goal_single_s": float(np.median(times)),
        "goals_per_s_batched": len(goals) / total,
        "batched_passes": loops,
        "ruckig_time_per_goal_s": ruckig_s,
        "goals_per_s_with_ruckig": len(goals) / (total + ruckig_s * len(goals)),
        "median_joint_distance_rad": float(np.median(np.linalg.norm(finals - start, axis=-1))),
        "median_ruckig_duration_s": float(np.nanmedian(durations)),
    }
    forward = getattr(solve, "forward", None)
    if forward is not None:  # the solver's own kinematics against rtla's
        row["fk_difference_m"] = float(
            max(np.linalg.norm(forward(q) - arm.forward(q)) for q in finals[:20])
        )
    return row


def _path_length(task: rtla.ReachTask, thetas: np.ndarray) -> np.ndarray:
    q = task.rollout.trajectory(thetas, task.start).q  # (G, M + 1, N)
    return np.linalg.norm(np.diff(q, axis=-2), axis=-1).sum(axis=-1)


def _timed_predict(model, goals: np.ndarray, starts: np.ndarray, start: np.ndarray):
    """Thetas, the median single-goal time (200 calls) and the fastest of
    :data:`BATCHED_PASSES` batched calls (s)."""
    model.predict(goals[:10], starts[:10])
    singles = []
    for i in range(200):
        t0 = time.perf_counter()
        model.predict(goals[i % len(goals)], start)
        singles.append(time.perf_counter() - t0)
    batched = np.inf
    for _ in range(BATCHED_PASSES):
        t0 = time.perf_counter()
        thetas = model.predict(goals, starts)
        batched = min(batched, time.perf_counter() - t0)
    return thetas, float(np.median(singles)), batched


def run_rtm(name: str, arm: rtla.Arm, goals: np.ndarray, start: np.ndarray, steps: int) -> dict:
    steps = RTM_STEPS.get(name, steps)
    model, training_s, cached = cached_rtm(name, steps)
    starts = np.broadcast_to(start, goals.shape[:-1] + start.shape)
    task = model.task(goals, starts, allow_unreachable=True)
    aim = model.training.aim_corrections
    model.training = replace(model.training, aim_corrections=0)  # the network's own answer
    raw, raw_single, raw_batched = _timed_predict(model, goals, starts, start)
    raw_distance = np.asarray(task.distance(raw))
    model.training = replace(model.training, aim_corrections=aim)
    thetas, single, batched = _timed_predict(model, goals, starts, start)
    one_shot = np.asarray(task.distance(thetas))
    t0 = time.perf_counter()
    refined = refine(thetas, task, 10, seed=2)
    refine_s = time.perf_counter() - t0
    refined_theta = np.asarray(refined.theta)
    finals = np.asarray(task.final_configuration(refined_theta))
    finals_one = np.asarray(task.final_configuration(thetas))
    durations = np.array([ruckig_duration(arm, start, f) for f in finals_one[:200]])
    return {
        "steps": steps,
        "training_time_s": training_s,
        "from_cache": cached,
        "goals": len(goals),
        "aim_corrections": aim,
        "batched_passes": BATCHED_PASSES,
        "one_shot_without_aim": {
            **_within(raw_distance),
            "median_distance_m": float(np.median(raw_distance)),
            "time_per_goal_single_s": raw_single,
            "goals_per_s_batched": len(goals) / raw_batched,
        },
        "one_shot": {
            **_within(one_shot),
            "median_distance_m": float(np.median(one_shot)),
            "time_per_goal_single_s": single,
            "goals_per_s_batched": len(goals) / batched,
            "median_joint_distance_rad": float(
                np.median(np.linalg.norm(finals_one - start, axis=-1))
            ),
            "median_path_length_rad": float(np.median(_path_length(task, thetas))),
            "median_ruckig_duration_to_its_posture_s": float(np.nanmedian(durations)),
        },
        "refined_10_updates": {
            **_within(np.asarray(refined.final_distance)),
            "median_distance_m": float(np.median(refined.final_distance)),
            "goals_per_s_batched": len(goals) / (batched + refine_s),
            "median_joint_distance_rad": float(np.median(np.linalg.norm(finals - start, axis=-1))),
            "median_path_length_rad": float(np.median(_path_length(task, refined_theta))),
        },
        "reach_duration_s": task.settings.duration,
    }


def spatial(n_goals: int, ik_goals: int, steps: int, log: Callable[[str], None]) -> dict:
    """Part (b) for every robot: the RTM and each IK solver (or its error)."""
    report: dict = {}
    for name in ROBOTS:
        arm = rtla.arm_from_spec(name)
        rng = np.random.default_rng(2026)  # held out: the RTM trains on its own seed
        goals = arm.forward(rng.uniform(*arm.sampling_range().T, (n_goals, arm.n_joints)))
        start = arm.default_start()
        row: dict = {"n_joints": arm.n_joints, "rtm": run_rtm(name, arm, goals, start, steps)}
        log(f"(b) {name}: rtm done")
        for label, maker in SOLVERS.items():
            # the slow Python solvers on the first goals only (ikpy: a third of pink's)
            count = {"pin-pink (DAQP)": ik_goals, "ikpy": max(ik_goals // 3, 1)}.get(label, n_goals)
            count = min(count, n_goals)
            try:
                loops = IK_PASSES.get(label, 1)
                row[label] = run_ik(name, arm, maker, goals[:count], start, loops)
            except Exception as error:  # a peer that cannot run is recorded, not fatal
                row[label] = {"error": f"{type(error).__name__}: {error}"[:300]}
            log(f"(b) {name}: {label} done")
        report[name] = row
    return report
