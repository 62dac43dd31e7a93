"""Crash-safe on-disk dataset of solved reach tasks (SQLite in WAL mode).

A babbling run writes every chunk of solved tasks in ONE transaction as soon as the
chunk is solved, so killing the process (even with SIGKILL) loses at most the chunks
in flight; the file stays readable (WAL journal, ``synchronous=NORMAL``: durable
against a crashing process). Tables:

``meta``
    ``key -> JSON``: the run's configuration (``run``; a babbling run's ``simulator``,
    ``kinematic`` or ``mujoco``, is one of its keys: a store written before that key
    was kinematic) and the format version.
``tasks``
    One row per solved task: ``chunk``, ``slot`` (index within the chunk),
    ``strategy``, ``seed``, ``start``, ``goal``, ``theta`` (B x N), ``reached``
    (end-effector position at T of theta), ``final_q``, ``cost``, ``distance``,
    ``success``, ``updates``. Vectors are little-endian float64 blobs.
``hindsight``
    Per chunk, extra roll-outs as examples: every roll-out's reached point is a
    solved example for reaching that point (``points``, ``starts``, ``thetas``,
    float64 blobs of ``n`` rows).
``chunks``
    ``chunk -> n_tasks, wall_time_s, written``: which chunks are complete.
``rounds``
    Learning-curve and competence records per babbling round (JSON).

Nothing is pickled; every array is raw float64 bytes with its shape in the schema.

What goes in and out is typed (:mod:`rtla.store.records`): :class:`SolvedTasks` (a
batch of solved tasks, one row per task), :class:`HindsightRollouts` and
:class:`SolvedChunk` (both for one chunk).
:meth:`BabbleStore.tasks` and :meth:`BabbleStore.hindsight` are plain-dict views of the
same data under the column names above, for readers that want arrays by name.
"""

from __future__ import annotations

import contextlib
import json
import os
import sqlite3
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from rtla.errors import ConfigurationError
from rtla.store.access import connect, has_run, remove_store_files, store_started, write_error
from rtla.store.records import HindsightRollouts, SolvedChunk, SolvedTasks

