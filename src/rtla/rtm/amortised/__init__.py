"""A reach task model trained on the task cost itself (amortised optimisation).

Instead of regressing on independently optimised examples (which are not a smooth
function of the goal: infinitely many acceleration profiles reach the same point, and
PI^BB leaves the redundant directions wherever its covariance collapsed), this model is
a small multi-layer perceptron ``f(goal, start) -> theta`` trained by gradient descent
*through the closed-form cost* of eq. 1-3 on freshly sampled goals (and starts):

    minimise  E_{goal, start} [ min_h J(theta_h(goal, start); goal, start) ]

The kinematic closed form makes this cheap and exact: ``q(T) = q0 + theta^T h`` is
linear in theta, the acceleration cost is a quadratic form and the arm's forward
kinematics comes with its Jacobian, so one training step is a handful of matrix
products (pure numpy, hand-written backpropagation, float32).

Two ingredients matter:

* **Final posture + minimum-effort profile** (``output="posture"``, the default). For
  a fixed final configuration ``q(T)`` the acceleration cost is minimised, joint by
  joint, by ``theta_n = (q_n(T) - q0_n) v`` with ``v = Gram^{-1} h / (h^T Gram^{-1} h)``,
  so the optimum of eq. 3 always lies on that N-dimensional family. The network
  predicts final postures and theta follows in closed form for the *actual* start;
  ``output="theta"`` predicts the B x N matrix directly (the prototype's form; for a
  cost without a joint-limit term).
* **Several heads** (``heads``), each a candidate posture. Training uses a soft min
  over heads that anneals into a hard min, so the heads specialise on branches
  (elbow up/down, which way a joint wraps); at query time a roll-out check (the
  closed-form cost of every head, no inverse kinematics) picks the cheapest.

Prediction needs only numpy; a trained model is a few weight matrices (``arrays()``)
plus plain-data settings (``config()``); save it with :func:`rtla.rtm.save_model`.
Training computes its gradients by hand in numpy (``trainer="numpy"``, the default) or
by PyTorch's autograd through the same cost (``trainer="torch"``, the ``autodiff``
extra, :mod:`rtla.rtm.amortised.autodiff`, which also trains on the kinetic-limit and
rest terms); the model is the same either way.

Modules: :mod:`~rtla.rtm.amortised.settings` (:class:`AmortisedSettings`),
:mod:`~rtla.rtm.amortised.costs` (the closed-form cost and its gradients),
:mod:`~rtla.rtm.amortised.network` (MLP, Adam, learning-rate schedule),
:mod:`~rtla.rtm.amortised.model` (:class:`AmortisedRTM`, registered as ``"amortised"``),
:mod:`~rtla.rtm.amortised.training` (the fit loop) and
:mod:`~rtla.rtm.amortised.polish` (:func:`gauss_newton_polish`).
"""

from rtla.rtm.amortised.model import PREDICT_CHUNK, AmortisedRTM
from rtla.rtm.amortised.polish import gauss_newton_polish
from rtla.rtm.amortised.settings import OUTPUTS, START_MODES, TRAINERS, AmortisedSettings
from rtla.rtm.amortised.training import GOAL_POOL, TrainProgress

__all__ = [
    "GOAL_POOL",
    "OUTPUTS",
    "PREDICT_CHUNK",
    "START_MODES",
    "TRAINERS",
    "AmortisedRTM",
    "AmortisedSettings",
    "TrainProgress",
    "gauss_newton_polish",
]
