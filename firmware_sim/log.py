"""A crash-safe table log: rows appended to an Arrow IPC stream, finished as Parquet.

Flight software and the bench both log time series as they run. Parquet's footer is
written only at close, so a killed process would leave an unreadable file; an Arrow
IPC stream is readable up to its last complete batch. Rows are buffered and written
in batches to `<name>.arrows`; `close()` (or `finish_stream()` on a leftover stream
after a crash) converts it to `<name>.parquet`. `recover_stream()` does the same and
says what it found: rows kept, and whether the last batch was cut short (it is
dropped: a batch is written whole or not at all by the writer, so a cut one is the
crash's). The Parquet file appears complete or not at all (written aside, then
renamed), and the stream is removed only once it exists.
"""

from __future__ import annotations

import math
import time
import os
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq


class RowLog:
    def __init__(self, path_parquet: str | Path, batch_rows: int = 256, flush_s: float = 1.0):
        self.path = Path(path_parquet)
        self.stream_path = self.path.with_suffix(".arrows")
        self.batch_rows = batch_rows
        # rows also go to disk after flush_s of wall time: a killed process loses at most
        # that much of its log, however slowly it logs (batches do not change the Parquet:
        # the stream is written as one table, whatever its batches, see recover_stream)
        self.flush_s = flush_s
        self._next_flush = time.monotonic() + flush_s
        self._rows: list[dict] = []
        self._writer = None
        self._schema = None
        self._sink = None
        self.rows_written = 0
        # pyarrow loads its pandas shim on the first conversion from Python objects
        # (≈ 0.2 s): pay for it here, before a run's first tick, not at its first batch
        pa.array([0.0])

    def append(self, row: dict) -> None:
        self._rows.append(row)
        if len(self._rows) >= self.batch_rows or time.monotonic() >= self._next_flush:
            self.flush()

    def flush(self) -> None:
        self._next_flush = time.monotonic() + self.flush_s
        if not self._rows:
            return
        if self._schema is None:
            cols = list(self._rows[0])
            self._schema = pa.Table.from_pylist(self._rows[:1]).select(cols).schema
            self._sink = pa.OSFile(str(self.stream_path), "wb")
            self._writer = pa.ipc.new_stream(self._sink, self._schema)
            # a column a later row lacks is filled with its type's missing value
            self._defaults = {f.name: _missing(f.type) for f in self._schema}
        defaults = self._defaults
        columns = {k: [r.get(k, d) for r in self._rows] for k, d in defaults.items()}
        table = pa.Table.from_pydict(columns, schema=self._schema)
        self._writer.write_table(table)
        self._sink.flush()
        self.rows_written += len(self._rows)
        self._rows = []

    def close(self) -> Path | None:
        self.flush()
        if self._writer is None:
            return None
        self._writer.close()
        self._sink.close()
        self._writer = None
        return finish_stream(self.stream_path, self.path)


def _missing(t):
    return math.nan if pa.types.is_floating(t) else None


@dataclass(frozen=True)
class Recovered:
    """What `recover_stream` made of a leftover stream."""

    stream: Path
    parquet: Path | None     # None: nothing readable (no stream, or not even its schema)
    rows: int = 0
    cut_short: bool = False  # the stream ended inside a batch (dropped) rather than at an end mark
    problem: str = ""        # why nothing could be read, when parquet is None


def recover_stream(stream_path: str | Path, parquet_path: str | Path) -> Recovered:
    """Convert an Arrow IPC stream (complete or cut short) into Parquet; remove the stream."""
    stream_path, parquet_path = Path(stream_path), Path(parquet_path)
    if not stream_path.exists():
        return Recovered(stream_path, None, problem="no stream")
    batches = []
    cut_short = False
    try:
        with pa.OSFile(str(stream_path), "rb") as src:
            reader = pa.ipc.open_stream(src)
            schema = reader.schema
            while True:
                try:
                    batches.append(reader.read_next_batch())
                except StopIteration:
                    break
                except (pa.ArrowInvalid, OSError):
                    cut_short = True  # a batch cut short by a crash: keep what is complete
                    break
    except (pa.ArrowInvalid, OSError) as err:
        return Recovered(stream_path, None, problem=f"no complete schema ({err})")
    # one chunk per column: the Parquet bytes depend on the rows only, not on how the
    # writer happened to batch them (by count or by wall time)
    table = pa.Table.from_batches(batches, schema=schema).combine_chunks()
    aside = parquet_path.with_name(parquet_path.name + ".partial")
    pq.write_table(table, str(aside))
    os.replace(aside, parquet_path)
    stream_path.unlink()
    return Recovered(stream_path, parquet_path, rows=table.num_rows, cut_short=cut_short)


def finish_stream(stream_path: str | Path, parquet_path: str | Path) -> Path | None:
    """Convert an Arrow IPC stream (complete or cut short) into Parquet; remove the stream."""
    return recover_stream(stream_path, parquet_path).parquet
