"""Arm models: batched forward kinematics and the arm-spec parser."""

from rtla.arms.base import Arm
from rtla.arms.planar import PlanarArm
from rtla.arms.presets import PLANAR_PRESETS, arm_from_spec

__all__ = ["PLANAR_PRESETS", "Arm", "PlanarArm", "arm_from_spec"]
