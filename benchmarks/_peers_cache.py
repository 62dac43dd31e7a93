"""Trained reach task models for bench_peers, cached under ``benchmarks/.cache/`` (git-ignored).

A model is trained once per (robot, steps, seed) and the settings of that training; a
rerun loads it. Delete the folder to train afresh (e.g. after changing the model code).
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import rtla
from rtla.rtm import AmortisedRTM, load_model, save_model

CACHE = Path(__file__).resolve().parent / ".cache"


def cached_rtm(name: str, steps: int, seed: int = 0) -> tuple[AmortisedRTM, float, bool]:
    """The amortised RTM of robot ``name`` trained ``steps`` steps with ``seed``.

    Returns the model, its training time (s, as measured when it was trained) and
    whether it came from the cache.
    """
    arm = rtla.arm_from_spec(name)
    model = AmortisedRTM(arm, steps=steps)
    config = json.dumps(model.training.to_dict(), sort_keys=True, default=str)
    key = hashlib.sha256(f"{name}|{steps}|{seed}|{config}".encode()).hexdigest()[:12]
    folder = CACHE / f"rtm-{name}-{steps}-{key}"
    timing = folder / "training_time_s.txt"
    if timing.exists():
        return load_model(folder), float(timing.read_text()), True  # type: ignore[return-value]
    started = time.perf_counter()
    model.fit(seed=seed)
    seconds = time.perf_counter() - started
    save_model(model, folder)
    timing.write_text(f"{seconds}\n")
    return model, seconds, False


if __name__ == "__main__":  # train the cache ahead of a run: python _peers_cache.py panda 6000
    import sys

    for robot in sys.argv[1].split(","):
        _, seconds, hit = cached_rtm(robot, int(sys.argv[2]))
        print(robot, "cached" if hit else f"trained in {seconds:.0f} s", flush=True)
