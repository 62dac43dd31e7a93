"""Spatial serial chains (3-D arms from URDF) with batched forward kinematics.

Convention: the world frame W is the frame of the chain's base link; ``q[n]`` is the
position of the n-th moving joint (rad for revolute and continuous joints, m for
prismatic ones), base first; the end-effector is the origin of the tip link. Only the
end-effector *position* enters the reach task (specification sec. 2: for an arm with
a spherical wrist the orientation decouples from the position, so a position reach
can be learnt for the wrist centre or any tip link on its own).

Forward kinematics is computed for a whole batch at once: every joint axis is first
rotated onto z by a constant change of frame folded into the neighbouring origins,
so a revolute joint's motion is a mix of two columns of the running rotation, and the
fixed transforms are one ``(S x 3) @ (3 x 3)`` product per joint for S samples.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rtla._validate import finite_array
from rtla.arms.base import Arm, JointLimits, check_joint_vector
from rtla.arms.description import ChainDescription
from rtla.arms.urdf import ChainJoint
from rtla.errors import ConfigurationError


def _align_z(axis: np.ndarray) -> np.ndarray:
    """A rotation ``C`` with ``C @ e_z = axis`` (unit ``axis``), ``(3, 3)``."""
    z = np.array([0.0, 0.0, 1.0])
    cross = np.cross(z, axis)
    sine, cosine = float(np.linalg.norm(cross)), float(axis @ z)
    if sine < 1e-12:
        return np.eye(3) if cosine > 0 else np.diag([1.0, -1.0, -1.0])
    k = cross / sine
    skew = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + sine * skew + (1 - cosine) * skew @ skew


def _move_joint(
    rotation: np.ndarray, position: np.ndarray, value: np.ndarray, prismatic: bool
) -> None:
    """Apply one joint's motion in place (``(S, 3, 3)`` rotation and ``(S, 3)`` position
    of its z-aligned frame): a slide along z, or a turn about z mixing columns 0 and 1."""
    if prismatic:
        position += rotation[:, :, 2] * value[:, None]
        return
    cosine, sine = np.cos(value)[:, None], np.sin(value)[:, None]
    first = rotation[:, :, 0].copy()
    rotation[:, :, 0] = first * cosine + rotation[:, :, 1] * sine
    rotation[:, :, 1] = rotation[:, :, 1] * cosine - first * sine


def _tip_positions(steps: np.ndarray, prismatic: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Tip positions ``(S, 3)`` of configurations ``q`` ``(S, N)``: the recursion of
    :meth:`SerialChain._sweep` with the samples last (``columns[j, i, s]`` is entry
    ``(i, j)`` of sample s's rotation), so that every fixed transform is one
    ``(3, 3) @ (3, 3 S)`` product and a joint's turn mixes two contiguous columns."""
    samples = q.shape[0]
    columns = np.repeat(steps[0, :3, :3].T[:, :, None], samples, axis=2)  # (3 j, 3 i, S)
    position = np.repeat(steps[0, :3, 3][:, None], samples, axis=1)  # (3, S)
    values = np.ascontiguousarray(q.T)
    n_joints = q.shape[1]
    for n in range(n_joints):
        if prismatic[n]:
            position += columns[2] * values[n]
        else:
            cosine, sine = np.cos(values[n]), np.sin(values[n])
            first = columns[0] * cosine
            first += columns[1] * sine
            columns[1] *= cosine
            columns[1] -= columns[0] * sine
            columns[0] = first
        step = steps[n + 1]
        position += (step[:3, 3] @ columns.reshape(3, -1)).reshape(3, samples)
        if n + 1 < n_joints:
            columns = (step[:3, :3].T @ columns.reshape(3, -1)).reshape(3, 3, samples)
    return position.T


