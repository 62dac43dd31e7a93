"""Trained reach task models for bench_peers, cached under ``benchmarks/.cache/`` (git-ignored).

A model is trained once per (robot, steps, seed) and the settings of that training; a
rerun loads it. Delete the folder to train afresh (e.g. after changing the model code).
Settings that only shape the query (:data:`rtla.rtm.amortised.settings.QUERY_SETTINGS`,
e.g. ``aim_corrections``) are not part of the key: a cached network is loaded with the
query settings asked for.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path
from typing import Any

import rtla
from rtla.rtm import AmortisedRTM, load_model, save_model
from rtla.rtm.amortised.settings import QUERY_SETTINGS

CACHE = Path(__file__).resolve().parent / ".cache"


def cached_rtm(
    name: str, steps: int, seed: int = 0, **settings: Any
) -> tuple[AmortisedRTM, float, bool]:
    """The amortised RTM of robot ``name`` trained ``steps`` steps with ``seed`` (and
    any other :class:`~rtla.rtm.amortised.AmortisedSettings` fields).

    Returns the model, its training time (s, as measured when it was trained) and
    whether it came from the cache.
    """
    arm = rtla.arm_from_spec(name)
    model = AmortisedRTM(arm, steps=steps, **settings)
    trained = {k: v for k, v in model.training.to_dict().items() if k not in QUERY_SETTINGS}
    config = json.dumps(trained, sort_keys=True, default=str)
    key = hashlib.sha256(f"{name}|{steps}|{seed}|{config}".encode()).hexdigest()[:12]
    folder = CACHE / f"rtm-{name}-{steps}-{key}"
    timing = folder / "training_time_s.txt"
    if timing.exists():
        cached = load_model(folder)
        assert isinstance(cached, AmortisedRTM)
        cached.training = model.training  # the same training; the query settings asked for
        return cached, float(timing.read_text()), True
    started = time.perf_counter()
    model.fit(seed=seed)
    seconds = time.perf_counter() - started
    save_model(model, folder)
    timing.write_text(f"{seconds}\n")
    return model, seconds, False


if __name__ == "__main__":  # train the cache ahead of a run: python _peers_cache.py panda 6000
    import sys

    extra = dict(item.split("=") for item in sys.argv[3:])  # e.g. hidden=256
    typed = {k: float(v) if "." in v or "e" in v else int(v) for k, v in extra.items()}
    for robot in sys.argv[1].split(","):
        _, seconds, hit = cached_rtm(robot, int(sys.argv[2]), **typed)
        print(robot, "cached" if hit else f"trained in {seconds:.0f} s", flush=True)
