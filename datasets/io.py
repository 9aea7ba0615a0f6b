"""Atomic, versioned reads and writes of Parquet tables and JSON manifests.

A table lives in a directory of Parquet part files (``part-*.parquet``) that
``pyarrow.dataset.dataset(DIR)``, ``pandas.read_parquet(DIR)`` and DuckDB's
``read_parquet('DIR/*.parquet')`` read as they are. Every write goes to a temporary file in the
same directory whose name starts with ``.`` (pyarrow.dataset skips such names, and they do not
end in ``.parquet``, so a ``*.parquet`` glob skips them too), is fsynced and then
``os.replace``d into place, and the directory is fsynced: a crash at any point leaves either
the old file or the new one, never a torn one.

Readers check each file's schema name and version (:func:`coactive.datasets.schemas.check_schema`).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from urllib.parse import quote, unquote

import pyarrow as pa
import pyarrow.dataset as pads
import pyarrow.parquet as pq

from coactive.atomic import atomic_write_bytes, atomic_write_json  # re-exported for tables' users
from coactive.atomic import fsync_dir as _fsync_dir
from coactive.datasets.schemas import check_schema, conform, fill_added, schema
from coactive.errors import DatasetError

PART_PREFIX = "part-"
PART_SUFFIX = ".parquet"
COMPRESSION = "zstd"  # read by pyarrow, pandas and DuckDB alike


def part_name(key: str) -> str:
    """The part file name for ``key`` (a task id, a batch id), reversible by :func:`part_key`."""
    return f"{PART_PREFIX}{quote(key, safe='-~.')}{PART_SUFFIX}"


def part_key(filename: str) -> str:
    """The key a part file name was made from."""
    if not (filename.startswith(PART_PREFIX) and filename.endswith(PART_SUFFIX)):
        raise DatasetError(f"{filename!r} is not a part file name")
    return unquote(filename[len(PART_PREFIX) : -len(PART_SUFFIX)])


def part_files(directory: Path) -> list[Path]:
    """The visible part files of a table directory, sorted by name (empty if none)."""
    directory = Path(directory)
    if not directory.is_dir():
        return []
    return sorted(
        p
        for p in directory.iterdir()
        if p.name.startswith(PART_PREFIX) and p.name.endswith(PART_SUFFIX) and p.is_file()
    )


def _write_parquet_file(table: pa.Table, where: str) -> None:
    # A seam for the crash tests: everything up to here has produced only a temporary file.
    pq.write_table(table, where, compression=COMPRESSION)


def write_parquet_atomic(path: Path, table: pa.Table) -> Path:
    """Write ``table`` (already conformed) to ``path`` atomically; returns ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        _write_parquet_file(table, tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)
    return path


def write_table(directory: Path, key: str, table: pa.Table, name: str) -> Path:
    """Write ``table`` as part file ``key`` of table ``name`` in ``directory``, replacing any
    part file of that key atomically. The table is conformed to the declared schema first."""
    return write_parquet_atomic(Path(directory) / part_name(key), conform(table, name))


def read_part(path: Path, name: str, columns: Sequence[str] | None = None) -> pa.Table:
    """One part file of table ``name``, after its version check."""
    path = Path(path)
    try:
        found = pq.read_schema(path)
    except (OSError, pa.ArrowInvalid) as exc:
        raise DatasetError(f"cannot read {path}: {exc}") from None
    check_schema(found, name, str(path))
    out = pq.read_table(path, columns=list(columns) if columns else None, schema=schema(name))
    return fill_added(out, name)  # a file of an older, still readable version


def read_table(
    directory: Path,
    name: str,
    *,
    columns: Sequence[str] | None = None,
    filter: pads.Expression | None = None,  # noqa: A002 (pyarrow's own name)
    files: Sequence[Path] | None = None,
) -> pa.Table:
    """All part files of table ``name`` in ``directory`` (or just ``files``) as one table, in
    part-file order, after checking every file's version. An empty or missing directory gives
    an empty table of the declared schema."""
    paths = list(files) if files is not None else part_files(Path(directory))
    target = schema(name)
    for p in paths:
        try:
            found = pq.read_schema(p)
        except (OSError, pa.ArrowInvalid) as exc:
            raise DatasetError(f"cannot read {p}: {exc}") from None
        check_schema(found, name, str(p))
    if not paths:
        empty = target.empty_table()
        return empty.select(list(columns)) if columns else empty
    ds = pads.dataset([str(p) for p in paths], schema=target, format="parquet")
    out = fill_added(ds.to_table(columns=list(columns) if columns else None, filter=filter), name)
    return out.replace_schema_metadata(target.metadata) if not columns else out


__all__ = [
    "COMPRESSION",
    "PART_PREFIX",
    "PART_SUFFIX",
    "atomic_write_bytes",
    "atomic_write_json",
    "part_files",
    "part_key",
    "part_name",
    "read_part",
    "read_table",
    "write_parquet_atomic",
    "write_table",
]
