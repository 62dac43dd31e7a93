"""Roll-outs: execute a reach policy from a start configuration for the duration T."""

from rtla.rollout.base import Rollout, Trajectory
from rtla.rollout.kinematic import ClosedFormRollout, SteppedRollout

__all__ = ["ClosedFormRollout", "Rollout", "SteppedRollout", "Trajectory"]
