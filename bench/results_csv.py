"""The results CSVs every bench script appends to: rows flushed as written, layouts never mixed.

Kept apart from bench.py, which patches bpf's solve for its bare re-solve when imported, so that a
script or test that only writes rows (bench/demo_times.py, tests/test_bench.py) does not load it.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


class Rows:
    """The rows a run appends to a results CSV: each one flushed as written (a crash keeps the rows
    before it) with its line on stdout; a no-op on the ranks that do not write."""

    def __init__(self, writer: csv.DictWriter | None, fh=None):
        self._writer, self._fh = writer, fh

    @property
    def fieldnames(self) -> list[str]:
        return [] if self._writer is None else list(self._writer.fieldnames)

    def write(self, row: dict, text: str | None = None) -> None:
        if self._writer is None:
            return
        self._writer.writerow(row)
        self._fh.flush()
        if text is not None:
            print(text, flush=True)


@contextmanager
def appending(path: Path, fields: list[str], write: bool = True) -> Iterator[Rows]:
    """A results CSV opened to append rows with these fields.

    The header goes first when the file is new or empty (a run killed before its first row leaves
    an empty file). A file whose header is not ``fields`` holds an older layout: it is renamed aside
    with a time stamp and a new file started, so that no row lands under another layout's header.
    ``write=False`` on the ranks that do not write: nothing is opened."""
    if not write:
        yield Rows(None)
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists() and path.stat().st_size:
        with path.open(newline="") as f:
            header = next(csv.reader(f), [])
        if header != list(fields):
            aside = path.with_name(f"{path.stem}_{time.strftime('%Y%m%d%H%M%S')}{path.suffix}")
            path.rename(aside)
            print(f"{path.name} has another layout: kept as {aside.name}, a new file started", flush=True)
    new = not path.exists() or path.stat().st_size == 0
    with path.open("a", newline="") as fh:
        w = csv.DictWriter(fh, fields)
        if new:
            w.writeheader()
            fh.flush()
        yield Rows(w, fh)
