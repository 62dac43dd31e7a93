"""Model files: ``model.npz`` (arrays) + ``model.json`` (human-readable metadata).

A model directory holds

``model.npz``
    The arrays of :meth:`ReachTaskModel.arrays`, written with :func:`numpy.savez` and
    read with ``allow_pickle=False`` (loading never executes code from the file).
``model.json``
    ``format`` (``"rtla-model"``), ``format_version``, ``kind``, ``arm`` (the arm spec),
    ``reach_settings`` (:meth:`rtla.ReachSettings.to_dict`), ``config`` (the model's
    hyper-parameters), ``arrays`` (names, shapes, dtypes), ``package_version``,
    ``created`` (UTC, ISO 8601) and whatever the caller adds (``pibb_settings`` used to
    produce the training data, ``training_data`` summary, ...).

Both files are written to temporary names and renamed, so a crash never leaves a
half-written model behind.
"""

from __future__ import annotations

import json
import os
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from rtla.errors import ConfigurationError
from rtla.rtm.base import ReachTaskModel, model_class, rebuild_settings
from rtla.rtm.model_files import (
    declared_arrays,
    model_arm_spec,
    portable_arm_spec,
    read_model_arrays,
)

MODEL_FORMAT = "rtla-model"
MODEL_FORMAT_VERSION = 1
MODEL_JSON = "model.json"
MODEL_NPZ = "model.npz"
#: Largest model.json read (bytes).
MAX_JSON_BYTES = 64 * 2**20

#: Keys of model.json that save_model owns; metadata may not override them.
_RESERVED = {"format", "format_version", "kind", "arm", "reach_settings", "config", "arrays"}


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating | float):
        number = float(value)
        return number if np.isfinite(number) else None
    return value


def model_metadata(model: ReachTaskModel, metadata: dict[str, Any] | None = None) -> dict[str, Any]:
    """The ``model.json`` content for ``model`` (see the module docstring)."""
    from rtla import __version__

    arrays = model.arrays()
    extra = dict(metadata or {})
    clash = sorted(set(extra) & _RESERVED)
    if clash:
        raise ValueError(f"metadata may not set reserved key(s) {clash}")
    return _jsonable(
        {
            "format": MODEL_FORMAT,
            "format_version": MODEL_FORMAT_VERSION,
            "kind": model.kind,
            "arm": model.arm.spec,
            "reach_settings": model.settings.to_dict(),
            "config": model.config(),
            "arrays": {
                name: {"shape": list(np.shape(a)), "dtype": str(np.asarray(a).dtype)}
                for name, a in arrays.items()
            },
            "package_version": extra.pop("package_version", __version__),
            "created": extra.pop("created", datetime.now(UTC).isoformat(timespec="seconds")),
            **extra,
        }
    )


