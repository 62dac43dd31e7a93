"""PI^BB: policy improvement with black-box optimisation, as an ask/tell optimiser.

Per update (Stulp & Sigaud 2013; Stulp & Oudeyer 2018, sec. 3.1.4):

1. sample K parameter vectors ``theta_k ~ N(mean, Sigma)`` (the first one is the
   mean itself when ``include_mean``);
2. normalise the K costs to ``[0, 1]`` and map them to weights
   ``w_k = exp(-h c_k) / sum_j exp(-h c_j)`` (eliteness h; equal costs give equal
   weights);
3. ``mean' = sum_k w_k theta_k`` (reward-weighted averaging);
4. ``Sigma' = sum_k w_k (theta_k - mean)(theta_k - mean)^T`` around the *previous*
   mean (covariance adaptation), or ``Sigma' = decay Sigma``, or ``Sigma' = Sigma``;
5. bound the eigenvalues of every covariance block to
   ``[max(min_eigenvalue, min_relative_eigenvalue * largest), max_eigenvalue]``.

Every array carries a leading task axis, so many independent tasks are optimised
at once (shape ``(G, K, B, N)``). A task's parameters ``theta`` have shape ``(B, N)``;
the covariance is structured per joint: ``"diagonal"`` (a diagonal B x B covariance per
joint, as in the PDFF study), ``"per_joint"`` (a full B x B block per joint) or
``"full"`` (one BN x BN matrix; the relative bound then uses the largest eigenvalue
over all joints). The exploration magnitude of joint n is the largest eigenvalue of
its B x B block.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rtla.errors import ConfigurationError
from rtla.pibb_settings import COVARIANCE_STRUCTURES, COVARIANCE_UPDATES, PIBBSettings


def cost_weights(costs: np.ndarray, eliteness: float) -> np.ndarray:
    """Map costs ``(..., K)`` to weights summing to 1 over the last axis.

    Costs are normalised to ``[0, 1]`` per row; ``w = exp(-h c)``. A row of equal
    costs gets equal weights.
    """
    # the ufuncs' own reductions: the same sums as ndarray.min/max/sum, less call
    # overhead; in place on one temporary (this runs every update)
    low = np.minimum.reduce(costs, axis=-1, keepdims=True)
    span = np.maximum.reduce(costs, axis=-1, keepdims=True)
    span -= low
    weights = np.subtract(costs, low, dtype=float)
    # a row of equal costs is all zeros here, and stays so
    if span.size == 1:  # one task: one test in Python instead of a masked division
        if span.item() > 0:
            weights /= span
    else:
        np.divide(weights, span, out=weights, where=span > 0)
    weights *= -eliteness
    np.exp(weights, out=weights)
    weights /= np.add.reduce(weights, axis=-1, keepdims=True)
    return weights


class PIBB:
    """PI^BB over a batch of G independent tasks, ask/tell style.

    Parameters
    ----------
    mean
        Initial parameters, shape ``(B, N)`` for one task or ``(G, B, N)``.
    settings
        :class:`PIBBSettings`; keyword arguments build one if omitted.
    seed
        Seed or :class:`numpy.random.Generator` for the samples.
    covariance
        Optional initial covariance blocks in the layout of :attr:`covariance`;
        ``settings.initial_covariance * I`` by default. A string (``"adapt"``,
        ``"decay"``, ``"fixed"``) is the setting of that name, so that
        ``PIBB(mean, covariance="decay")`` works like the other keyword settings.

    Examples
    --------
    >>> optimiser = PIBB(np.zeros((3, 2)), seed=0)
    >>> samples = optimiser.ask()          # (K, B, N) = (20, 3, 2)
    >>> optimiser.tell((samples ** 2).sum(axis=(-1, -2)))
    >>> optimiser.mean.shape
    (3, 2)
    """

    def __init__(
        self,
        mean: np.ndarray,
        settings: PIBBSettings | None = None,
        seed: int | np.random.Generator | None = None,
        covariance: np.ndarray | str | None = None,
        **kwargs: Any,
    ) -> None:
        if isinstance(covariance, str):
            # ``covariance="adapt" | "decay" | "fixed"`` is the setting of that name,
            # not an initial covariance array.
            kwargs["covariance"], covariance = covariance, None
        if settings is not None and kwargs:
            raise ConfigurationError("give either settings= or keyword settings, not both")
        self.settings = settings if settings is not None else PIBBSettings.from_kwargs(**kwargs)
        mean = np.asarray(mean, dtype=float)
        if mean.ndim not in (2, 3):
            raise ConfigurationError(f"mean must have shape (B, N) or (G, B, N), got {mean.shape}")
        self.single = mean.ndim == 2
        mean = mean[None] if self.single else mean
        self.n_tasks, self.n_basis, self.n_joints = mean.shape
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        # Internal layout: joint-major parameter groups, (G, groups, group_size).
        if self.settings.structure == "full":
            self._groups, self._size = 1, self.n_basis * self.n_joints
        else:
            self._groups, self._size = self.n_joints, self.n_basis
        # A copy always: the optimiser updates its mean in place, and a transpose of a
        # (G, 1, N) mean is contiguous already, so ascontiguousarray would alias it.
        self._mean = np.array(mean.transpose(0, 2, 1), order="C").reshape(
            self.n_tasks, self._groups, self._size
        )
        self._diagonal = self.settings.structure == "diagonal"
        if covariance is None:
            block = self.settings.initial_covariance
            if self._diagonal:
                covariance = np.full((self.n_tasks, self._groups, self._size), block)
            else:
                covariance = np.broadcast_to(
                    block * np.eye(self._size), (self.n_tasks, self._groups, self._size, self._size)
                ).copy()
        self._set_covariance(np.asarray(covariance, dtype=float))
        self.updates_done = np.zeros(self.n_tasks, dtype=int)
        self.active = np.ones(self.n_tasks, dtype=bool)
        # (task index, offsets, and for a diagonal covariance the (2, ...) buffer of the
        # offsets and their squares, which tell() weights in one pass)
        self._pending: tuple[np.ndarray, np.ndarray, np.ndarray | None] | None = None

    # ------------------------------------------------------------------ views
    def _to_theta(self, internal: np.ndarray) -> np.ndarray:
        """(..., groups, size) -> (..., B, N)."""
        if self._groups == self.n_joints:  # (..., N, B) already
            return internal.swapaxes(-1, -2)
        lead = internal.shape[:-2]
        return internal.reshape(*lead, self.n_joints, self.n_basis).swapaxes(-1, -2)

    def _from_theta(self, theta: np.ndarray) -> np.ndarray:
        lead = theta.shape[:-2]
        return theta.swapaxes(-1, -2).reshape(*lead, self._groups, self._size)

    @property
    def mean(self) -> np.ndarray:
        """Current mean, ``(B, N)`` or ``(G, B, N)``."""
        theta = self._to_theta(self._mean)
        return theta[0] if self.single else theta

    def task_means(self, index: Any = slice(None)) -> np.ndarray:
        """The current means of the tasks ``index`` selects, ``(..., B, N)`` (a view)."""
        return self._to_theta(self._mean[index])

    @property
    def covariance(self) -> np.ndarray:
        """Covariance blocks: ``(G, N, B)`` variances (diagonal), ``(G, N, B, B)``
        (per_joint) or ``(G, 1, BN, BN)`` (full, joint-major order)."""
        return self._covariance

    def exploration(self) -> np.ndarray:
        """Largest eigenvalue of each joint's B x B covariance block, ``(G, N)``
        (``(N,)`` for a single task)."""
        if self._diagonal:
            magnitude = np.maximum.reduce(self._covariance, axis=-1)
        elif self.settings.structure == "per_joint":
            magnitude = self._eigenvalues.max(axis=-1)
        else:
            b = self.n_basis
            full = self._covariance[:, 0]
            blocks = np.stack(
                [full[:, n * b : (n + 1) * b, n * b : (n + 1) * b] for n in range(self.n_joints)],
                axis=1,
            )
            magnitude = np.linalg.eigvalsh(blocks).max(axis=-1)
        return magnitude[0] if self.single else magnitude

    # ---------------------------------------------------------------- bounds
    def _floor(self, updates: np.ndarray | None) -> float | np.ndarray:
        """The absolute eigenvalue floor of tasks after ``updates`` updates ``(G,)``:
        ``min_eigenvalue``, or its log-linear decay towards ``final_min_eigenvalue``,
        ``(G, 1, 1)``."""
        s = self.settings
        if s.final_min_eigenvalue is None or updates is None or s.updates == 0:
            return s.min_eigenvalue
        if s.min_eigenvalue == 0:
            return 0.0
        fraction = np.minimum(np.asarray(updates, dtype=float) / s.updates, 1.0)
        ratio = s.final_min_eigenvalue / s.min_eigenvalue
        floor = np.minimum(s.min_eigenvalue * ratio**fraction, s.max_eigenvalue)
        return floor[:, None, None]

    def _updates_after(self, where: Any) -> np.ndarray | None:
        """The update counts of tasks ``where`` after this update, for :meth:`_floor`
        (``None`` when the floor does not depend on them)."""
        if self.settings.final_min_eigenvalue is None:
            return None
        return self.updates_done[where] + 1

    def _set_covariance(
        self, covariance: np.ndarray, index: Any = slice(None), updates: np.ndarray | None = None
    ) -> None:
        s = self.settings
        floor = self._floor(updates)
        if self._diagonal:
            # = np.clip(covariance, low, max_eigenvalue) without its wrappers (this runs
            # every update): the ceiling first, so that a block's largest value is its
            # top eigenvalue; then the floor, which is <= the ceiling
            bounded = np.minimum(covariance, s.max_eigenvalue)
            low = np.maximum.reduce(bounded, axis=-1, keepdims=True)
            low *= s.min_relative_eigenvalue
            np.maximum(low, floor, out=low)
            np.maximum(bounded, low, out=bounded)
            if isinstance(index, slice):
                self._covariance = bounded
                self._factor = np.sqrt(bounded)
            else:
                self._covariance[index] = bounded
                self._factor[index] = np.sqrt(bounded)
            return
        covariance = 0.5 * (covariance + covariance.swapaxes(-1, -2))
        values, vectors = np.linalg.eigh(covariance)
        top = np.minimum(values.max(axis=-1, keepdims=True), s.max_eigenvalue)
        low = np.maximum(floor, s.min_relative_eigenvalue * top)
        values = np.clip(values, low, s.max_eigenvalue)
        bounded = (vectors * values[..., None, :]) @ vectors.swapaxes(-1, -2)
        factor = vectors * np.sqrt(values)[..., None, :]
        if isinstance(index, slice):
            self._covariance, self._factor, self._eigenvalues = bounded, factor, values
        else:
            self._covariance[index] = bounded
            self._factor[index] = factor
            self._eigenvalues[index] = values

    # -------------------------------------------------------------- ask/tell
    def ask(self) -> np.ndarray:
        """Samples for the next update of the active tasks.

        Returns
        -------
        numpy.ndarray
            ``(K, B, N)`` for a single task, ``(G_active, K, B, N)`` for a batch, with
            ``G_active = active.sum()``, tasks in index order.
        """
        index = self.active.nonzero()[0]
        k = self.settings.rollouts
        every = index.size == self.n_tasks  # no fancy-indexed copies then
        factor = self._factor if every else self._factor[index]
        mean = self._mean if every else self._mean[index]
        shape = (index.size, k, self._groups, self._size)
        pair = None
        if self._diagonal:
            pair = np.empty((2, *shape))  # the offsets, then room for their squares
            offsets = self.rng.standard_normal(shape, out=pair[0])
            offsets *= factor[:, None]
        else:
            offsets = np.einsum("gqij,gkqj->gkqi", factor, self.rng.standard_normal(shape))
        if self.settings.include_mean:
            offsets[:, 0] = 0.0
        samples = mean[:, None] + offsets
        self._pending = (index, offsets, pair)
        thetas = self._to_theta(samples)
        return thetas[0] if self.single else thetas

    def tell(self, costs: np.ndarray, *, keep: np.ndarray | None = None) -> None:
        """Update mean and covariance of the tasks sampled by the last :meth:`ask`.

        Parameters
        ----------
        costs
            Cost of each sample, ``(K,)`` for a single task or ``(G_active, K)``.
        keep
            Optional boolean mask over the asked tasks: only those are updated (the
            others keep their distribution, e.g. because they just stopped).
        """
        if self._pending is None:
            raise RuntimeError("tell() needs a preceding ask()")
        index, offsets, pair = self._pending
        self._pending = None
        costs = np.asarray(costs, dtype=float).reshape(index.size, self.settings.rollouts)
        # a finite sum has finite terms (NaN and inf propagate); only an overflowing sum
        # of finite costs needs the elementwise test
        if not math.isfinite(np.add.reduce(costs, axis=None)) and not np.isfinite(costs).all():
            raise ValueError("costs must be finite")
        if keep is not None:
            keep = np.asarray(keep, dtype=bool)
            if not keep.all():  # no fancy-indexed copies when every asked task is kept
                index, offsets, costs = index[keep], offsets[keep], costs[keep]
                pair = None if pair is None else pair[:, keep]
        if index.size == 0:
            return
        # Every task asked and kept: a slice, so no fancy-indexed copy of mean/covariance.
        where = slice(None) if index.size == self.n_tasks else index
        weights = cost_weights(costs, self.settings.eliteness)
        mode = self.settings.covariance
        updated = None
        if mode == "adapt" and pair is not None:  # diagonal: mean and variances at once
            np.square(pair[0], out=pair[1])
            step, updated = np.einsum("gk,pgkqi->pgqi", weights, pair)
        else:
            step = np.einsum("gk,gkqi->gqi", weights, offsets)
        if isinstance(where, slice):  # in place, without writing the view back
            self._mean += step
        else:
            self._mean[where] += step
        if mode == "adapt":
            if updated is None:
                updated = np.einsum("gk,gkqi,gkqj->gqij", weights, offsets, offsets)
            self._set_covariance(updated, where, self._updates_after(where))
        elif mode == "decay":
            self._set_covariance(
                self._covariance[where] * self.settings.decay, where, self._updates_after(where)
            )
        if isinstance(where, slice):
            self.updates_done += 1
        else:
            self.updates_done[where] += 1

    def continue_from(self, sources: np.ndarray) -> None:
        """Let every task ``t`` continue from the mean and covariance of task
        ``sources[t]`` (``(G,)`` indices; each keeps its own update count and activity),
        e.g. all restarts of a goal from its best candidate."""
        sources = np.asarray(sources)
        if sources.shape != (self.n_tasks,):
            raise ConfigurationError(
                f"sources must name one task per task, shape ({self.n_tasks},), got {sources.shape}"
            )
        self._mean = self._mean[sources]
        self._covariance = self._covariance[sources]
        self._factor = self._factor[sources]
        if not self._diagonal:
            self._eigenvalues = self._eigenvalues[sources]
        self._pending = None

    def stop(self, mask: np.ndarray) -> None:
        """Deactivate tasks (boolean mask or indices over all G tasks)."""
        self.active[mask] = False

    # ------------------------------------------------------------------ state
    def state(self) -> dict[str, Any]:
        """Plain-data state (arrays and the generator state) for saving/resuming."""
        state = {
            "mean": self.mean.copy(),
            "covariance": self._covariance.copy(),
            # The sampling factor is kept as is: re-deriving it from the covariance can
            # pick another eigenbasis (clipped eigenvalues are degenerate), which would
            # draw different samples after resuming.
            "factor": self._factor.copy(),
            "updates_done": self.updates_done.copy(),
            "active": self.active.copy(),
            "rng": self.rng.bit_generator.state,
            "settings": self.settings.to_dict(),
        }
        if not self._diagonal:
            state["eigenvalues"] = self._eigenvalues.copy()
        return state

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> PIBB:
        """Rebuild an optimiser saved with :meth:`state`."""
        settings = PIBBSettings(**state["settings"])
        rng = np.random.default_rng()
        rng.bit_generator.state = state["rng"]
        optimiser = cls(state["mean"], settings=settings, seed=rng, covariance=state["covariance"])
        if "factor" in state:
            optimiser._covariance = np.array(state["covariance"], dtype=float)
            optimiser._factor = np.array(state["factor"], dtype=float)
            if "eigenvalues" in state:
                optimiser._eigenvalues = np.array(state["eigenvalues"], dtype=float)
        optimiser.updates_done = np.asarray(state["updates_done"]).copy()
        optimiser.active = np.asarray(state["active"]).copy()
        return optimiser


__all__ = ["COVARIANCE_STRUCTURES", "COVARIANCE_UPDATES", "PIBB", "PIBBSettings", "cost_weights"]