class SerialChain(Arm):
    """A spatial serial chain of revolute, continuous and prismatic joints.

    Parameters
    ----------
    joints
        The moving joints, base first (:class:`rtla.arms.urdf.ChainJoint`; origins
        relative to the previous moving joint).
    tip
        ``(4, 4)`` pose of the end-effector in the frame of the last moving joint.
    spec
        The arm spec that rebuilds this chain (``urdf:PATH:BASE:TIP`` or a preset name).
    start
        Default start configuration ``(N,)``; by default 0 for every joint, moved to
        the middle of its range where 0 lies outside the limits.
    name
        A readable name (the robot's).
    source
        ``(urdf_path, base_link, tip_link)`` when the chain was read from a URDF file
        (used to build a MuJoCo model of the same robot).
    limits
        The joint limits; by default position, velocity and effort from the joints
        (their URDF ``<limit>``), no acceleration or jerk limits.

    Examples
    --------
    A two-joint chain built by hand: a base yaw joint, then a 0.5 m link to a pitch
    joint, then a 0.4 m link to the tip.

    >>> from rtla.arms.urdf import ChainJoint
    >>> lift = np.eye(4); lift[2, 3] = 0.5
    >>> yaw = ChainJoint("yaw", "continuous", np.eye(4), np.array([0., 0, 1]), -np.inf, np.inf)
    >>> pitch = ChainJoint("pitch", "revolute", lift, np.array([0., 1, 0]), -2.0, 2.0)
    >>> tip = np.eye(4); tip[0, 3] = 0.4
    >>> arm = SerialChain([yaw, pitch], tip, spec="example")
    >>> arm.forward(np.array([np.pi / 2, 0.0])).round(6)
    array([0. , 0.4, 0.5])
    """

    dim = 3

    def __init__(
        self,
        joints: Sequence[ChainJoint],
        tip: np.ndarray,
        *,
        spec: str,
        start: Sequence[float] | None = None,
        name: str | None = None,
        source: tuple[str, str, str] | None = None,
        limits: JointLimits | None = None,
    ) -> None:
        if not joints:
            raise ConfigurationError("a serial chain needs at least one moving joint")
        self.joints = tuple(joints)
        self.n_joints = len(self.joints)
        self._spec = spec
        self._name = name or spec
        self.source = source
        self.tip = np.asarray(tip, dtype=float).copy()
        self._joint_names = tuple(joint.name for joint in self.joints)
        self.prismatic = np.array([joint.kind == "prismatic" for joint in self.joints])
        if limits is None:
            limits = JointLimits.build(
                self.n_joints,
                position=[[joint.lower, joint.upper] for joint in self.joints],
                velocity=[joint.velocity for joint in self.joints],
                effort=[joint.effort for joint in self.joints],
            )
        elif limits.n_joints != self.n_joints:
            raise ConfigurationError(
                f"limits are for {limits.n_joints} joints, {spec} has {self.n_joints}"
            )
        self._limits = limits
        aligned = [_align_z(joint.axis) for joint in self.joints]
        steps = []
        previous = np.eye(3)
        for joint, align in zip(self.joints, aligned, strict=True):
            step = joint.origin.copy()
            step[:3, :3] = previous.T @ joint.origin[:3, :3] @ align
            step[:3, 3] = previous.T @ joint.origin[:3, 3]
            steps.append(step)
            previous = align
        last = np.asarray(tip, dtype=float).copy()
        last[:3, :3] = previous.T @ last[:3, :3]
        last[:3, 3] = previous.T @ last[:3, 3]
        steps.append(last)
        self._steps = np.stack(steps)  # (N + 1, 4, 4): A_1 .. A_N, A_tip
        self._steps.setflags(write=False)
        self._start = self._resolve_start(start)

    # ------------------------------------------------------------------ geometry
    @property
    def spec(self) -> str:
        """Arm spec understood by :func:`rtla.arm_from_spec`."""
        return self._spec

    @property
    def name(self) -> str:
        """The robot's name (from the URDF or the preset)."""
        return self._name

    @property
    def urdf_source(self) -> tuple[str, str, str] | None:
        """``(urdf_path, base_link, tip_link)`` of the URDF the chain was read from."""
        return self.source

    def same_kinematics(self, other: Arm) -> bool:
        """Same spec, or the same joints, axes, origins, tip and limits (a URDF copied
        into a model folder is the same arm as the file it was copied from)."""
        if self.spec == other.spec:
            return True
        if other.urdf_source is None or other.n_joints != self.n_joints:
            return False
        theirs = other.limits.position
        return bool(
            np.array_equal(self._steps, np.asarray(getattr(other, "_steps", ())))
            and np.array_equal(self.prismatic, np.asarray(getattr(other, "prismatic", ())))
            and np.array_equal(self.limits.position, theirs)
        )

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The URDF names of the moving joints, base first."""
        return self._joint_names

    @property
    def shoulder(self) -> np.ndarray:
        """Position of the first moving joint in W (it never moves), ``(3,)``."""
        return self._steps[0, :3, 3].copy()

    def _travel(self) -> float:
        limits = self.limits.position[self.prismatic]
        if limits.size == 0:
            return 0.0
        return float(np.sum(np.max(np.abs(limits), axis=1)))

    @property
    def reach_from_shoulder(self) -> float:
        """Upper bound on the distance from :attr:`shoulder` to the end-effector (m):
        the sum of the link offsets after the first joint (plus prismatic travel)."""
        offsets = np.linalg.norm(self._steps[1:, :3, 3], axis=-1)
        return float(offsets.sum()) + self._travel()

    @property
    def reach(self) -> float:
        """Upper bound on the distance from the base origin to the end-effector (m)."""
        return float(np.linalg.norm(self.shoulder)) + self.reach_from_shoulder

    def __repr__(self) -> str:
        return f"SerialChain({self.name!r}, joints={list(self.joint_names)!r})"

    def _resolve_start(self, start: Sequence[float] | None) -> np.ndarray:
        if start is None:
            low, high = self.limits.position.T
            bounded = np.isfinite(low) & np.isfinite(high)
            middle = 0.5 * (np.where(bounded, low, 0.0) + np.where(bounded, high, 0.0))
            return np.where((low <= 0.0) & (0.0 <= high), 0.0, middle)
        values = finite_array(start, "start", last_dim=self.n_joints).reshape(-1)
        return values.astype(float)

    def default_start(self) -> np.ndarray:
        """The start configuration used when none is given, shape ``(N,)``."""
        return self._start.copy()

    # ---------------------------------------------------------------- kinematics
    def _sweep(
        self, q: np.ndarray, keep_joints: bool, keep_axes: bool = False
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Tip positions ``(S, 3)`` and, if asked, joint origins and world axes
        ``(S, N, 3)`` each."""
        samples = q.shape[0]
        steps = self._steps
        rotation = np.broadcast_to(steps[0, :3, :3], (samples, 3, 3)).copy()
        position = np.broadcast_to(steps[0, :3, 3], (samples, 3)).copy()
        origins = np.empty((samples, self.n_joints, 3)) if keep_joints else None
        axes = np.empty((samples, self.n_joints, 3)) if keep_axes else None
        for n in range(self.n_joints):
            if origins is not None:
                origins[:, n] = position
            if axes is not None:
                axes[:, n] = rotation[:, :, 2]  # the joint axis is z of its aligned frame
            _move_joint(rotation, position, q[:, n], bool(self.prismatic[n]))
            step = steps[n + 1]
            position += rotation @ step[:3, 3]
            if n + 1 < self.n_joints:
                rotation = (rotation.reshape(-1, 3) @ step[:3, :3]).reshape(samples, 3, 3)
        return position, origins, axes

    def _flat(self, q: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
        q = check_joint_vector(q, self.n_joints, self.name)
        lead = q.shape[:-1]
        return q.reshape(-1, self.n_joints), lead

    def forward(self, q: np.ndarray) -> np.ndarray:
        """End-effector position in W.

        Parameters
        ----------
        q
            Joint positions, shape ``(..., N)``.

        Returns
        -------
        numpy.ndarray
            Positions, shape ``(..., 3)``.
        """
        flat, lead = self._flat(q)
        return np.ascontiguousarray(_tip_positions(self._steps, self.prismatic, flat)).reshape(
            *lead, 3
        )

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Origins of the N moving joints and the end-effector, ``(..., N + 1, 3)``."""
        flat, lead = self._flat(q)
        position, origins, _ = self._sweep(flat, keep_joints=True)
        assert origins is not None
        points = np.concatenate([origins, position[:, None]], axis=1)
        return points.reshape(*lead, self.n_joints + 1, 3)

    def forward_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position ``(..., 3)`` and its Jacobian ``d p / d q`` ``(..., 3, N)``.

        Column n is ``a_n x (p - o_n)`` for a revolute joint (world axis ``a_n``
        through the joint origin ``o_n``) and ``a_n`` for a prismatic one. The
        learner never uses it to move the arm (no inverse kinematics); it is the
        gradient that trains the amortised reach task model on the task cost.
        """
        flat, lead = self._flat(q)
        position, origins, axes = self._sweep(flat, keep_joints=True, keep_axes=True)
        assert origins is not None and axes is not None
        columns = np.cross(axes, position[:, None, :] - origins)
        columns[:, self.prismatic] = axes[:, self.prismatic]
        jacobian = columns.transpose(0, 2, 1)  # (S, 3, N)
        return position.reshape(*lead, 3), jacobian.reshape(*lead, 3, self.n_joints)

    def chain_description(self) -> ChainDescription:
        """The chain with every joint axis turned onto z (the transforms :meth:`forward`
        itself runs through)."""
        return ChainDescription(self._steps, self.prismatic, dim=3)

    def link_frames(self, q: np.ndarray) -> np.ndarray:
        """Poses in W of the N moving links and of the tip, ``(..., N) -> (..., N + 1, 4, 4)``.

        Frame n (< N) is the URDF frame of joint n after its motion (the frame of its
        child link, whose origin is ``joint_positions(q)[..., n, :]``); frame N is the
        tip link's (origin :meth:`forward`). The same recursion as :meth:`_sweep`, in
        the frames whose z is each joint's axis, turned back into the URDF frames.
        """
        flat, lead = self._flat(q)
        samples = flat.shape[0]
        steps = self._steps
        frames = np.zeros((samples, self.n_joints + 1, 4, 4))
        frames[..., 3, 3] = 1.0
        rotation = np.broadcast_to(steps[0, :3, :3], (samples, 3, 3)).copy()
        position = np.broadcast_to(steps[0, :3, 3], (samples, 3)).copy()
        for n, joint in enumerate(self.joints):
            _move_joint(rotation, position, flat[:, n], bool(self.prismatic[n]))
            unaligned = _align_z(joint.axis).T  # aligned frame -> URDF joint frame
            frames[:, n, :3, :3] = (rotation.reshape(-1, 3) @ unaligned).reshape(samples, 3, 3)
            frames[:, n, :3, 3] = position
            step = steps[n + 1]
            position += rotation @ step[:3, 3]
            rotation = (rotation.reshape(-1, 3) @ step[:3, :3]).reshape(samples, 3, 3)
        frames[:, -1, :3, :3] = rotation
        frames[:, -1, :3, 3] = position
        return frames.reshape(*lead, self.n_joints + 1, 4, 4)

    def distance_outside(self, goal: np.ndarray) -> np.ndarray:
        """A lower bound on how far ``goal`` (``(..., 3)``) lies outside the reachable
        set: its distance beyond the sphere of radius :attr:`reach_from_shoulder`
        around :attr:`shoulder` (0 inside; a goal inside may still be unreachable)."""
        distance = np.linalg.norm(np.asarray(goal, dtype=float) - self.shoulder, axis=-1)
        return np.maximum(0.0, distance - self.reach_from_shoulder)


__all__ = ["SerialChain"]