STORE_FORMAT_VERSION = 1
STORE_NAME = "babble.sqlite"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS chunks (
    chunk INTEGER PRIMARY KEY, n_tasks INTEGER NOT NULL, wall_time_s REAL, written REAL
);
CREATE TABLE IF NOT EXISTS tasks (
    chunk INTEGER NOT NULL, slot INTEGER NOT NULL, strategy TEXT NOT NULL, seed TEXT NOT NULL,
    start BLOB NOT NULL, goal BLOB NOT NULL, theta BLOB NOT NULL, reached BLOB NOT NULL,
    final_q BLOB NOT NULL, cost REAL NOT NULL, distance REAL NOT NULL,
    success INTEGER NOT NULL, updates INTEGER NOT NULL,
    PRIMARY KEY (chunk, slot)
);
CREATE TABLE IF NOT EXISTS hindsight (
    chunk INTEGER PRIMARY KEY, n INTEGER NOT NULL,
    points BLOB NOT NULL, starts BLOB NOT NULL, thetas BLOB NOT NULL
);
CREATE TABLE IF NOT EXISTS rounds (round INTEGER PRIMARY KEY, value TEXT NOT NULL);
"""

_FLOAT = np.dtype("<f8")


def _blob(array: np.ndarray) -> bytes:
    return np.ascontiguousarray(array, dtype=_FLOAT).tobytes()


def _unblob(blobs: Iterable[bytes], shape: tuple[int, ...]) -> np.ndarray:
    data = b"".join(blobs)
    return np.frombuffer(data, dtype=_FLOAT).reshape(-1, *shape).copy()


class BabbleStore:
    """A babbling dataset in one SQLite file.

    Parameters
    ----------
    path
        The database file (created if missing, unless ``read_only``).
    read_only
        Open with a ``mode=ro`` URI: never creates or writes the file, works in a
        folder without write access (:func:`rtla.store.access.connect`).

    Use :meth:`create` for a new run and :meth:`open` to read or resume one. One
    process writes a store at a time: a run holds :class:`rtla.store.StoreLock`.
    """

    def __init__(self, path: str | os.PathLike[str], read_only: bool = False) -> None:
        self.path = Path(path)
        self.read_only = read_only
        self._connection = connect(self.path, read_only)
        if not read_only:
            self._connection.executescript(_SCHEMA)

    # ------------------------------------------------------------ lifecycle
    @classmethod
    def create(cls, path: str | os.PathLike[str], run: dict[str, Any]) -> BabbleStore:
        """A new store for the run described by ``run`` (JSON-able; needs
        ``n_joints``, ``dim`` and ``n_basis``). Fails if ``path`` has data."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if store_started(path):
            raise ConfigurationError(
                f"{path} already holds a babbling run; use --resume to continue it "
                "or choose another --out"
            )
        for key in ("n_joints", "dim", "n_basis"):
            if key not in run:
                raise ValueError(f"run description lacks {key!r}")
        # Built under another name and renamed: a run killed at any moment leaves either
        # no store or one with its run description (a trace of an older kill is replaced).
        building = path.with_name(path.name + ".creating")
        remove_store_files(building)
        store = cls(building)
        try:
            with store._transaction():
                store._set_meta("format_version", STORE_FORMAT_VERSION)
                store._set_meta("run", run)
        finally:
            store.close()
        remove_store_files(path)
        os.replace(building, path)
        return cls(path)

    @classmethod
    def open(cls, path: str | os.PathLike[str], read_only: bool = False) -> BabbleStore:
        """An existing store (to read, or to resume its run; ``read_only``: to read
        without write access, never changing the file)."""
        path = Path(path)
        if not path.is_file():
            raise ConfigurationError(f"no babbling store at {path}")
        store = cls(path, read_only=read_only)
        if not has_run(store._connection):
            store.close()
            raise ConfigurationError(f"{path} is not a babbling store (no run description)")
        version = store.get_meta("format_version")
        if not isinstance(version, int) or version > STORE_FORMAT_VERSION:
            store.close()
            raise ConfigurationError(f"{path}: unsupported store format version {version!r}")
        return store

    def close(self) -> None:
        """Close the database connection."""
        self._connection.close()

    def __enter__(self) -> BabbleStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _transaction(self) -> Any:
        store = self

        class _Transaction:
            def __enter__(self) -> None:
                store._connection.execute("BEGIN IMMEDIATE")

            def __exit__(self, kind: object, error: object, *rest: object) -> None:
                if kind is None:
                    try:
                        store._connection.execute("COMMIT")
                        return
                    except sqlite3.Error as failed:
                        error = failed
                with contextlib.suppress(sqlite3.Error):
                    store._connection.execute("ROLLBACK")
                if isinstance(error, sqlite3.OperationalError):  # disk full, I/O error
                    raise write_error(store.path, error) from None

        return _Transaction()

    # ----------------------------------------------------------------- meta
    def _set_meta(self, key: str, value: Any) -> None:
        self._connection.execute(
            "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", (key, json.dumps(value))
        )

    def get_meta(self, key: str) -> Any:
        """The JSON value stored under ``key`` in ``meta`` (None if absent)."""
        row = self._connection.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else json.loads(row[0])

    @property
    def run(self) -> dict[str, Any]:
        """The run description given to :meth:`create`."""
        return self.get_meta("run")

    # ---------------------------------------------------------------- writes
    def write_chunk(self, solved: SolvedChunk, strategy: str, seed: str) -> None:
        """Write one solved chunk (all its tasks and hindsight roll-outs) atomically.

        ``strategy`` and ``seed`` label every task row (the goal strategy's name and the
        chunk's seed, e.g. ``"0:3"``).
        """
        chunk = int(solved.chunk)
        tasks = solved.tasks
        rows = [
            (
                chunk,
                slot,
                strategy,
                seed,
                _blob(tasks.start[slot]),
                _blob(tasks.goal[slot]),
                _blob(tasks.theta[slot]),
                _blob(tasks.final_position[slot]),
                _blob(tasks.final_configuration[slot]),
                float(tasks.cost[slot]),
                float(tasks.distance[slot]),
                int(bool(tasks.success[slot])),
                int(tasks.updates[slot]),
            )
            for slot in range(len(tasks))
        ]
        with self._transaction():
            self._connection.executemany(
                "INSERT INTO tasks VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", rows
            )
            extra = solved.hindsight
            if extra is not None and len(extra):
                self._connection.execute(
                    "INSERT INTO hindsight VALUES (?, ?, ?, ?, ?)",
                    (
                        chunk,
                        len(extra),
                        _blob(extra.points),
                        _blob(extra.starts),
                        _blob(extra.thetas),
                    ),
                )
            self._connection.execute(
                "INSERT INTO chunks VALUES (?, ?, ?, ?)",
                (chunk, len(tasks), float(solved.wall_time_s), time.time()),
            )

    def write_round(self, index: int, record: dict[str, Any]) -> None:
        """Store a JSON record for babbling round ``index`` (replaces an old one)."""
        with self._transaction():
            self._connection.execute(
                "INSERT OR REPLACE INTO rounds VALUES (?, ?)", (int(index), json.dumps(record))
            )

    # ----------------------------------------------------------------- reads
    def completed_chunks(self) -> set[int]:
        """Indices of the chunks that are fully written."""
        return {row[0] for row in self._connection.execute("SELECT chunk FROM chunks")}

    def n_tasks(self) -> int:
        """Number of stored tasks."""
        return int(self._connection.execute("SELECT COUNT(*) FROM tasks").fetchone()[0])

    def _shapes(self) -> tuple[int, int, int]:
        run = self.run
        return int(run["n_joints"]), int(run["dim"]), int(run["n_basis"])

    def _select(self, columns: str, table: str, order: str, before_chunk: int | None) -> list:
        limit = "" if before_chunk is None else " WHERE chunk < ?"
        args: tuple[Any, ...] = () if before_chunk is None else (int(before_chunk),)
        rows = self._connection.execute(
            f"SELECT {columns} FROM {table}{limit} ORDER BY {order}", args
        ).fetchall()
        width = columns.count(",") + 1
        return list(zip(*rows, strict=True)) if rows else [()] * width

    def solved_tasks(self, before_chunk: int | None = None) -> SolvedTasks:
        """All tasks (of chunks ``< before_chunk`` if given), ordered by (chunk, slot)."""
        n, p, b = self._shapes()
        columns = self._select(
            "start, goal, theta, reached, final_q, cost, distance, success, updates",
            "tasks",
            "chunk, slot",
            before_chunk,
        )
        return SolvedTasks(
            start=_unblob(columns[0], (n,)),
            goal=_unblob(columns[1], (p,)),
            theta=_unblob(columns[2], (b, n)),
            final_position=_unblob(columns[3], (p,)),
            final_configuration=_unblob(columns[4], (n,)),
            cost=np.array(columns[5], dtype=float),
            distance=np.array(columns[6], dtype=float),
            success=np.array(columns[7], dtype=bool),
            updates=np.array(columns[8], dtype=int),
        )

    def hindsight_rollouts(self, before_chunk: int | None = None) -> HindsightRollouts:
        """The hindsight roll-outs (of chunks ``< before_chunk`` if given), in chunk order."""
        n, p, b = self._shapes()
        columns = self._select("points, starts, thetas", "hindsight", "chunk", before_chunk)
        return HindsightRollouts(
            points=_unblob(columns[0], (p,)),
            starts=_unblob(columns[1], (n,)),
            thetas=_unblob(columns[2], (b, n)),
        )

    def tasks(self, before_chunk: int | None = None) -> dict[str, Any]:
        """:meth:`solved_tasks` as a dict under the column names, with the labels.

        Returns arrays ``chunk``, ``slot``, ``start`` (M, N), ``goal`` (M, p),
        ``theta`` (M, B, N), ``reached`` (M, p), ``final_q`` (M, N), ``cost``,
        ``distance``, ``success``, ``updates`` and the list ``strategy``.
        """
        labels = self._select("chunk, slot, strategy", "tasks", "chunk, slot", before_chunk)
        solved = self.solved_tasks(before_chunk)
        return {
            "chunk": np.array(labels[0], dtype=int),
            "slot": np.array(labels[1], dtype=int),
            "strategy": list(labels[2]),
            "start": solved.start,
            "goal": solved.goal,
            "theta": solved.theta,
            "reached": solved.final_position,
            "final_q": solved.final_configuration,
            "cost": solved.cost,
            "distance": solved.distance,
            "success": solved.success,
            "updates": solved.updates,
        }

    def hindsight(self, before_chunk: int | None = None) -> dict[str, np.ndarray]:
        """:meth:`hindsight_rollouts` as a dict: ``points`` (H, p), ``starts`` (H, N),
        ``thetas`` (H, B, N)."""
        extra = self.hindsight_rollouts(before_chunk)
        return {"points": extra.points, "starts": extra.starts, "thetas": extra.thetas}

    def rounds(self) -> list[dict[str, Any]]:
        """The round records, in round order."""
        rows = self._connection.execute("SELECT round, value FROM rounds ORDER BY round")
        return [{"round": index, **json.loads(value)} for index, value in rows]

    def journal_mode(self) -> str:
        """SQLite journal mode of the connection (``wal``)."""
        return str(self._connection.execute("PRAGMA journal_mode").fetchone()[0])

    def chunk_times(self) -> dict[int, float]:
        """Wall time (s) the worker spent on each chunk."""
        rows = self._connection.execute("SELECT chunk, wall_time_s FROM chunks")
        return {int(c): float(t or 0.0) for c, t in rows}
