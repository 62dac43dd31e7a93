"""Where self-collision meets the rest of rtla: the learning cost term and the path report.

* :func:`collision_cost_term` -- the cost a reach task adds for its roll-outs' paths,
  ``k_S sum_k sum_pairs max(0, margin - d)^2`` on the capsule proxy
  (:class:`rtla.collision.capsules.CapsuleModel`), batched ``(..., M + 1, N) -> (...)``;
  ``None`` for arms without collision geometry.
* :func:`path_report` -- the exact verdict on a sampled path for ``--json`` and
  ``rtla check``: whether it is free of self-collision and, if not, the first
  colliding sample and link pair (:class:`rtla.collision.checker.SelfCollisionChecker`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from rtla.arms.base import Arm, check_joint_vector
from rtla.collision.capsules import DEFAULT_MARGIN, CapsuleModel
from rtla.collision.checker import SelfCollisionChecker
from rtla.collision.robot_geometry import robot_geometry
from rtla.errors import ConfigurationError

#: Default weight k_S on the summed squared shortfalls (m^2): a pair 1 cm inside its
#: margin at one step costs as much as a 1 cm reach error (k_T = 1e4).
DEFAULT_WEIGHT = 1e4


def collision_unsupported(arm: Arm) -> str | None:
    """Why self-collision of ``arm`` cannot be checked, or ``None`` when it can."""
    try:
        robot_geometry(arm)
    except ConfigurationError as error:
        return str(error)
    return None


def between_steps(q_path: np.ndarray, substeps: int) -> np.ndarray:
    """The path ``(..., M + 1, N)`` with ``substeps - 1`` configurations linearly
    interpolated between consecutive ones, ``(..., substeps M + 1, N)``."""
    q_path = np.asarray(q_path, dtype=float)
    if substeps <= 1:
        return q_path
    fraction = (np.arange(substeps) / substeps)[:, None]
    start, end = q_path[..., :-1, None, :], q_path[..., 1:, None, :]
    inner = start + fraction * (end - start)  # (..., M, substeps, N)
    inner = inner.reshape(*q_path.shape[:-2], -1, q_path.shape[-1])
    return np.concatenate([inner, q_path[..., -1:, :]], axis=-2)


def collision_cost_term(
    arm: Arm,
    *,
    weight: float = DEFAULT_WEIGHT,
    margin: float = DEFAULT_MARGIN,
    substeps: int = 1,
) -> Callable[[np.ndarray], np.ndarray] | None:
    """The self-collision cost of paths of ``arm``, or ``None`` if it has no collision
    geometry (planar arms, chains not read from a URDF, missing meshes).

    Parameters
    ----------
    arm
        The arm.
    weight
        k_S, on ``sum_k sum_pairs max(0, margin - d)^2`` (m^2).
    margin
        Clearance (m) asked of every capsule pair at every step; it covers the
        motion between the policy's steps (docs/collision.md).
    substeps
        Also charge ``substeps - 1`` configurations linearly interpolated between
        consecutive steps (1: the steps only; the cost then sums over all of them).

    Returns
    -------
    callable or None
        ``cost(q_path)``: joint positions ``(..., M + 1, N)`` -> cost ``(...)``.

    Examples
    --------
    >>> import rtla
    >>> arm = rtla.arm_from_spec("panda")
    >>> term = collision_cost_term(arm)
    >>> float(term(np.tile(arm.default_start(), (26, 1))))  # the ready pose is clear
    0.0
    >>> collision_cost_term(rtla.arm_from_spec("human")) is None
    True
    """
    if collision_unsupported(arm) is not None:
        return None
    model = CapsuleModel.for_arm(arm, margin=float(margin))
    weight = float(weight)

    def cost(q_path: np.ndarray) -> np.ndarray:
        return weight * model.penetration_cost(between_steps(q_path, substeps))

    return cost


def resample_linear(t: np.ndarray, q: np.ndarray, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """``q`` ``(K, N)`` at times ``t`` ``(K,)`` linearly interpolated on a grid of
    ``rate`` Hz from ``t[0]`` (the last sample kept), ``(K', )`` and ``(K', N)``."""
    t = np.asarray(t, dtype=float).reshape(-1)
    grid = np.arange(t[0], t[-1], 1.0 / float(rate))
    grid = np.append(grid[grid < t[-1] - 1e-12], t[-1])
    columns = [np.interp(grid, t, q[:, n]) for n in range(q.shape[1])]
    return grid, np.stack(columns, axis=1)


def path_report(
    arm: Arm,
    t: np.ndarray,
    q: np.ndarray,
    *,
    rate: float | None = None,
    prefilter: bool = True,
) -> dict[str, Any]:
    """Whether the sampled path ``q`` ``(K, N)`` at times ``t`` ``(K,)`` is free of
    self-collision (exactly, on the URDF's collision geometry).

    Parameters
    ----------
    arm, t, q
        The arm and its path.
    rate
        Also check the path linearly interpolated at this rate (Hz, e.g. a robot's
        control rate); ``None`` checks the samples as given.
    prefilter
        Skip the exact check at samples the capsule proxy proves clear (every mesh
        lies inside its capsules, so a positive capsule distance proves it; the
        result is the same, several times faster). Not used for robots with
        :attr:`CapsuleModel.blind_pairs`.

    Returns
    -------
    dict
        ``self_collision_free`` (bool; ``True`` with ``checked`` false for arms
        that never self-collide in rtla's model), ``first_collision`` (``None`` or
        ``index``, ``t``, ``links`` (the first pair) and ``all_links``), ``checked``,
        ``samples``, ``excepted`` (``"srdf"`` or ``"adjacent links"``) and ``reason``
        (why an arm is not checked).
    """
    q = check_joint_vector(q, arm.n_joints, arm.name).reshape(-1, arm.n_joints)
    t = np.asarray(t, dtype=float).reshape(-1)
    if t.shape[0] != q.shape[0]:
        raise ConfigurationError(f"path has {q.shape[0]} configurations but {t.shape[0]} times")
    reason = collision_unsupported(arm)
    if reason is not None:
        return {
            "self_collision_free": True,
            "first_collision": None,
            "checked": False,
            "reason": reason,
        }
    if rate is not None and len(t) > 1:
        t, q = resample_linear(t, q, rate)
    checker = SelfCollisionChecker.for_arm(arm)
    candidates = np.arange(len(q))
    proxy = CapsuleModel.for_arm(arm) if prefilter else None
    if proxy is not None and not proxy.blind_pairs:  # the proxy covers every checked pair
        candidates = np.flatnonzero(proxy.clearance(q) <= 0.0)
    return _exact_report(checker, t, q, candidates)


def _exact_report(
    checker: SelfCollisionChecker, t: np.ndarray, q: np.ndarray, candidates: np.ndarray
) -> dict[str, Any]:
    """The report of the path ``q`` ``(K, N)`` checked exactly at ``candidates`` (the
    samples the capsule proxy does not prove clear)."""
    collision = None
    hits = checker.collides(q[candidates]) if len(candidates) else np.zeros(0, dtype=bool)
    if np.any(hits):
        index = int(candidates[np.argmax(hits)])
        links = tuple(checker.colliding_links(q[index]))
        collision = {
            "index": index,
            "t": float(t[index]),
            "links": list(links[0]),
            "all_links": [list(pair) for pair in links],
        }
    return {
        "self_collision_free": collision is None,
        "first_collision": collision,
        "checked": True,
        "samples": len(q),
        "excepted": checker.excepted,
        "reason": None,
    }


def path_reports(arm: Arm, t: np.ndarray, q: np.ndarray) -> list[dict[str, Any]]:
    """:func:`path_report` of each of G paths ``q`` ``(G, K, N)`` at times ``t``
    ``(K,)``, equal to it path by path: the arm's support is asked once, and the
    capsule prefilter runs over the samples of every path at once; the exact check
    runs per path, at the samples the prefilter does not prove clear."""
    q = check_joint_vector(q, arm.n_joints, arm.name).reshape(-1, *np.shape(q)[-2:])
    t = np.asarray(t, dtype=float).reshape(-1)
    if t.shape[0] != q.shape[1]:
        raise ConfigurationError(f"paths have {q.shape[1]} configurations but {t.shape[0]} times")
    reason = collision_unsupported(arm)
    if reason is not None:
        unsupported = {
            "self_collision_free": True,
            "first_collision": None,
            "checked": False,
            "reason": reason,
        }
        return [dict(unsupported) for _ in range(q.shape[0])]
    checker = SelfCollisionChecker.for_arm(arm)
    proxy = CapsuleModel.for_arm(arm)
    if proxy.blind_pairs:  # the proxy does not cover every checked pair: check all samples
        every = np.arange(q.shape[1])
        return [_exact_report(checker, t, path, every) for path in q]
    unclear = proxy.clearance(q) <= 0.0  # (G, K)
    return [_exact_report(checker, t, path, np.flatnonzero(unclear[g])) for g, path in enumerate(q)]


__all__ = [
    "DEFAULT_WEIGHT",
    "between_steps",
    "collision_cost_term",
    "collision_unsupported",
    "path_report",
    "path_reports",
    "resample_linear",
]
