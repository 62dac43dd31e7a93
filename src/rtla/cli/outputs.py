"""Outputs written as they are computed: a CSV table and a JSON object with one long list.

With a goals file of millions of rows, ``rtla evaluate`` and ``rtla predict`` write
each chunk's rows as soon as it is done instead of building the whole table (or the
whole ``predictions`` list) in memory first.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np

from rtla.cli.common import json_text, to_jsonable


class CsvStream:
    """A numeric CSV table written chunk by chunk (header first)."""

    def __init__(self, path: Path, header: list[str]) -> None:
        self.path = path
        self.header = header
        self._handle: IO[str] | None = None

    def __enter__(self) -> CsvStream:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._handle = self.path.open("w", newline="")
        self._writer = csv.writer(self._handle)
        self._writer.writerow(self.header)
        return self

    def write(self, rows: np.ndarray) -> None:
        """Append rows ``(R, len(header))``."""
        self._writer.writerows(np.asarray(rows).tolist())

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        assert self._handle is not None
        self._handle.close()


class JsonListStream:
    """One JSON object ``{head..., LIST: [items...], tail...}`` written item by item.

    ``head`` entries are known before the first item, ``tail`` ones (totals, times)
    only after the last; every target (stdout, a file) gets the same object.
    """

    def __init__(self, targets: list[IO[str]], head: dict[str, Any], name: str) -> None:
        self.targets = targets
        self.count = 0
        opening = json.dumps(to_jsonable(head), allow_nan=False)[:-1]
        self._emit(opening + (", " if head else "") + json.dumps(name) + ": [")

    def _emit(self, text: str) -> None:
        for target in self.targets:
            target.write(text)

    def add(self, item: dict[str, Any]) -> None:
        """Append one item to the list."""
        self._emit(("," if self.count else "") + "\n" + json_text(item))
        self.count += 1

    def close(self, tail: dict[str, Any]) -> None:
        """End the list and the object with the ``tail`` entries."""
        rest = json.dumps(to_jsonable(tail), allow_nan=False)[1:]
        self._emit("\n]" + (", " + rest if tail else "}") + "\n")
        for target in self.targets:
            target.flush()
