"""Checkpoints of the amortised model's training: an interrupted training continues.

Every ``interval(steps)`` steps (at most 10 % of the training) :func:`train
<rtla.rtm.amortised.training.train>` writes the network's weights, the optimiser's
moments and step count, the sampling generator's state, the step and the learning
curve so far into one ``.npz`` file, atomically (a temporary file renamed over the old
one: a kill at any moment leaves the previous checkpoint or the new one). A training
started with the same settings, arm and seed continues from it, and ends with the same
bits as a training that was never interrupted; a checkpoint of other settings (or an
unreadable one) is ignored. Nothing is pickled: the arrays are raw numbers and the rest
is JSON stored as bytes.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from rtla.rtm.amortised.network import MLP, Adam

#: Largest share of the steps between two checkpoints.
MAX_FRACTION = 0.1


def interval(steps: int) -> int:
    """Steps between two checkpoints: at most ``MAX_FRACTION`` of ``steps``, at least 1."""
    return max(1, int(steps * MAX_FRACTION))


class TrainingCheckpoint:
    """The checkpoint file ``path`` of one training, identified by ``fingerprint`` (the
    JSON-able settings, arm and initial generator state it belongs to)."""

    def __init__(self, path: str | os.PathLike[str], fingerprint: dict[str, Any]) -> None:
        self.path = Path(path)
        self.fingerprint = json.loads(json.dumps(fingerprint))

    def save(
        self,
        step: int,
        net: MLP,
        optimiser: Adam,
        rng: np.random.Generator,
        history: dict[str, list[float]],
        elapsed_s: float,
    ) -> None:
        """Write the state after ``step`` steps (atomically)."""
        state = {
            "fingerprint": self.fingerprint,
            "step": int(step),
            "adam_t": int(optimiser.t),
            "rng": rng.bit_generator.state,
            "history": history,
            "elapsed_s": float(elapsed_s),
        }
        arrays = {"state": np.frombuffer(json.dumps(state).encode(), dtype=np.uint8)}
        for name, group in (("w", net.weights), ("m", optimiser.m), ("v", optimiser.v)):
            arrays.update({f"{name}{i}": array for i, array in enumerate(group)})
        temporary = self.path.with_name(self.path.name + ".tmp")
        with temporary.open("wb") as handle:
            np.savez(handle, **arrays)  # type: ignore[arg-type]
        os.replace(temporary, self.path)

    def restore(
        self,
        net: MLP,
        optimiser: Adam,
        rng: np.random.Generator,
        history: dict[str, list[float]],
    ) -> tuple[int, float]:
        """Load the checkpoint into ``net``, ``optimiser``, ``rng`` and ``history`` (in
        place); returns (steps done, training seconds spent), ``(0, 0.0)`` when there is
        no checkpoint of this training."""
        state, arrays = self._read(len(net.weights))
        if state is None:
            return 0, 0.0
        for name, group in (("w", net.weights), ("m", optimiser.m), ("v", optimiser.v)):
            for i, target in enumerate(group):
                target[...] = arrays[f"{name}{i}"]
        optimiser.t = int(state["adam_t"])
        rng.bit_generator.state = state["rng"]
        history.clear()
        history.update({key: list(values) for key, values in state["history"].items()})
        return int(state["step"]), float(state["elapsed_s"])

    def _read(self, n_arrays: int) -> tuple[dict[str, Any] | None, dict[str, np.ndarray]]:
        if not self.path.is_file():
            return None, {}
        try:
            with np.load(self.path, allow_pickle=False) as data:
                state = json.loads(bytes(data["state"]).decode())
                arrays = {
                    f"{name}{i}": data[f"{name}{i}"] for name in "wmv" for i in range(n_arrays)
                }
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, UnicodeDecodeError):
            return None, {}  # unreadable: train from the start
        if not isinstance(state, dict) or state.get("fingerprint") != self.fingerprint:
            return None, {}
        return state, arrays


def saved_step(path: str | os.PathLike[str]) -> int | None:
    """The step a checkpoint file was written at (None: none, or unreadable)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return int(json.loads(bytes(data["state"]).decode())["step"])
    except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile, UnicodeDecodeError):
        return None


__all__ = ["MAX_FRACTION", "TrainingCheckpoint", "interval", "saved_step"]
