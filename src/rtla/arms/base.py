"""The interface every arm model implements.

An arm is a kinematic model: forward kinematics from joint angles to the
end-effector position in the world frame W, batched over leading axes. Nothing
else about the robot (inverse kinematics, Jacobians) is needed by the learning
algorithm, in keeping with the specification (sec. 2).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Arm(Protocol):
    """Kinematic arm model.

    Attributes
    ----------
    n_joints : int
        Number of actuated joints N.
    dim : int
        Dimension p of the workspace (2 for planar arms, 3 for spatial ones).
    reach : float
        Largest distance from the base to the end-effector, in metres.
    spec : str
        The arm spec that rebuilds this arm with :func:`rtla.arm_from_spec`.
    """

    n_joints: int
    dim: int

    @property
    def reach(self) -> float: ...

    @property
    def spec(self) -> str: ...

    def forward(self, q: np.ndarray) -> np.ndarray:
        """End-effector position, ``(..., N) -> (..., p)``."""
        ...

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Positions of the base, every joint and the end-effector, ``(..., N+1, p)``."""
        ...

    def default_start(self) -> np.ndarray:
        """The start configuration used when none is given, shape ``(N,)``."""
        ...

    def distance_outside(self, goal: np.ndarray) -> np.ndarray:
        """How far ``goal`` (``(..., p)``) lies outside the reachable set, 0 inside."""
        ...
