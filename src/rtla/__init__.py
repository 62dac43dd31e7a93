"""rtla: the Reach Task Learning Algorithm.

A robot arm learns to reach points of its workspace without inverse kinematics:
open-loop acceleration policies (normalised Gaussian basis functions), optimised
with PI^BB on reach, comfort and acceleration costs, generalised over the
workspace by goal babbling and a reach task model.
"""

# First: when this process is the rtla program, a signal during the rest of the
# start-up is one line and exit 128+N (rtla._startup; a library import changes nothing).
from rtla import _startup  # noqa: F401  isort: skip
from rtla.arms import Arm, JointLimits, PlanarArm, arm_from_spec
from rtla.cost import CostWeights
from rtla.errors import ConfigurationError
from rtla.pibb import PIBB, PIBBSettings
from rtla.policy import RBFBasis
from rtla.rollout import ClosedFormRollout, SteppedRollout, Trajectory
from rtla.solve import SolveResult, solve
from rtla.task import ReachSettings, ReachTask

__version__ = "0.1.0"

__all__ = [
    "PIBB",
    "Arm",
    "ClosedFormRollout",
    "ConfigurationError",
    "CostWeights",
    "JointLimits",
    "PIBBSettings",
    "PlanarArm",
    "RBFBasis",
    "ReachSettings",
    "ReachTask",
    "SolveResult",
    "SteppedRollout",
    "Trajectory",
    "__version__",
    "arm_from_spec",
    "solve",
]
