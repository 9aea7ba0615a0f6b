"""The durable label store of the labelling service.

What a labeller submits is acknowledged only once it is on disk, and the dataset's ``labels``
and ``feedback`` tables stay readable at every moment: :meth:`LabelStore.read` (in the service)
and :func:`read_snapshot` (from another process) return every row acknowledged before the call,
each once. A plain ``pyarrow.dataset`` reader of the part files never sees a partial file and
never loses a row it has seen, but it sees the parts as they are: a row twice while a
compaction finishes, and, if a compaction removes a part between its listing and its reading,
a ``FileNotFoundError`` naming a merged part (list again). The design:

- **Write-ahead log with group commit.** Requests hand their row to one writer thread. The
  writer takes everything that queued up while the previous fsync ran, appends it to the
  current log segment (``DIR/.service/wal/<seq>.wal``, one JSON line per row), fsyncs once
  for the whole batch and then resolves every waiting request. Under load a batch holds many
  rows, so the cost of an fsync is shared; with one client it adds no waiting at all.
- **Segments become Parquet parts.** Every ``flush_rows`` rows or ``flush_interval_s``
  seconds the writer starts a new segment and hands the closed one to a flusher thread, which
  writes it as part file ``part-human-s<seq>.parquet`` of each table it has rows for (through
  :func:`coactive.datasets.io.write_parquet_atomic`: a hidden temporary file, fsync, ``os.replace``,
  directory fsync) and only then deletes the segment. A part's name says which segment it came
  from, so a crash between writing the part and deleting the segment is repaired at start-up
  without writing the rows twice.
- **Compaction.** When a table holds ``compact_parts`` or more of these parts the flusher
  merges them into ``part-human-c<first>-<last>.parquet`` (atomically, as above) and then
  deletes the parts it covers. Until those deletions finish a reader may see a row twice;
  ``label_id`` / ``event_id`` are unique, and start-up deletes any part a compacted part covers.
- **Start-up** (:meth:`LabelStore.open`) replays every segment left behind into its parts
  before the service accepts requests. A torn last line (the process died inside ``write``)
  was never acknowledged and is dropped.

Only rows with ``source="human"`` are written here; the simulated labellers write their own
part files into the same tables, and compaction never touches those.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import json
import logging
import os
import queue
import re
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pyarrow as pa

from coactive.atomic import fsync_dir as _fsync_dir
from coactive.datasets.io import part_files, read_table, write_parquet_atomic
from coactive.datasets.schemas import conform, fill_added, schema
from coactive.errors import ConfigError, DatasetError

log = logging.getLogger(__name__)

TABLES: tuple[str, ...] = ("labels", "feedback")
"""The tables the service writes."""

ID_COLUMN = {"labels": "label_id", "feedback": "event_id"}

_PART_RE = re.compile(r"^part-human-(?:s(\d{8})|c(\d{8})-(\d{8}))\.parquet$")
_TMP_RE = re.compile(r"^\.part-human-.*\.tmp$")
_SEG_RE = re.compile(r"^(\d{8})\.wal$")



def utc_now_us() -> int:
    """Now, as integer microseconds since the epoch (the unit of ``created_at``)."""
    return time.time_ns() // 1000


def _part_range(name: str) -> tuple[int, int] | None:
    """(first, last) segment numbers a service part file holds, or None for other files."""
    m = _PART_RE.match(name)
    if not m:
        return None
    if m.group(1) is not None:
        s = int(m.group(1))
        return s, s
    return int(m.group(2)), int(m.group(3))


def rows_to_table(rows: list[dict[str, Any]], table: str) -> pa.Table:
    """The Arrow table (declared schema of ``table``) of WAL rows; ``created_at`` in µs."""
    target = schema(table)
    cols: dict[str, pa.Array] = {}
    for f in target:
        values = [r.get(f.name) for r in rows]
        if pa.types.is_timestamp(f.type):
            cols[f.name] = pa.array(values, pa.int64()).cast(f.type)
        else:
            cols[f.name] = pa.array(values, f.type)
    return fill_added(conform(pa.table(cols), table), table)  # a row of an older version


@dataclass
class _Segment:
    seq: int
    path: Path
    rows: dict[str, list[dict[str, Any]]] = field(default_factory=lambda: {t: [] for t in TABLES})
    first_row_at: float | None = None  # monotonic time of its first row: when it is due
    size: int = 0  # bytes of complete, fsynced records

    @property
    def n_rows(self) -> int:
        return sum(len(v) for v in self.rows.values())


class LabelStore:
    """Durable, append-only storage of human labels and feedback events in a dataset dir.

    Call :meth:`open` before use and :meth:`close` at the end (it flushes everything into part
    files). :meth:`submit` / :meth:`append` return once the row is durable.
    """

    def __init__(
        self,
        dataset_dir: str | os.PathLike[str],
        *,
        flush_rows: int = 5000,
        flush_interval_s: float = 5.0,
        compact_parts: int = 32,
    ) -> None:
        if flush_rows < 1 or flush_interval_s <= 0 or compact_parts < 2:
            raise ConfigError(
                "flush_rows >= 1, flush_interval_s > 0 and compact_parts >= 2 expected, got "
                f"{flush_rows}, {flush_interval_s}, {compact_parts}"
            )
        self.dataset_dir = Path(dataset_dir)
        self.flush_rows = flush_rows
        self.flush_interval_s = flush_interval_s
        self.compact_parts = compact_parts
        self.wal_dir = self.dataset_dir / ".service" / "wal"
        self._queue: queue.Queue[tuple[str, dict[str, Any], concurrent.futures.Future] | None] = (
            queue.Queue()
        )
        self._flush_queue: queue.Queue[_Segment | None] = queue.Queue()
        self._pending: dict[int, _Segment] = {}  # segments not yet turned into parts
        self._pending_lock = threading.Lock()
        self._parts_lock = threading.Lock()  # compaction vs. our own readers
        self._segment: _Segment | None = None
        self._fh = None
        self._writer: threading.Thread | None = None
        self._flusher: threading.Thread | None = None
        self._closed = True
        self.batches = 0
        """Number of fsynced batches so far (group-commit statistics)."""
        self.rows_written = 0
        """Number of rows made durable so far."""

    # -- life cycle ------------------------------------------------------------------------

    def table_dir(self, table: str) -> Path:
        return self.dataset_dir / table

    def open(self) -> LabelStore:
        """Recover what a previous run left behind, then start the writer threads."""
        if not self._closed:
            return self
        if not self.dataset_dir.is_dir():
            raise DatasetError(f"dataset directory {self.dataset_dir} does not exist")
        self.wal_dir.mkdir(parents=True, exist_ok=True)
        for t in TABLES:
            self.table_dir(t).mkdir(parents=True, exist_ok=True)
        last = self._recover()
        self._start_segment(last + 1)
        self._closed = False
        self._writer = threading.Thread(target=self._write_loop, name="label-wal", daemon=True)
        self._flusher = threading.Thread(target=self._flush_loop, name="label-flush", daemon=True)
        self._writer.start()
        self._flusher.start()
        return self

    def close(self) -> None:
        """Drain the queue, turn every segment into parts and stop the threads."""
        if self._closed:
            return
        self._closed = True
        self._queue.put(None)
        assert self._writer is not None and self._flusher is not None
        self._writer.join()
        self._flush_queue.put(None)
        self._flusher.join()

    def __enter__(self) -> LabelStore:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- writing ---------------------------------------------------------------------------

    def submit(self, table: str, row: dict[str, Any]) -> concurrent.futures.Future:
        """Queue ``row`` for ``table``; the future resolves (to the row) once it is durable."""
        if table not in TABLES:
            raise ConfigError(f"table must be one of {TABLES}, got {table!r}")
        if self._closed:
            raise DatasetError("the label store is closed")
        fut: concurrent.futures.Future = concurrent.futures.Future()
        self._queue.put((table, row, fut))
        return fut

    async def append(self, table: str, row: dict[str, Any]) -> dict[str, Any]:
        """Await :meth:`submit` from asyncio code."""
        return await asyncio.wrap_future(self.submit(table, row))

    def _start_segment(self, seq: int) -> None:
        path = self.wal_dir / f"{seq:08d}.wal"
        self._fh = open(path, "ab", buffering=0)  # noqa: SIM115 (kept open across batches)
        _fsync_dir(self.wal_dir)  # the segment's name must survive a crash too
        self._segment = _Segment(seq, path)
        with self._pending_lock:
            self._pending[seq] = self._segment

    def _rotate(self) -> None:
        assert self._segment is not None and self._fh is not None
        self._fh.close()
        done = self._segment
        self._start_segment(done.seq + 1)
        self._flush_queue.put(done)

    def _write_loop(self) -> None:
        stop = False
        while not stop:
            try:
                first = self._queue.get(timeout=self.flush_interval_s / 4)
            except queue.Empty:
                first = ()  # nothing new: still rotate an old segment below
            batch = []
            if first is None:
                stop = True
            elif first:
                batch.append(first)
            # Group commit: everything that queued while the last fsync ran goes in this one.
            while True:
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
                if item is None:
                    stop = True
                    break
                batch.append(item)
            if batch:
                self._commit(batch)
            seg = self._segment
            assert seg is not None
            if seg.n_rows and (
                stop
                or seg.n_rows >= self.flush_rows
                or time.monotonic() - (seg.first_row_at or 0.0) >= self.flush_interval_s
            ):
                self._rotate()
        assert self._fh is not None and self._segment is not None
        self._fh.close()
        if self._segment.n_rows == 0:  # an empty last segment: nothing to flush
            self._segment.path.unlink(missing_ok=True)
            with self._pending_lock:
                self._pending.pop(self._segment.seq, None)

    def _commit(self, batch: list[tuple[str, dict[str, Any], concurrent.futures.Future]]) -> None:
        assert self._fh is not None and self._segment is not None
        data = b"".join(
            json.dumps({"t": t, "r": row}, separators=(",", ":")).encode() + b"\n"
            for t, row, _ in batch
        )
        seg = self._segment
        try:
            view = memoryview(data)
            while view:  # an unbuffered write may be short
                view = view[self._fh.write(view):]
            os.fsync(self._fh.fileno())
        except OSError as exc:  # nothing of this batch is acknowledged
            try:  # cut off what did reach the file, so later records follow complete ones
                os.ftruncate(self._fh.fileno(), seg.size)
            except OSError:
                log.exception("could not truncate the label log %s", seg.path)
            for _, _, fut in batch:
                fut.set_exception(DatasetError(f"could not write the label log: {exc}"))
            return
        seg.size += len(data)
        if seg.first_row_at is None:
            seg.first_row_at = time.monotonic()
        with self._pending_lock:
            for t, row, _ in batch:
                seg.rows[t].append(row)
        self.batches += 1
        self.rows_written += len(batch)
        for _, row, fut in batch:
            fut.set_result(row)

    # -- segments -> parts -----------------------------------------------------------------

    def _flush_loop(self) -> None:
        while True:
            seg = self._flush_queue.get()
            if seg is None:
                return
            try:
                self._flush_segment(seg)
                for t in TABLES:
                    self._maybe_compact(t)
            except Exception:  # keep the segment: start-up replays it
                log.exception("flushing label log segment %s failed", seg.seq)

    def _flush_segment(self, seg: _Segment) -> None:
        for t in TABLES:
            rows = seg.rows[t]
            if rows and not self._covered(t, seg.seq):
                path = self.table_dir(t) / f"part-human-s{seg.seq:08d}.parquet"
                write_parquet_atomic(path, rows_to_table(rows, t))
        seg.path.unlink(missing_ok=True)
        _fsync_dir(self.wal_dir)
        with self._pending_lock:
            self._pending.pop(seg.seq, None)

    def _service_parts(self, table: str) -> list[tuple[tuple[int, int], Path]]:
        out = []
        for p in part_files(self.table_dir(table)):
            r = _part_range(p.name)
            if r is not None:
                out.append((r, p))
        return sorted(out)

    def _covered(self, table: str, seq: int) -> bool:
        return any(a <= seq <= b for (a, b), _ in self._service_parts(table))

    def _maybe_compact(self, table: str) -> None:
        parts = self._service_parts(table)
        if len(parts) < self.compact_parts:
            return
        first, last = parts[0][0][0], parts[-1][0][1]
        merged = read_table(self.table_dir(table), table, files=[p for _, p in parts])
        write_parquet_atomic(
            self.table_dir(table) / f"part-human-c{first:08d}-{last:08d}.parquet", merged
        )
        with self._parts_lock:
            for _, p in parts:
                p.unlink(missing_ok=True)
        _fsync_dir(self.table_dir(table))

    def compact(self) -> None:
        """Merge every service part of each table into one now (also done automatically)."""
        for t in TABLES:
            if len(self._service_parts(t)) > 1:
                saved, self.compact_parts = self.compact_parts, 2
                try:
                    self._maybe_compact(t)
                finally:
                    self.compact_parts = saved

    # -- recovery --------------------------------------------------------------------------

    def _recover(self) -> int:
        """Repair the tables after a crash; returns the highest segment number seen."""
        last = 0
        for t in TABLES:
            d = self.table_dir(t)
            for p in d.iterdir():
                if _TMP_RE.match(p.name):  # a part write the crash interrupted
                    p.unlink(missing_ok=True)
            parts = self._service_parts(t)
            for (a, b), p in parts:
                last = max(last, b)
                # a compaction that died before deleting what it had merged
                if any(c <= a and b <= e and (c, e) != (a, b) for (c, e), _ in parts):
                    p.unlink(missing_ok=True)
        segments = sorted(
            (int(m.group(1)), p)
            for p in self.wal_dir.iterdir()
            if (m := _SEG_RE.match(p.name))
        )
        for seq, path in segments:
            last = max(last, seq)
            seg = _Segment(seq, path)
            for t, row in self._read_segment(path):
                seg.rows[t].append(row)
            self._flush_segment(seg)
        return last

    @staticmethod
    def _read_segment(path: Path) -> Iterable[tuple[str, dict[str, Any]]]:
        data = path.read_bytes()
        lines = data.split(b"\n")
        # The last element is b"" when the file ends in a newline; otherwise it is a torn
        # write, which was never fsynced as a whole and so never acknowledged.
        complete, torn = lines[:-1], lines[-1]
        if torn:
            log.warning("dropping a torn, unacknowledged record at the end of %s", path)
        for i, line in enumerate(complete):
            try:
                rec = json.loads(line)
                t, row = rec["t"], rec["r"]
            except (ValueError, KeyError, TypeError):
                if i == len(complete) - 1:
                    log.warning("dropping an unreadable last record in %s", path)
                    return
                raise DatasetError(f"label log {path} is corrupt at line {i + 1}") from None
            if t not in TABLES:
                raise DatasetError(f"label log {path} line {i + 1}: unknown table {t!r}")
            yield t, row

    # -- reading ---------------------------------------------------------------------------

    def read(self, table: str) -> pa.Table:
        """Everything in ``table`` now: its part files (human and simulated) plus the rows that
        are durable in the log but not yet in a part, one row per id."""
        if table not in TABLES:
            raise ConfigError(f"table must be one of {TABLES}, got {table!r}")
        with self._pending_lock:
            pending = [r for seg in self._pending.values() for r in seg.rows[table]]
        with self._parts_lock:
            on_disk = read_table(self.table_dir(table), table)
        out = pa.concat_tables([on_disk, rows_to_table(pending, table)]) if pending else on_disk
        return _unique_rows(out, ID_COLUMN[table])


def read_snapshot(dataset_dir: str | os.PathLike[str], table: str) -> pa.Table:
    """``table`` of a dataset as a running (or crashed) service would see it: the part files
    plus the rows still in the service's log, read without changing anything; every row
    acknowledged before the call, each once."""
    if table not in TABLES:
        raise ConfigError(f"table must be one of {TABLES}, got {table!r}")
    directory = Path(dataset_dir)
    # The log first, then the parts: a row acknowledged before this call is in a segment or
    # already in a part, and a segment is deleted only after its part is written, so a
    # segment that vanishes while we read the log has its rows in the parts read below.
    wal_dir = directory / ".service" / "wal"
    rows: list[dict[str, Any]] = []
    if wal_dir.is_dir():
        for p in sorted(wal_dir.iterdir()):
            if _SEG_RE.match(p.name):
                try:
                    rows.extend(r for t, r in LabelStore._read_segment(p) if t == table)
                except FileNotFoundError:  # flushed meanwhile: its rows are in a part now
                    pass
    on_disk = _read_parts(directory / table, table)
    out = pa.concat_tables([on_disk, rows_to_table(rows, table)]) if rows else on_disk
    return _unique_rows(out, ID_COLUMN[table])


def _read_parts(directory: Path, table: str, attempts: int = 50) -> pa.Table:
    """Every part file of ``table``, listed again when a compaction removed one between the
    listing and the reading (its rows are in the merged part, which is written first)."""
    for _ in range(attempts):
        files = part_files(directory)
        try:
            return read_table(directory, table, files=files)
        except (OSError, DatasetError):
            if all(f.exists() for f in files):
                raise
    raise DatasetError(f"{directory}: the part files kept changing during {attempts} reads")


def _unique_rows(table: pa.Table, id_column: str) -> pa.Table:
    ids = table.column(id_column).to_pylist()
    if len(set(ids)) == len(ids):
        return table
    seen: set[str] = set()
    keep = []
    for i, x in enumerate(ids):
        if x not in seen:
            seen.add(x)
            keep.append(i)
    return table.take(pa.array(keep, pa.int64()))


def iso(us: int) -> str:
    """``created_at`` microseconds as an ISO 8601 UTC string (for JSON responses)."""
    return datetime.fromtimestamp(us / 1e6, tz=UTC).isoformat()


__all__ = [
    "ID_COLUMN", "TABLES", "LabelStore", "iso", "read_snapshot", "rows_to_table", "utc_now_us",
]
