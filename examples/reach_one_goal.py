"""Learn one reach with the Python API: the 6-DOF "human" arm to the goal (0, 0.5) m.

Run from the checkout (after ``make demo`` or ``pip install -e .``)::

    .venv/bin/python examples/reach_one_goal.py [OUT_DIR]

It prints what was learnt and, if OUT_DIR is given, writes the figures there.
"""

from __future__ import annotations

import sys

import numpy as np

import rtla


def main(out_dir: str | None = None) -> rtla.SolveResult:
    arm = rtla.arm_from_spec("human")  # link lengths 0.42, 0.35, 0.11, 0.04, 0.04, 0.03 m
    task = rtla.ReachTask(arm, goal=(0.0, 0.5))  # start: stretched along +x, at rest
    result = rtla.solve(task, seed=0)  # PI^BB, K = 20 roll-outs per update, 100 updates

    print(f"arm {arm.spec}: {arm.n_joints} joints, reach {arm.reach:.2f} m")
    print(
        f"success: {result.success}, final distance {1000 * result.final_distance:.2f} mm "
        f"(R_c = {1000 * task.radius:.0f} mm)"
    )
    first = int(np.argmax(result.history["distance_m"] < task.radius))
    print(
        f"mean within R_c from update {first} ({int(result.history['rollouts'][first])} roll-outs)"
    )
    terms = task.evaluate(result.theta)
    print(
        "cost {:.4f} = reach {:.4f} + comfort {:.4f} + acceleration {:.6f}".format(
            *(float(terms[key]) for key in ("cost", "reach", "comfort", "acceleration"))
        )
    )
    print("final q (rad):", np.round(result.final_configuration, 3))

    # The policy is theta (B x N): q''(t) = theta^T g(t). Its roll-out on the time grid:
    trajectory = task.trajectory(result.theta)
    print(
        f"trajectory: {trajectory.t.size} samples, peak |q''| "
        f"{np.abs(trajectory.qdd).max():.1f} rad/s^2"
    )

    # Many candidate thetas are evaluated in one call (leading axes are batch axes).
    rng = np.random.default_rng(1)
    samples = result.theta + rng.normal(0.0, 0.5, size=(1000, *task.theta_shape))
    print(
        f"1000 perturbed policies: median distance "
        f"{1000 * np.median(task.evaluate(samples)['distance']):.1f} mm"
    )

    if out_dir is not None:
        from rtla.plots.reach import save_reach_figures

        for path in save_reach_figures(out_dir, task, result).values():
            print("wrote", path)
    return result


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
