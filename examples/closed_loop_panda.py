"""Train a small servo-corrected reach task model for closed-loop reaches, and save it.

Usage (the ``mujoco`` extra, and ``robots`` for the Panda)::

    python examples/closed_loop_panda.py OUT_DIR [ARM] [DURATION]

Trains, in about a minute on two cores for the Panda at T = 1 s (small budgets: the
figures of docs/dynamics.md need the full ones of ``benchmarks/bench_closed_loop.py``):
the amortised model on the kinematic closed form and its servo correction from MuJoCo
roll-outs (plans that end at rest). Closed-loop re-planning needs nothing more: it is
predictive (``rtla.rollout.predictive``), identifying the executing arm from its measured
motion. Then ``rtla predict OUT_DIR --goal ... --simulator mujoco --perturb 1
--replan-every 0.1`` executes a reach in closed loop on a perturbed arm (``make demo``
does).
"""

from __future__ import annotations

import sys
from pathlib import Path

import rtla
from rtla.rollout.mujoco import MujocoRollout
from rtla.rtm import AmortisedRTM, ServoCorrectedRTM, save_model


def main(out: str, arm_spec: str = "panda", duration: float = 1.0, scale: float = 1.0):
    """Train and save the model to ``out``; ``scale`` shrinks every budget (tests)."""
    arm = rtla.arm_from_spec(arm_spec)
    settings = rtla.ReachSettings(duration=duration)
    basis = settings.basis()
    base = AmortisedRTM(arm, settings, steps=max(50, int(600 * scale))).fit(seed=0)
    print(f"kinematic model trained ({arm.spec}, T = {duration:g} s)", flush=True)
    model = ServoCorrectedRTM(
        arm,
        settings,
        base=base,
        rounds=2,
        samples=max(50, int(800 * scale)),
        steps=max(50, int(800 * scale)),
        profile="rest_to_rest",
    ).fit(MujocoRollout.for_arm(arm, basis), seed=1)
    print(f"servo lag learnt: {model.history[-1]}", flush=True)
    save_model(model, Path(out))
    print(f"saved to {out}", flush=True)
    return model


if __name__ == "__main__":
    arguments = sys.argv[1:]
    if not arguments:
        raise SystemExit(__doc__)
    main(arguments[0], *arguments[1:2], *(float(a) for a in arguments[2:3]))
