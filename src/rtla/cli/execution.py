"""Options and files of the execution stage shared by ``rtla reach`` and ``rtla predict``:
``--duration auto``, ``--limits FILE``, ``--control-rate HZ`` and the exported files."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from rtla.arms.base import Arm
from rtla.errors import ConfigurationError
from rtla.execute.dynamics import InverseDynamics
from rtla.execute.formats import to_csv_text, to_json_document, to_ros_yaml
from rtla.execute.plan import DEFAULT_CONTROL_RATE_HZ, ExecutableReach
from rtla.reach_settings import ReachSettings

#: ``--duration``: the reach duration T in s, or ``auto``.
DurationChoice = Annotated[
    str,
    typer.Option(
        "--duration",
        help="Reach duration T in s, or 'auto': learn at the default T, then time-scale "
        "to the shortest duration at which every velocity, acceleration, jerk and "
        "effort limit of the arm holds (exact: same path, same final posture).",
    ),
]
DURATION_DEFAULT = f"{ReachSettings.duration:g}"
#: ``--limits FILE``: MoveIt joint_limits.yaml overrides.
LimitsFile = Annotated[
    Path | None,
    typer.Option(
        "--limits",
        help="Joint limits in MoveIt's joint_limits.yaml layout (override the arm's).",
        show_default=False,
    ),
]
#: ``--control-rate HZ``: export the trajectory resampled at this rate.
ControlRate = Annotated[
    float | None,
    typer.Option(
        "--control-rate",
        help="With --out: also write the trajectory resampled at this rate (Hz), as "
        "trajectory_<HZ>hz.csv / .json and a ROS 2 JointTrajectory YAML. Limits are "
        f"judged at this rate ({DEFAULT_CONTROL_RATE_HZ:g} Hz without it).",
        show_default=False,
    ),
]


def parse_duration(value: str) -> tuple[float, bool]:
    """``(duration to learn at, auto?)`` from ``--duration``."""
    text = str(value).strip().lower()
    if text == "auto":
        return ReachSettings.duration, True
    try:
        duration = float(text)
    except ValueError:
        raise ConfigurationError(
            f"--duration must be a number of seconds or 'auto', got {value!r}"
        ) from None
    if not duration > 0 or duration != duration or duration == float("inf"):
        raise ConfigurationError(f"--duration must be > 0 s, got {value!r}")
    return duration, False


def arm_with_limits(arm: Arm, limits_file: Path | None) -> Arm:
    """``arm`` with ``--limits`` applied."""
    if limits_file is None:
        return arm
    from rtla.arms.limits_file import read_limits_file

    return read_limits_file(arm, limits_file)


def dynamics_for(arm: Arm) -> InverseDynamics | None:
    """Inverse dynamics when the arm has effort limits and MuJoCo is installed."""
    if not arm.limits.has("effort"):
        return None
    try:
        return InverseDynamics(arm)
    except ConfigurationError:
        return None


def control_rate(rate: float | None) -> float:
    """The rate limits are judged at."""
    if rate is None:
        return DEFAULT_CONTROL_RATE_HZ
    if not 0 < rate <= MAX_CONTROL_RATE_HZ:
        raise ConfigurationError(
            f"--control-rate must be a number of Hz in (0, {MAX_CONTROL_RATE_HZ:g}], got {rate}"
        )
    return float(rate)


#: Highest ``--control-rate`` (Hz): far above any robot controller's (1-10 kHz).
MAX_CONTROL_RATE_HZ = 1e6


def rate_label(rate: float) -> str:
    """``1000`` for 1000.0, ``62.5`` for 62.5 (file names)."""
    return f"{rate:g}"


def write_trajectory_files(
    out: Path, executable: ExecutableReach, rate: float, prefix: str = "", **metadata: Any
) -> list[str]:
    """``trajectory_<HZ>hz.csv`` and ``.json`` and ``joint_trajectory.yaml`` in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    label = rate_label(rate)
    stem = f"trajectory_{prefix}{label}hz"
    csv_path = out / f"{stem}.csv"
    json_path = out / f"{stem}.json"
    yaml_path = out / f"joint_trajectory{'_' + prefix.rstrip('_') if prefix else ''}.yaml"
    trajectory = executable.trajectory
    csv_path.write_text(to_csv_text(trajectory))
    document = to_json_document(
        trajectory, control_rate_hz=rate, duration_s=executable.duration_s, **metadata
    )
    json_path.write_text(json.dumps(document) + "\n")
    yaml_path.write_text(to_ros_yaml(trajectory))
    return [str(csv_path), str(json_path), str(yaml_path)]


__all__ = [
    "DURATION_DEFAULT",
    "ControlRate",
    "DurationChoice",
    "LimitsFile",
    "arm_with_limits",
    "control_rate",
    "dynamics_for",
    "parse_duration",
    "rate_label",
    "write_trajectory_files",
]
