"""Training the amortised model through PyTorch's autograd (the ``autodiff`` extra).

Imported only when ``AmortisedSettings(trainer="torch")`` trains a model: the core,
prediction and model files never need torch. :mod:`~.kinematics` (forward kinematics of
any arm in torch), :mod:`~.cost` (the task cost written once) and :mod:`~.trainer`
(:class:`TorchStepper`, the gradient steps inside :func:`rtla.rtm.amortised.training.train`).
"""

from rtla.rtm.amortised.autodiff.cost import TorchCost
from rtla.rtm.amortised.autodiff.kinematics import TorchKinematics
from rtla.rtm.amortised.autodiff.trainer import TorchStepper

__all__ = ["TorchCost", "TorchKinematics", "TorchStepper"]