def save_model(
    model: ReachTaskModel, directory: str | os.PathLike[str], metadata: dict[str, Any] | None = None
) -> Path:
    """Write ``model`` to ``directory`` (created if needed); returns the directory.

    Parameters
    ----------
    model
        Any registered :class:`ReachTaskModel`.
    directory
        Target directory; existing model files in it are replaced.
    metadata
        Extra JSON-able entries for ``model.json``, e.g. ``pibb_settings`` and
        ``training_data`` (a summary: number of tasks, strategy, seed, ...).
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    arrays = {name: np.asarray(value) for name, value in model.arrays().items()}
    for name, value in arrays.items():
        if value.dtype == object:
            raise TypeError(f"array {name!r} has dtype object; model arrays must be numeric")
    document = model_metadata(model, metadata)
    npz_tmp = directory / (MODEL_NPZ + ".tmp")
    json_tmp = directory / (MODEL_JSON + ".tmp")
    try:
        document["arm"] = portable_arm_spec(model.arm, directory)
        with npz_tmp.open("wb") as handle:
            np.savez(handle, **arrays)  # type: ignore[arg-type]
            handle.flush()
            os.fsync(handle.fileno())
        json_tmp.write_text(json.dumps(document, indent=2, allow_nan=False) + "\n")
        os.replace(npz_tmp, directory / MODEL_NPZ)
        os.replace(json_tmp, directory / MODEL_JSON)
    finally:  # a full disk or a refusal leaves no half-written file behind
        npz_tmp.unlink(missing_ok=True)
        json_tmp.unlink(missing_ok=True)
    return directory


def read_model_json(directory: str | os.PathLike[str]) -> dict[str, Any]:
    """The parsed ``model.json`` of a model directory (checked for format and version)."""
    directory = Path(directory)
    path = directory / MODEL_JSON
    if not path.is_file():
        raise ConfigurationError(f"{directory} is not a model directory (no {MODEL_JSON})")
    if path.stat().st_size > MAX_JSON_BYTES:
        raise ConfigurationError(f"{path} is larger than {MAX_JSON_BYTES // 2**20} MiB: refused")
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as error:
        reason = "nested too deeply" if isinstance(error, RecursionError) else error
        raise ConfigurationError(f"{path} is not valid JSON: {reason}") from None
    if not isinstance(document, dict) or document.get("format") != MODEL_FORMAT:
        raise ConfigurationError(f"{path} is not an rtla model file (format != {MODEL_FORMAT!r})")
    version = document.get("format_version")
    if type(version) is not int or not 1 <= version <= MODEL_FORMAT_VERSION:
        raise ConfigurationError(
            f"{path} has model format version {version!r}; this rtla reads 1 to "
            f"{MODEL_FORMAT_VERSION} (a newer one needs a newer rtla)"
        )
    for key, kind in (("kind", str), ("arm", str), ("reach_settings", dict), ("config", dict)):
        if key not in document:
            raise ConfigurationError(f"{path} lacks the entry {key!r}")
        if not isinstance(document[key], kind):
            raise ConfigurationError(f"{path}: entry {key!r} must be a {kind.__name__}")
    return document


def load_model(directory: str | os.PathLike[str]) -> ReachTaskModel:
    """Load a model written by :func:`save_model`.

    The arrays are read with ``allow_pickle=False``; the arm is rebuilt from its spec
    and the settings from ``reach_settings``. ``model.metadata`` holds ``model.json``.
    """
    from rtla.arms import arm_from_spec

    directory = Path(directory)
    document = read_model_json(directory)
    cls = model_class(document["kind"])
    arm = arm_from_spec(model_arm_spec(document["arm"], directory))
    npz = directory / MODEL_NPZ
    if not npz.is_file():
        raise ConfigurationError(f"{directory} lacks {MODEL_NPZ}")
    arrays = read_model_arrays(npz, declared_arrays(document, directory / MODEL_JSON))
    try:
        settings = rebuild_settings(document["reach_settings"])
        model = cls.from_config(document["config"], arrays, arm, settings)
        check_prediction(model)
    except ConfigurationError as error:
        raise ConfigurationError(f"{directory}: {error}") from None
    except _MALFORMED as error:  # a model.json that does not fit its model class
        raise ConfigurationError(
            f"{directory}: model.json does not describe a {document['kind']} model "
            f"({type(error).__name__}: {error})"
        ) from None
    model.metadata = document
    return model


#: What a model class raises when model.json's config or arrays do not fit it.
_MALFORMED = (
    KeyError,
    TypeError,
    ValueError,
    IndexError,
    AttributeError,
    RecursionError,
    OverflowError,
    ZeroDivisionError,
)


def check_prediction(model: ReachTaskModel) -> None:
    """Predict one goal (the tip at the default start) and require a finite theta of
    the model's shape: a model whose arrays do not fit its arm is refused at load."""
    start = np.asarray(model.arm.default_start(), dtype=float)
    goal = np.asarray(model.arm.forward(start[None]), dtype=float).reshape(-1)[: model.arm.dim]
    theta = np.asarray(model.predict(goal, start))
    if theta.shape != model.theta_shape or not np.all(np.isfinite(theta)):
        raise ConfigurationError(
            f"the model predicts {theta.shape} values with NaN/inf or of the wrong shape "
            f"(expected finite {model.theta_shape})"
        )
