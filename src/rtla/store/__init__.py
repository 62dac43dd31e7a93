"""The crash-safe babbling store (:class:`BabbleStore`) and the typed records it holds.

:mod:`rtla.store.database` is the SQLite file (format, transactions, reads);
:mod:`rtla.store.access` how it is opened (read-only too), locked by its one writer
(:class:`StoreLock`) and created atomically; :mod:`rtla.store.records` the frozen
dataclasses passed in and out of it.
"""

from rtla.store.access import StoreLock, store_started
from rtla.store.database import STORE_FORMAT_VERSION, STORE_NAME, BabbleStore
from rtla.store.records import HindsightRollouts, SolvedChunk, SolvedTasks

__all__ = [
    "STORE_FORMAT_VERSION",
    "STORE_NAME",
    "BabbleStore",
    "HindsightRollouts",
    "SolvedChunk",
    "SolvedTasks",
    "StoreLock",
    "store_started",
]
