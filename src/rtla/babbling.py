"""Goal babbling over the reachable space (spec sec. 6): choose goals, solve, store.

A run solves ``goals`` reach tasks in deterministic *chunks* of ``chunk_size`` tasks;
every chunk is one batched :func:`rtla.solve` call (per-task early stopping on a cost
plateau by default) and is written to the :class:`rtla.store.BabbleStore` as soon
as it is solved. Chunk ``c`` draws its goals, starts, PI^BB samples and hindsight
roll-outs from ``SeedSequence(seed, spawn_key=(c,))``, so the store depends only on
the run configuration -- not on the backend, the number of workers or the order in
which chunks finish -- and ``--resume`` recomputes exactly the missing chunks.

Strategies (``strategy``):

``random``
    Goals uniform by area over the reachable set; every task from scratch.
``competence``
    Goals where the current model is worst or improving most, in the spirit of
    SAGG-RIAC (Baranes & Oudeyer 2013): the reachable set is split into equal-area
    regions (:class:`rtla.sampling.Regions`); each region's interest is its current
    one-shot error on probe goals plus the absolute change of that error since the
    previous round; a region is chosen with probability proportional to its
    interest (mixed with 20 % uniform), then a goal uniform inside it.
``bootstrap``
    Goals uniform, but each task starts from the current model's prediction
    instead of zeros (exploring around the current inverse estimate, as in goal
    babbling of Rolf, Steil & Gienger 2010).

"Current model" means the nearest-neighbour model of all chunks of the previous
*rounds* (``round_chunks`` chunks per round): the chunks of one round run in
parallel and never see each other, which keeps the result independent of timing.

Hindsight: every roll-out reaches *some* point and is a solved example for reaching
that point. The store keeps each task's final mean with its reached point, and
``hindsight`` extra exploration roll-outs per task around the final mean (drawn like
PI^BB samples, with the initial covariance) with their reached points.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from rtla._validate import choice, integer
from rtla.arms import arm_from_spec
from rtla.arms.base import Arm
from rtla.errors import ConfigurationError
from rtla.parallel import make_backend
from rtla.pibb import PIBBSettings
from rtla.rtm.base import ReachTaskModel
from rtla.rtm.nearest import NearestNeighbourRTM
from rtla.sampling import DEFAULT_START_RANGE, Regions, sample_goals, sample_starts
from rtla.solve import solve
from rtla.store import STORE_NAME, BabbleStore
from rtla.task import ReachSettings, ReachTask

STRATEGIES = ("random", "competence", "bootstrap")

#: PI^BB settings of babbling: rtla's defaults, stopping each task on a cost plateau.
DEFAULT_BABBLE_PIBB: dict[str, Any] = {"updates": 100, "plateau_updates": 20}

#: spawn keys of the probe goals (beyond any chunk index).
_CURVE_PROBES = 2**31 - 1
_STEER_PROBES = 2**31 - 2

#: Called after each written chunk with (tasks done, tasks total).
BabbleProgress = Callable[[int, int], None]

#: Reach task models ``rtla babble --model`` can write; the first is the default.
MODELS = ("amortised", "nearest", "local_linear")
DEFAULT_MODEL = MODELS[0]


@dataclass(frozen=True)
class BabbleConfig:
    """Everything that determines a babbling run's store (not how it is executed).

    Parameters
    ----------
    arm
        Arm spec.
    goals
        Number of tasks to solve.
    strategy
        ``random``, ``competence`` or ``bootstrap``.
    seed
        Seed of the run.
    vary_start
        Sample a start per task from ``start_range`` (else the arm's default start).
    start_range
        ``(low, high)`` for every joint (rad).
    chunk_size
        Tasks per batched solve (and per store transaction).
    round_chunks
        Chunks per round: the model steering a round is fitted on earlier rounds.
    hindsight
        Extra exploration roll-outs stored per task.
    regions
        ``(rings, sectors)`` of the competence grid.
    probes
        Probe goals for the competence estimate and the learning curve.
    reach_settings
        Fields of :class:`rtla.ReachSettings`.
    pibb_settings
        Fields of :class:`rtla.PIBBSettings` (default: :data:`DEFAULT_BABBLE_PIBB`).
    """

    arm: str
    goals: int
    strategy: str = "random"
    seed: int = 0
    vary_start: bool = False
    start_range: tuple[float, float] = DEFAULT_START_RANGE
    chunk_size: int = 250
    round_chunks: int = 4
    hindsight: int = 4
    regions: tuple[int, int] = (4, 8)
    probes: int = 512
    reach_settings: dict[str, Any] = field(default_factory=dict)
    pibb_settings: dict[str, Any] = field(default_factory=lambda: dict(DEFAULT_BABBLE_PIBB))

    def __post_init__(self) -> None:
        arm_from_spec(self.arm)
        integer(self.goals, "goals (number of babbling tasks)", minimum=1)
        choice(self.strategy, "strategy", STRATEGIES)
        integer(self.seed, "seed", minimum=0)
        integer(self.chunk_size, "chunk_size", minimum=1)
        integer(self.round_chunks, "round_chunks", minimum=1)
        integer(self.hindsight, "hindsight", minimum=0)
        integer(self.probes, "probes", minimum=1)
        low, high = (float(v) for v in self.start_range)
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise ConfigurationError(
                f"start range must be finite with low <= high, got {self.start_range}"
            )
        object.__setattr__(self, "start_range", (low, high))
        object.__setattr__(self, "regions", tuple(int(v) for v in self.regions))
        self.reach()
        self.pibb()

    def reach(self) -> ReachSettings:
        """The reach settings of the run."""
        return ReachSettings.from_kwargs(**self.reach_settings)

    def pibb(self) -> PIBBSettings:
        """The PI^BB settings of the run."""
        return PIBBSettings.from_kwargs(**self.pibb_settings)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (what the store's ``run`` meta records)."""
        data = asdict(self)
        data["start_range"] = list(self.start_range)
        data["regions"] = list(self.regions)
        data["reach_settings"] = self.reach().to_dict()
        data["pibb_settings"] = self.pibb().to_dict()
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> BabbleConfig:
        """Rebuild from :meth:`to_dict` (extra keys are ignored)."""
        known = {f.name for f in fields(cls)}
        values = {k: v for k, v in data.items() if k in known}
        values["start_range"] = tuple(values.get("start_range", DEFAULT_START_RANGE))
        values["regions"] = tuple(values.get("regions", (4, 8)))
        return cls(**values)

    @property
    def n_chunks(self) -> int:
        """Number of chunks."""
        return math.ceil(self.goals / self.chunk_size)

    def chunk_tasks(self, chunk: int) -> int:
        """Number of tasks of ``chunk`` (the last one may be short)."""
        return min(self.chunk_size, self.goals - chunk * self.chunk_size)


def chunk_seeds(seed: int, chunk: int) -> list[np.random.SeedSequence]:
    """Independent seed sequences of a chunk: (selection, solving, hindsight)."""
    return np.random.SeedSequence(seed, spawn_key=(chunk,)).spawn(3)


# ------------------------------------------------------------------ worker side
def solve_chunk(payload: dict[str, Any]) -> dict[str, Any]:
    """Solve one chunk of tasks (runs in a worker; plain data in, plain data out)."""
    started = time.perf_counter()
    arm = arm_from_spec(payload["arm"])
    settings = ReachSettings(**{**payload["reach_settings"], "allow_unreachable": True})
    pibb = PIBBSettings(**payload["pibb_settings"])
    goals, starts = payload["goals"], payload["starts"]
    task = ReachTask(arm, goals, starts, settings=settings)
    _, solving, hindsight_seed = chunk_seeds(payload["seed"], payload["chunk"])
    result = solve(
        task,
        seed=np.random.default_rng(solving),
        initial_theta=payload.get("initial_thetas"),
        settings=pibb,
    )
    out = {
        "chunk": payload["chunk"],
        "goals": goals,
        "starts": starts,
        "thetas": result.theta,
        "reached": result.final_position,
        "final_q": result.final_configuration,
        "cost": result.cost,
        "distance": result.final_distance,
        "success": result.final_distance < task.radius,
        "updates": result.updates,
    }
    extra = int(payload.get("hindsight", 0))
    if extra:
        rng = np.random.default_rng(hindsight_seed)
        noise = rng.standard_normal((len(goals), extra, *task.theta_shape))
        samples = result.theta[:, None] + np.sqrt(pibb.initial_covariance) * noise
        reached = task.evaluate(samples)["final_position"]
        out["hindsight_points"] = reached.reshape(-1, arm.dim)
        out["hindsight_starts"] = np.repeat(starts, extra, axis=0)
        out["hindsight_thetas"] = samples.reshape(-1, *task.theta_shape)
    out["wall_time_s"] = time.perf_counter() - started
    return out


# ------------------------------------------------------------------ driver side
def examples_from_store(
    store: BabbleStore, before_chunk: int | None = None
) -> dict[str, np.ndarray]:
    """Training examples (points, starts, thetas) of a store: every task's final mean
    with its reached point, then the hindsight roll-outs."""
    tasks = store.tasks(before_chunk)
    extra = store.hindsight(before_chunk)
    return {
        "points": np.concatenate([tasks["reached"], extra["points"]]),
        "starts": np.concatenate([tasks["start"], extra["starts"]]),
        "thetas": np.concatenate([tasks["theta"], extra["thetas"]]),
        "n_tasks": np.array(len(tasks["goal"])),
    }


def fit_nearest(
    arm: Arm, settings: ReachSettings, examples: dict[str, np.ndarray]
) -> NearestNeighbourRTM | None:
    """A nearest-neighbour model of ``examples`` (None when there are none)."""
    if len(examples["points"]) == 0:
        return None
    return NearestNeighbourRTM(arm, settings).fit(
        examples["points"], examples["starts"], examples["thetas"]
    )


def fit_model(
    kind: str,
    arm: Arm,
    settings: ReachSettings,
    examples: dict[str, np.ndarray],
    config: BabbleConfig,
    *,
    train_steps: int | None = None,
    progress: Callable[[int, int, dict[str, float]], None] | None = None,
) -> ReachTaskModel:
    """The reach task model ``kind`` (:data:`MODELS`) for a babbling run."""
    if kind == "amortised":
        from rtla.rtm.amortised import AmortisedRTM

        low, high = config.start_range
        training: dict[str, Any] = {
            "start_mode": "varying" if config.vary_start else "fixed",
            "start_range": max(abs(low), abs(high)),
        }
        if train_steps is not None:
            training["steps"] = train_steps
        return AmortisedRTM(arm, settings, **training).fit(seed=config.seed, progress=progress)
    if len(examples["points"]) == 0:
        raise ConfigurationError("no babbled examples to fit a model to")
    if kind == "local_linear":
        from rtla.rtm.local_linear import LocalLinearRTM

        return LocalLinearRTM(arm, settings).fit(
            examples["points"], examples["starts"], examples["thetas"]
        )
    return NearestNeighbourRTM(arm, settings).fit(
        examples["points"], examples["starts"], examples["thetas"]
    )


def babbled_validation(model: ReachTaskModel, tasks: dict[str, np.ndarray]) -> dict[str, float]:
    """One-shot success of ``model`` on the babbled goals (for a model not fitted to them,
    a validation set; for one fitted to them, its training error)."""
    if len(tasks["goal"]) == 0:
        return {}
    task = model.task(tasks["goal"], tasks["start"])
    outcome = task.evaluate(model.predict(tasks["goal"], tasks["start"]))
    return {
        "model_success_on_babbled_goals": float(np.mean(outcome["distance"] < task.radius)),
        "model_median_distance_on_babbled_goals_m": float(np.median(outcome["distance"])),
    }


def probe_set(config: BabbleConfig, arm: Arm, key: int) -> tuple[np.ndarray, np.ndarray]:
    """Probe goals and starts, uniform over the reachable set (seeded by ``key``)."""
    rng = np.random.default_rng(np.random.SeedSequence(config.seed, spawn_key=(key,)))
    goals = sample_goals(arm, config.probes, rng)
    if config.vary_start:
        starts = sample_starts(arm, config.probes, rng, config.start_range)
    else:
        starts = np.broadcast_to(arm.default_start(), (config.probes, arm.n_joints)).copy()
    return goals, starts


def one_shot_distance(
    model: NearestNeighbourRTM, goals: np.ndarray, starts: np.ndarray
) -> np.ndarray:
    """Final distance (m) of the model's predictions, without refinement."""
    task = model.task(goals, starts, allow_unreachable=True)
    return task.evaluate(model.predict(goals, starts))["distance"]


class Babbler:
    """Chooses the tasks of each chunk for a run (driver side, deterministic)."""

    def __init__(self, config: BabbleConfig) -> None:
        self.config = config
        self.arm = arm_from_spec(config.arm)
        self.settings = config.reach()
        self.regions = Regions(
            self.arm,
            *config.regions,
            rng=np.random.default_rng(
                np.random.SeedSequence(config.seed, spawn_key=(_STEER_PROBES - 1,))
            ),
        )
        self._steer = probe_set(config, self.arm, _STEER_PROBES)
        self._steer_regions = self.regions.region_of(self._steer[0])

    def region_errors(self, model: NearestNeighbourRTM | None) -> np.ndarray:
        """Mean one-shot error (m) of ``model`` per region on the steering probes."""
        if model is None:
            return np.full(self.regions.count, np.nan)
        distance = one_shot_distance(model, *self._steer)
        total = np.bincount(self._steer_regions, distance, minlength=self.regions.count)
        count = np.bincount(self._steer_regions, minlength=self.regions.count)
        return np.divide(total, count, out=np.full(self.regions.count, np.nan), where=count > 0)

    def interest(self, now: np.ndarray, before: np.ndarray) -> np.ndarray:
        """Selection probability of each region (competence strategy)."""
        valid = self.regions.valid()
        if np.all(np.isnan(now)):
            weights = valid.astype(float)
        else:
            progress = np.nan_to_num(np.abs(before - now), nan=0.0)
            weights = np.where(valid, np.nan_to_num(now, nan=np.nanmax(now)) + progress, 0.0)
            if weights.sum() <= 0:
                weights = valid.astype(float)
        weights = weights / weights.sum()
        uniform = valid / valid.sum()
        return 0.8 * weights + 0.2 * uniform

    def payload(
        self, chunk: int, model: NearestNeighbourRTM | None, probabilities: np.ndarray | None
    ) -> dict[str, Any]:
        """The work item of ``chunk``."""
        config = self.config
        n = config.chunk_tasks(chunk)
        rng = np.random.default_rng(chunk_seeds(config.seed, chunk)[0])
        if config.strategy == "competence" and probabilities is not None:
            chosen = rng.choice(self.regions.count, size=n, p=probabilities)
            goals = self.regions.sample(chosen, rng)
        else:
            goals = sample_goals(self.arm, n, rng)
        if config.vary_start:
            starts = sample_starts(self.arm, n, rng, config.start_range)
        else:
            starts = np.broadcast_to(self.arm.default_start(), (n, self.arm.n_joints)).copy()
        payload = {
            "arm": self.arm.spec,
            "reach_settings": self.settings.to_dict(),
            "pibb_settings": config.pibb().to_dict(),
            "seed": config.seed,
            "chunk": chunk,
            "goals": goals,
            "starts": starts,
            "hindsight": config.hindsight,
        }
        if config.strategy == "bootstrap" and model is not None:
            payload["initial_thetas"] = model.predict(goals, starts)
        return payload


def learning_curve(config: BabbleConfig, store: BabbleStore) -> list[dict[str, Any]]:
    """One-shot quality of the nearest-neighbour model after each round, on probe goals
    uniform over the reachable set (never the babbled goals)."""
    arm = arm_from_spec(config.arm)
    settings = config.reach()
    goals, starts = probe_set(config, arm, _CURVE_PROBES)
    radius = settings.convergence_radius(arm)
    records = []
    n_rounds = math.ceil(config.n_chunks / config.round_chunks)
    for index in range(1, n_rounds + 1):
        boundary = min(index * config.round_chunks, config.n_chunks)
        model = fit_nearest(arm, settings, examples_from_store(store, boundary))
        if model is None:
            continue
        distance = one_shot_distance(model, goals, starts)
        records.append(
            {
                "round": index,
                "n_tasks": min(boundary * config.chunk_size, config.goals),
                "n_examples": model.n_examples,
                "success_rate": float(np.mean(distance < radius)),
                "median_distance_m": float(np.median(distance)),
                "p95_distance_m": float(np.quantile(distance, 0.95)),
            }
        )
    return records


def run_babble(
    config: BabbleConfig,
    out: str | Path,
    *,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    resume: bool = False,
    progress: BabbleProgress | None = None,
    model_kind: str = DEFAULT_MODEL,
    train_steps: int | None = None,
    train_progress: Callable[[int, int, dict[str, float]], None] | None = None,
) -> dict[str, Any]:
    """Run (or resume) a babbling run into ``out`` and write the reach task model.

    ``out`` receives ``babble.sqlite`` (the store) and ``model.npz`` / ``model.json``.
    Returns a JSON-able summary.

    Parameters
    ----------
    model_kind
        The model written at the end (:data:`MODELS`): ``"amortised"`` (default; trained
        through the task cost on freshly sampled goals, the babbled tasks serve as its
        validation set), ``"nearest"`` or ``"local_linear"`` (fitted to the babbled
        examples). The store does not depend on it, so ``--resume`` may change it.
    train_steps
        Gradient steps of the amortised model (its default when None).
    train_progress
        Called during amortised training with (step, steps, record).
    """
    if model_kind not in MODELS:
        raise ConfigurationError(
            f"model_kind must be one of {', '.join(MODELS)}; got {model_kind!r}"
        )
    from rtla.rtm.io import save_model

    started = time.perf_counter()
    out = Path(out)
    path = out / STORE_NAME
    arm = arm_from_spec(config.arm)
    settings = config.reach()
    run = {
        **config.to_dict(),
        "n_joints": arm.n_joints,
        "dim": arm.dim,
        "n_basis": settings.n_basis,
    }
    if resume and path.exists():
        store = BabbleStore.open(path)
        if store.run != run:
            stored = store.run
            store.close()
            different = sorted(k for k in set(run) | set(stored) if run.get(k) != stored.get(k))
            raise ConfigurationError(
                f"--resume: {path} was started with different settings ({', '.join(different)}); "
                "give the same options as the interrupted run"
            )
    else:
        store = BabbleStore.create(path, run)
    babbler = Babbler(config)
    with store:
        done = store.completed_chunks()
        resumed_tasks = store.n_tasks()
        total = config.goals
        count = resumed_tasks
        if progress is not None:
            progress(count, total)
        n_chunks = config.n_chunks
        independent = config.strategy == "random"
        round_size = n_chunks if independent else config.round_chunks
        previous_errors = np.full(babbler.regions.count, np.nan)
        with make_backend(backend, workers, address) as executor:
            for first in range(0, n_chunks, round_size):
                chunks = range(first, min(first + round_size, n_chunks))
                todo = [c for c in chunks if c not in done]
                model = None
                probabilities = None
                if not independent and first > 0:
                    model = fit_nearest(arm, settings, examples_from_store(store, first))
                    if config.strategy == "competence":
                        errors = babbler.region_errors(model)
                        probabilities = babbler.interest(errors, previous_errors)
                        previous_errors = errors
                if not todo:
                    continue
                payloads = [babbler.payload(c, model, probabilities) for c in todo]
                for result in executor.map_unordered(solve_chunk, payloads):
                    store.write_chunk(result, config.strategy, f"{config.seed}:{result['chunk']}")
                    count += len(result["goals"])
                    if progress is not None:
                        progress(count, total)
            worker_count = executor.workers
        curve = learning_curve(config, store)
        for record in curve:
            store.write_round(record["round"], record)
        tasks = store.tasks()
        examples = examples_from_store(store)
        chunk_time = sum(store.chunk_times().values())
    final_model = fit_model(
        model_kind,
        arm,
        settings,
        examples,
        config,
        train_steps=train_steps,
        progress=train_progress,
    )
    validation = babbled_validation(final_model, tasks)
    summary = {
        "arm": arm.spec,
        "strategy": config.strategy,
        "seed": config.seed,
        "vary_start": config.vary_start,
        "start_range": list(config.start_range),
        "n_tasks": len(tasks["goal"]),
        "n_examples": len(examples["points"]),
        "hindsight_per_task": config.hindsight,
        "babble_success_rate": float(np.mean(tasks["success"])),
        "babble_median_distance_m": float(np.median(tasks["distance"])),
        "babble_mean_cost": float(np.mean(tasks["cost"])),
        "mean_updates": float(np.mean(tasks["updates"])),
        "resumed_tasks": int(resumed_tasks),
        "chunks": n_chunks,
        "chunk_size": config.chunk_size,
        "store": STORE_NAME,
        "model": model_kind,
        **validation,
    }
    metadata = {
        "pibb_settings": config.pibb().to_dict(),
        "training_data": summary,
        "babble_config": config.to_dict(),
        "learning_curve": curve,
    }
    save_model(final_model, out, metadata)
    summary.update(
        {
            "backend": backend,
            "workers": worker_count,
            "model_dir": str(out),
            "learning_curve": curve,
            "solve_time_s": chunk_time,
            "wall_time_s": time.perf_counter() - started,
        }
    )
    return summary
