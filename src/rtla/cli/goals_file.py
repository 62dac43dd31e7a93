"""Goals files (``--goals FILE.csv``) read strictly and in chunks.

A goals file is UTF-8 CSV (a byte-order mark is accepted) with a header naming the
axes ``x,y`` (or ``x,y,z``) and optionally the start columns ``q1..qN``; other
columns are ignored. Every refusal names the file and, for a row, its line number
in the file (blank lines and quoted line breaks counted). Numbers are plain decimal
or scientific notation: ``1_0`` (which Python's ``float`` reads as 10), non-ASCII
digits, NaN and inf are refused. Rows are read :data:`CHUNK_ROWS`-many at a time,
so a file of millions of goals is never held in memory as text.
"""

from __future__ import annotations

import csv
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from rtla.errors import ConfigurationError

#: Goals per chunk when a goals file is streamed.
CHUNK_ROWS = 65536
#: Longest cell accepted (characters); csv's limit is 131072.
MAX_CELL = 1024


class GoalsFile:
    """A goals CSV checked for its header; rows come in chunks from :meth:`chunks`.

    Parameters
    ----------
    path
        The file.
    dim, n_joints
        The arm's goal dimension and joint count (which columns are needed).
    """

    def __init__(self, path: Path, dim: int, n_joints: int) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise ConfigurationError(f"goals file {self.path} is a directory, not a CSV file")
        if not self.path.is_file():
            raise ConfigurationError(f"goals file {self.path} does not exist")
        self.dim = dim
        header = self._header()
        axes = ["x", "y", "z"][:dim]
        missing = [a for a in axes if a not in header]
        if missing:
            raise ConfigurationError(
                f"goals file {self.path} needs columns {','.join(axes)} for this {dim}-D arm; "
                f"header is {','.join(header)}"
            )
        extra_axes = [a for a in ("x", "y", "z")[dim:] if a in header]
        if extra_axes:
            raise ConfigurationError(
                f"goals file {self.path} has column {extra_axes[0]} but the arm is {dim}-D"
            )
        start_columns = [f"q{i + 1}" for i in range(n_joints)]
        present = [c for c in start_columns if c in header]
        if present and len(present) != n_joints:
            raise ConfigurationError(
                f"goals file {self.path}: start columns must be all of q1..q{n_joints}, "
                f"got {present}"
            )
        wrong = [c for c in header if c.startswith("q") and c not in start_columns]
        if wrong:
            raise ConfigurationError(
                f"goals file {self.path}: column {wrong[0]} does not fit an arm with "
                f"{n_joints} joints"
            )
        self.has_starts = bool(present)
        self.columns = axes + (start_columns if present else [])
        self.width = len(header)
        self._positions = [header.index(name) for name in self.columns]
        if next(self.chunks(1), None) is None:
            raise ConfigurationError(f"goals file {self.path} has no goal rows")

    def _rows(self) -> Iterator[tuple[int, list[str]]]:
        """(line number, cells) of every row that is not empty, the header first (rows
        of blank cells come too: :meth:`_parse_slowly` skips them)."""
        line = 0
        try:
            with self.path.open(encoding="utf-8-sig", newline="") as handle:
                reader = csv.reader(handle)
                for row in reader:
                    if row:
                        line = reader.line_num
                        yield line, row
        except UnicodeDecodeError:
            raise ConfigurationError(
                f"goals file {self.path}, line {_first_undecodable_line(self.path)}: not UTF-8 text"
            ) from None
        except csv.Error as error:
            raise ConfigurationError(
                f"goals file {self.path}, line {line + 1}: not CSV ({error})"
            ) from None
        except OSError as error:
            raise ConfigurationError(f"goals file {self.path}: {error.strerror}") from None

    def _header(self) -> list[str]:
        first = next((r for r in self._rows() if any(c.strip() for c in r[1])), None)
        if first is None:
            raise ConfigurationError(f"goals file {self.path} is empty")
        line, cells = first
        header = [cell.strip() for cell in cells]
        self._check_cells(line, header)
        seen: set[str] = set()
        for name in header:
            if name in seen and name:
                raise ConfigurationError(
                    f"goals file {self.path}, line {line}: column {name} appears twice"
                )
            seen.add(name)
        return header

    def _check_cells(self, line: int, cells: list[str]) -> None:
        for cell in cells:
            if len(cell) > MAX_CELL:
                raise ConfigurationError(
                    f"goals file {self.path}, line {line}: a cell of {len(cell)} characters "
                    f"(at most {MAX_CELL})"
                )

    def chunks(self, size: int = CHUNK_ROWS) -> Iterator[tuple[np.ndarray, np.ndarray | None]]:
        """``(goals (G, dim), starts (G, N) or None)`` of up to ``size`` rows at a time."""
        rows = self._rows()
        for _, cells in rows:  # up to and including the header
            if any(cell.strip() for cell in cells):
                break
        lines: list[int] = []
        block: list[list[str]] = []
        for line, cells in rows:
            lines.append(line)
            block.append(cells)
            if len(block) == size:
                table = self._parse_block(lines, block)
                if len(table):
                    yield self._split(table)
                lines, block = [], []
        if block:
            table = self._parse_block(lines, block)
            if len(table):
                yield self._split(table)

    def _split(self, table: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        return table[:, : self.dim], (table[:, self.dim :] if self.has_starts else None)

    def _parse_block(self, lines: list[int], block: list[list[str]]) -> np.ndarray:
        """The numbers of a block of rows: all at once when every cell is plain,
        else row by row (which names the first bad line)."""
        lengths = set(map(len, block))
        if max(lengths) <= self.width and min(lengths) > max(self._positions):
            columns = [[row[p] for row in block] for p in self._positions]
            longest = max(max(map(len, column)) for column in columns)
            text = "".join("".join(column) for column in columns)
            if longest <= MAX_CELL and text.isascii() and "_" not in text:
                try:
                    table = np.array(columns, dtype=float).T
                except ValueError:
                    table = None
                if table is not None and np.all(np.isfinite(table)):
                    return np.ascontiguousarray(table)
        return self._parse_slowly(lines, block)

    def _parse_slowly(self, lines: list[int], block: list[list[str]]) -> np.ndarray:
        values = [
            self._parse(line, cells)
            for line, cells in zip(lines, block, strict=True)
            if any(cell.strip() for cell in cells)
        ]
        return np.array(values, dtype=float).reshape(len(values), len(self.columns))

    def _parse(self, line: int, cells: list[str]) -> list[float]:
        if len(cells) > self.width:
            raise ConfigurationError(
                f"goals file {self.path}, line {line}: {len(cells)} cells, the header has "
                f"{self.width}"
            )
        numbers = []
        for name, position in zip(self.columns, self._positions, strict=True):
            cell = cells[position].strip() if position < len(cells) else ""
            number = _number(cell)
            if number is None:
                shown = cell if len(cell) <= 40 else cell[:40] + "..."
                raise ConfigurationError(
                    f"goals file {self.path}, line {line}: {name} must be a finite number, "
                    f"got {shown!r}"
                )
            numbers.append(number)
        return numbers

    def read_all(self) -> tuple[np.ndarray, np.ndarray | None]:
        """Every row at once (for small files)."""
        parts = list(self.chunks())
        goals = np.concatenate([g for g, _ in parts])
        starts = np.concatenate([s for _, s in parts if s is not None]) if self.has_starts else None
        return goals, starts


def _first_undecodable_line(path: Path) -> int:
    """The line number of the first line that is not UTF-8 (physical lines)."""
    with path.open("rb") as handle:
        for number, raw in enumerate(handle, start=1):
            try:
                raw.decode("utf-8")
            except UnicodeDecodeError:
                return number
    return 0  # pragma: no cover - the decoder found one


def _number(cell: str) -> float | None:
    """A finite float of plain ASCII notation, else None (``1_0``, ``nan``, ``inf``, ``١``)."""
    if not cell or len(cell) > MAX_CELL or not cell.isascii() or "_" in cell:
        return None
    try:
        value = float(cell)
    except ValueError:
        return None
    return value if value - value == 0.0 else None  # NaN and inf fail


def chunk_seed(seed: int, index: int) -> int:
    """The seed of chunk ``index`` of a streamed run (chunk 0 keeps ``seed``, so a
    file of one chunk gives the same result as the same goals given at once)."""
    if index == 0:
        return seed
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])
