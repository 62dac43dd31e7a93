"""Crash-safe on-disk dataset of solved reach tasks (SQLite in WAL mode).

A babbling run writes every chunk of solved tasks in ONE transaction as soon as the
chunk is solved, so killing the process (even with SIGKILL) loses at most the chunks
in flight; the file stays readable (WAL journal, ``synchronous=NORMAL``: durable
against a crashing process). Tables:

``meta``
    ``key -> JSON``: the run's configuration (``run``) and the format version.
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
"""

from __future__ import annotations

import json
import os
import sqlite3
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from rtla.errors import ConfigurationError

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
        The database file (created if missing).

    Use :meth:`create` for a new run and :meth:`open` to read or resume one.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._connection = sqlite3.connect(self.path, isolation_level=None, timeout=30.0)
        self._connection.execute("PRAGMA journal_mode=WAL")
        self._connection.execute("PRAGMA synchronous=NORMAL")
        self._connection.executescript(_SCHEMA)

    # ------------------------------------------------------------ lifecycle
    @classmethod
    def create(cls, path: str | os.PathLike[str], run: dict[str, Any]) -> BabbleStore:
        """A new store for the run described by ``run`` (JSON-able; needs
        ``n_joints``, ``dim`` and ``n_basis``). Fails if ``path`` has data."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        store = cls(path)
        if store.get_meta("run") is not None:
            store.close()
            raise ConfigurationError(
                f"{path} already holds a babbling run; use --resume to continue it "
                "or choose another --out"
            )
        for key in ("n_joints", "dim", "n_basis"):
            if key not in run:
                store.close()
                raise ValueError(f"run description lacks {key!r}")
        with store._transaction():
            store._set_meta("format_version", STORE_FORMAT_VERSION)
            store._set_meta("run", run)
        return store

    @classmethod
    def open(cls, path: str | os.PathLike[str]) -> BabbleStore:
        """An existing store (to read, or to resume its run)."""
        path = Path(path)
        if not path.is_file():
            raise ConfigurationError(f"no babbling store at {path}")
        store = cls(path)
        if store.get_meta("run") is None:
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

            def __exit__(self, kind: object, *rest: object) -> None:
                store._connection.execute("COMMIT" if kind is None else "ROLLBACK")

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
    def write_chunk(self, result: dict[str, Any], strategy: str, seed: str) -> None:
        """Write one solved chunk (all its tasks and hindsight roll-outs) atomically.

        ``result`` has ``chunk``, ``starts``, ``goals``, ``thetas``, ``reached``,
        ``final_q``, ``cost``, ``distance``, ``success``, ``updates`` (one entry per
        task) and optionally ``hindsight_points``/``_starts``/``_thetas`` and
        ``wall_time_s``.
        """
        chunk = int(result["chunk"])
        n = len(result["goals"])
        rows = [
            (
                chunk,
                slot,
                strategy,
                seed,
                _blob(result["starts"][slot]),
                _blob(result["goals"][slot]),
                _blob(result["thetas"][slot]),
                _blob(result["reached"][slot]),
                _blob(result["final_q"][slot]),
                float(result["cost"][slot]),
                float(result["distance"][slot]),
                int(bool(result["success"][slot])),
                int(result["updates"][slot]),
            )
            for slot in range(n)
        ]
        with self._transaction():
            self._connection.executemany(
                "INSERT INTO tasks VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", rows
            )
            points = result.get("hindsight_points")
            if points is not None and len(points):
                self._connection.execute(
                    "INSERT INTO hindsight VALUES (?, ?, ?, ?, ?)",
                    (
                        chunk,
                        len(points),
                        _blob(points),
                        _blob(result["hindsight_starts"]),
                        _blob(result["hindsight_thetas"]),
                    ),
                )
            self._connection.execute(
                "INSERT INTO chunks VALUES (?, ?, ?, ?)",
                (chunk, n, float(result.get("wall_time_s", 0.0)), time.time()),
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

    def tasks(self, before_chunk: int | None = None) -> dict[str, np.ndarray]:
        """All tasks (of chunks ``< before_chunk`` if given), ordered by (chunk, slot).

        Returns arrays ``chunk``, ``slot``, ``start`` (M, N), ``goal`` (M, p),
        ``theta`` (M, B, N), ``reached`` (M, p), ``final_q`` (M, N), ``cost``,
        ``distance``, ``success``, ``updates`` and the list ``strategy``.
        """
        run = self.run
        n, p, b = int(run["n_joints"]), int(run["dim"]), int(run["n_basis"])
        limit = "" if before_chunk is None else " WHERE chunk < ?"
        args: tuple[Any, ...] = () if before_chunk is None else (int(before_chunk),)
        rows = self._connection.execute(
            "SELECT chunk, slot, strategy, start, goal, theta, reached, final_q, cost, distance,"
            f" success, updates FROM tasks{limit} ORDER BY chunk, slot",
            args,
        ).fetchall()
        columns = list(zip(*rows, strict=True)) if rows else [()] * 12
        return {
            "chunk": np.array(columns[0], dtype=int),
            "slot": np.array(columns[1], dtype=int),
            "strategy": list(columns[2]),
            "start": _unblob(columns[3], (n,)),
            "goal": _unblob(columns[4], (p,)),
            "theta": _unblob(columns[5], (b, n)),
            "reached": _unblob(columns[6], (p,)),
            "final_q": _unblob(columns[7], (n,)),
            "cost": np.array(columns[8], dtype=float),
            "distance": np.array(columns[9], dtype=float),
            "success": np.array(columns[10], dtype=bool),
            "updates": np.array(columns[11], dtype=int),
        }

    def hindsight(self, before_chunk: int | None = None) -> dict[str, np.ndarray]:
        """Hindsight roll-outs ``points`` (H, p), ``starts`` (H, N), ``thetas`` (H, B, N)."""
        run = self.run
        n, p, b = int(run["n_joints"]), int(run["dim"]), int(run["n_basis"])
        limit = "" if before_chunk is None else " WHERE chunk < ?"
        args: tuple[Any, ...] = () if before_chunk is None else (int(before_chunk),)
        rows = self._connection.execute(
            f"SELECT points, starts, thetas FROM hindsight{limit} ORDER BY chunk", args
        ).fetchall()
        columns = list(zip(*rows, strict=True)) if rows else [(), (), ()]
        return {
            "points": _unblob(columns[0], (p,)),
            "starts": _unblob(columns[1], (n,)),
            "thetas": _unblob(columns[2], (b, n)),
        }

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
