"""Check a joint trajectory against every limit of an arm.

:func:`check_limits` judges a :class:`~rtla.execute.trajectory.JointTrajectory` sample
by sample: positions within ``[lower, upper]``, and ``|q'|``, ``|q''|``, ``|q'''|``
and ``|tau|`` (when the trajectory carries torques) within their bounds. It reports,
per kind of limit, whether it holds over the whole movement, the worst margin, and
the violations (joint, time, value, limit): the largest excess of every joint that
leaves a limit, plus a count of all violating samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtla.arms.base import LIMIT_KINDS, LIMIT_UNITS, JointLimits
from rtla.execute.trajectory import JointTrajectory

#: Samples may exceed a bound by this much (relative; absolute in rad for positions).
TOLERANCE = 1e-9


@dataclass(frozen=True)
class Violation:
    """The largest excess of one joint over one kind of limit."""

    kind: str
    joint: int  # 1-based
    joint_name: str
    time_s: float
    value: float
    limit: float

    def to_dict(self) -> dict[str, Any]:
        """Plain data."""
        return {
            "kind": self.kind,
            "joint": self.joint,
            "joint_name": self.joint_name,
            "time_s": self.time_s,
            "value": self.value,
            "limit": self.limit,
        }

    def __str__(self) -> str:
        unit = LIMIT_UNITS[self.kind]
        return (
            f"{self.kind}: joint {self.joint} ({self.joint_name}) at t = {self.time_s:.4f} s: "
            f"{self.value:.6g} {unit} beyond the limit {self.limit:.6g} {unit}"
        )


@dataclass(frozen=True)
class KindReport:
    """One kind of limit over the whole movement.

    ``worst_margin`` is the smallest distance to the limit: in rad (or m) for
    positions, relative (``1 - |x| / bound``) for the others; negative when violated.
    """

    kind: str
    checked: bool
    holds: bool
    worst_margin: float | None
    violating_samples: int = 0
    violations: tuple[Violation, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        """Plain data (``null`` for what was not checked)."""
        return {
            "checked": self.checked,
            "holds": self.holds,
            "worst_margin": self.worst_margin,
            "violating_samples": self.violating_samples,
            "violations": [violation.to_dict() for violation in self.violations],
        }


@dataclass(frozen=True)
class LimitReport:
    """Every kind of limit of one trajectory."""

    kinds: dict[str, KindReport]

    @property
    def holds(self) -> bool:
        """Whether every checked limit holds over the whole movement."""
        return all(report.holds for report in self.kinds.values())

    @property
    def violations(self) -> list[Violation]:
        """All violations, kind by kind."""
        return [violation for report in self.kinds.values() for violation in report.violations]

    def to_dict(self) -> dict[str, Any]:
        """Plain data: ``{"holds": bool, "position": {...}, "velocity": {...}, ...}``."""
        return {"holds": self.holds, **{k: r.to_dict() for k, r in self.kinds.items()}}


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _kind_report(
    kind: str,
    excess: np.ndarray,
    margin: np.ndarray,
    values: np.ndarray,
    limit_of: np.ndarray,
    trajectory: JointTrajectory,
) -> KindReport:
    """A report from per-sample excess ``(S, N)`` (> 0: violated) and margins."""
    bounded = np.isfinite(margin).any()
    if not bounded:
        return KindReport(kind, False, True, None)
    bad = excess > 0
    violations = []
    for joint in np.flatnonzero(bad.any(axis=0)):
        sample = int(np.argmax(excess[:, joint]))
        violations.append(
            Violation(
                kind,
                int(joint) + 1,
                trajectory.joint_names[joint] if trajectory.joint_names else f"q{joint + 1}",
                float(trajectory.t[sample]),
                float(values[sample, joint]),
                float(limit_of[sample, joint]),
            )
        )
    return KindReport(
        kind,
        True,
        not violations,
        _finite(float(np.min(margin))),
        int(bad.any(axis=1).sum()),
        tuple(violations),
    )


def check_limits(
    trajectory: JointTrajectory, limits: JointLimits, tolerance: float = TOLERANCE
) -> LimitReport:
    """Judge every sample of ``trajectory`` against ``limits`` (see the module docstring)."""
    if limits.n_joints != trajectory.n_joints:
        raise ValueError(
            f"limits for {limits.n_joints} joints, trajectory of {trajectory.n_joints}"
        )
    reports: dict[str, KindReport] = {}
    low, high = limits.position[:, 0], limits.position[:, 1]
    q = trajectory.q
    below, above = low - q, q - high
    excess = np.maximum(below, above) - tolerance
    nearest = np.where(below > above, low, high)
    reports["position"] = _kind_report(
        "position",
        excess,
        np.minimum(q - low, high - q),
        q,
        np.broadcast_to(nearest, q.shape),
        trajectory,
    )
    samples = {
        "velocity": trajectory.qd,
        "acceleration": trajectory.qdd,
        "jerk": trajectory.jerk,
        "effort": trajectory.tau,
    }
    for kind in LIMIT_KINDS[1:]:
        values = samples[kind]
        bound = np.asarray(getattr(limits, kind), dtype=float)
        if values is None:
            reports[kind] = KindReport(kind, False, True, None)
            continue
        magnitude = np.abs(values)
        margin = np.where(np.isfinite(bound), 1.0 - magnitude / bound, np.inf)
        excess = magnitude - bound * (1.0 + tolerance)
        signed = np.where(values < 0, -bound, bound)
        reports[kind] = _kind_report(
            kind, np.where(np.isfinite(bound), excess, -np.inf), margin, values, signed, trajectory
        )
    return LimitReport(reports)


def check_limits_batch(
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    jerk: np.ndarray,
    tau: np.ndarray | None,
    limits: JointLimits,
    joint_names: tuple[str, ...] = (),
    tolerance: float = TOLERANCE,
) -> list[LimitReport]:
    """:func:`check_limits` of G trajectories on one time grid ``t`` ``(S,)`` at once.

    ``q``, ``qd``, ``qdd``, ``jerk`` (and ``tau`` or ``None``) are ``(S, G, N)``;
    returns G reports, each equal to ``check_limits`` of that goal's trajectory. The
    margins and excesses are computed element by element over all goals; a kind
    without a finite bound gives one unchecked report for every goal; violations
    are looked up only for the goals that have some.
    """
    count, n = q.shape[1], q.shape[-1]
    if limits.n_joints != n:
        raise ValueError(f"limits for {limits.n_joints} joints, trajectories of {n}")
    names = tuple(joint_names) or tuple(f"q{j + 1}" for j in range(n))
    per_kind: dict[str, list[KindReport]] = {}
    low, high = limits.position[:, 0], limits.position[:, 1]
    if np.isfinite(limits.position).any():
        below, above = low - q, q - high
        per_kind["position"] = _kind_reports(
            "position",
            np.maximum(below, above) - tolerance,
            np.minimum(q - low, high - q),
            q,
            lambda: np.broadcast_to(np.where(below > above, low, high), q.shape),
            t,
            names,
        )
    samples = {"velocity": qd, "acceleration": qdd, "jerk": jerk, "effort": tau}
    for kind in LIMIT_KINDS[1:]:
        values = samples[kind]
        bound = np.asarray(getattr(limits, kind), dtype=float)
        if values is None or not np.isfinite(bound).any():
            continue  # no finite bound: every margin is inf, the kind is not checked
        magnitude = np.abs(values)
        margin = np.where(np.isfinite(bound), 1.0 - magnitude / bound, np.inf)
        excess = magnitude - bound * (1.0 + tolerance)
        per_kind[kind] = _kind_reports(
            kind,
            np.where(np.isfinite(bound), excess, -np.inf),
            margin,
            values,
            lambda values=values, bound=bound: np.where(values < 0, -bound, bound),
            t,
            names,
        )
    unchecked = {kind: KindReport(kind, False, True, None) for kind in LIMIT_KINDS}
    return [
        LimitReport(
            {
                kind: per_kind[kind][g] if kind in per_kind else unchecked[kind]
                for kind in LIMIT_KINDS
            }
        )
        for g in range(count)
    ]


def _kind_reports(
    kind: str,
    excess: np.ndarray,
    margin: np.ndarray,
    values: np.ndarray,
    limit_of: Any,
    t: np.ndarray,
    names: tuple[str, ...],
) -> list[KindReport]:
    """:func:`_kind_report` of each of G trajectories (``(S, G, N)`` arrays);
    ``limit_of()`` gives the limit at every sample, asked only when one is violated."""
    count = excess.shape[1]
    bounded = np.asarray(np.isfinite(margin).any(axis=(0, 2)))
    worst = np.asarray(margin.min(axis=(0, 2)))
    bad = excess > 0
    bad_joints = np.asarray(bad.any(axis=0))  # (G, N)
    violating = np.asarray(bad.any(axis=2).sum(axis=0))
    limit_values = limit_of() if bad_joints.any() else None
    reports = []
    for g in range(count):
        if not bounded[g]:
            reports.append(KindReport(kind, False, True, None))
            continue
        violations = []
        for joint in np.flatnonzero(bad_joints[g]):
            assert limit_values is not None
            sample = int(np.argmax(excess[:, g, joint]))
            violations.append(
                Violation(
                    kind,
                    int(joint) + 1,
                    names[joint],
                    float(t[sample]),
                    float(values[sample, g, joint]),
                    float(limit_values[sample, g, joint]),
                )
            )
        reports.append(
            KindReport(
                kind,
                True,
                not violations,
                _finite(float(worst[g])),
                int(violating[g]),
                tuple(violations),
            )
        )
    return reports


__all__ = [
    "TOLERANCE",
    "KindReport",
    "LimitReport",
    "Violation",
    "check_limits",
    "check_limits_batch",
]
