"""How a babbling store file is opened, locked and replaced: one writer, any readers.

* :func:`connect` opens the SQLite file read-write (WAL journal), or read-only: a store
  at rest (no ``-wal`` file: no writer) as immutable, which creates no file beside it;
  one being written with a ``mode=ro`` URI that never creates, converts or writes the
  store (immutable again in a folder without write access, where SQLite cannot make the
  WAL's shared-memory file).
* :class:`StoreLock` is the writer's lock: ``fcntl.flock`` on ``<store>.lock`` next to
  the store, held for the whole run. A second writer is refused at once with a line
  naming the holder (process id, host, start time). The kernel drops the lock when the
  holder dies, even by SIGKILL, so a stale lock file never blocks a resume; forked
  children do not keep it (their copy is closed at the fork).
* :func:`store_started` tells a store that holds a run from a file that is only a
  trace of a run killed before it wrote anything (empty, or no run description); the
  latter counts as not started, so the run can start again or resume.
* :func:`write_error` turns SQLite's refusal to write (disk full, I/O error, a file
  size limit) into an :class:`OSError` naming the store (one line and exit 2 in the
  command line); the failed transaction is rolled back, the store stays readable.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import socket
import sqlite3
import time
from pathlib import Path
from urllib.parse import quote

from rtla.errors import ConfigurationError

#: The tables of a store (a file with others is not a trace of a babbling run).
_TABLES = {"meta", "chunks", "tasks", "hindsight", "rounds"}

#: Lock files of this process, closed in a forked child (which must not hold them).
_held: dict[int, int] = {}


def _close_in_child() -> None:
    for fd in list(_held.values()):
        with contextlib.suppress(OSError):
            os.close(fd)
    _held.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_close_in_child)


def connect(path: Path, read_only: bool = False) -> sqlite3.Connection:
    """A connection to the store file ``path`` (autocommit; see the module notes)."""
    if not read_only:
        connection = sqlite3.connect(path, isolation_level=None, timeout=30.0)
        connection.execute("PRAGMA journal_mode=WAL")
        connection.execute("PRAGMA synchronous=NORMAL")
        return connection
    if not path.is_file():
        raise ConfigurationError(f"no babbling store at {path}")
    uri = "file:" + quote(str(path.resolve()))
    # A writer in WAL mode always has its -wal file; without one the store is at rest
    # (its last writer checkpointed and closed), and reading it as immutable creates no
    # -wal/-shm files beside it. With one, mode=ro sees the writer's committed chunks.
    at_rest = not path.with_name(path.name + "-wal").exists()
    choices = ("mode=ro&immutable=1",) if at_rest else ("mode=ro", "mode=ro&immutable=1")
    for options in choices:
        connection = sqlite3.connect(f"{uri}?{options}", uri=True, isolation_level=None)
        try:
            connection.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()
        except sqlite3.OperationalError:  # a WAL store in a folder without write access
            connection.close()
            continue
        except sqlite3.DatabaseError as error:
            connection.close()
            raise ConfigurationError(f"{path} is not a babbling store ({error})") from None
        return connection
    raise ConfigurationError(f"cannot read the babbling store {path}")


def has_run(connection: sqlite3.Connection) -> bool:
    """Whether the store behind ``connection`` holds a run description."""
    try:
        row = connection.execute("SELECT value FROM meta WHERE key = 'run'").fetchone()
    except sqlite3.OperationalError:  # no meta table: never started
        return False
    return row is not None


def store_started(path: Path) -> bool:
    """Whether ``path`` holds a babbling run (False: absent, empty, or killed before
    its run description was written; ConfigurationError: not a store at all)."""
    if not path.exists():
        return False
    if path.is_file() and path.stat().st_size == 0:
        return False
    connection = connect(path, read_only=True)
    try:
        if has_run(connection):
            return True
        listed = connection.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
        tables = {row[0] for row in listed if not row[0].startswith("sqlite_")}
        count = "SELECT COUNT(*) FROM tasks"
        rows = connection.execute(count).fetchone()[0] if "tasks" in tables else 0
    except sqlite3.DatabaseError as error:
        raise ConfigurationError(f"{path} is not a babbling store ({error})") from None
    finally:
        connection.close()
    if not tables <= _TABLES or rows:  # another program's database: never replace it
        raise ConfigurationError(f"{path} is not a babbling store; choose another --out")
    return False


def remove_store_files(path: Path) -> None:
    """Delete ``path`` and its WAL journal files (those that exist)."""
    for name in (path.name, path.name + "-wal", path.name + "-shm"):
        with contextlib.suppress(FileNotFoundError):
            (path.parent / name).unlink()


def write_error(path: Path, error: sqlite3.Error) -> OSError:
    """The :class:`OSError` for SQLite's refusal to write ``path`` (``ENOSPC`` for a full
    disk or a file size limit, else ``EIO``)."""
    message = str(error)
    code = errno.ENOSPC if "full" in message else errno.EIO
    return OSError(code, f"cannot write the babbling store ({message})", str(path))


class StoreLock:
    """The writer's lock on the store ``path`` (a context manager; see the module notes)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.lock_path = self.path.with_name(self.path.name + ".lock")
        self._fd: int | None = None

    def acquire(self) -> StoreLock:
        """Take the lock, or raise ConfigurationError naming the process that holds it
        (where there is no ``fcntl``, Windows, nothing is locked)."""
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return self
        self.lock_path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _describe(os.read(fd, 4096))
            os.close(fd)
            raise ConfigurationError(
                f"{self.path} is in use by {holder}; wait for that run to end or stop it"
            ) from None
        me = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "since": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(me) + "\n").encode(), 0)
        self._fd = fd
        _held[id(self)] = fd
        return self

    def release(self) -> None:
        """Drop the lock (the lock file stays; an unheld lock file blocks nothing)."""
        if self._fd is not None:
            _held.pop(id(self), None)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> StoreLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def _describe(content: bytes) -> str:
    """Who holds a lock, from its lock file's content."""
    try:
        holder = json.loads(content.decode())
        pid, host, since = holder["pid"], holder["host"], holder["since"]
        return f"another rtla run (process {pid} on {host}, since {since})"
    except (ValueError, KeyError, TypeError):
        return "another rtla run"


__all__ = ["StoreLock", "connect", "has_run", "remove_store_files", "store_started", "write_error"]
