"""A dataset directory: the tables every stage after ``simulation`` reads.

Layout::

    DIR/dataset.json                    manifest: schema versions, generation parameters,
                                        per-task status, package version
    DIR/trajectories/part-<task>.parquet
    DIR/features/part-<task>.parquet
    DIR/renders/part-<task>.parquet
    DIR/videos/<task>/<index>.webm
    DIR/labels/part-<batch>.parquet     one file per appended batch (labelling service,
    DIR/feedback/part-<batch>.parquet   simulated labellers); never rewritten, except by an
                                        explicit compaction

Per-task tables hold one part file per task, replaced atomically when a task is rebuilt.
Append-only tables (labels, feedback) get a new part file per batch; a compaction writes one
file holding every row and then removes the files it merged. Between those two steps a raw
``pyarrow.dataset`` reader may see a row twice (never zero times); :meth:`Dataset.read_labels`
and :meth:`Dataset.read_feedback` drop such duplicates by their unique id.
"""

from __future__ import annotations

import fcntl
import json
import time
import uuid
from collections.abc import Iterable, Sequence
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from coactive import __version__
from coactive.datasets.candidates import CandidateSet
from coactive.datasets.io import (
    atomic_write_json,
    part_files,
    part_key,
    part_name,
    read_part,
    read_table,
    write_parquet_atomic,
    write_table,
)
from coactive.datasets.schemas import (
    DATASET_TABLES,
    READABLE_VERSIONS,
    SCHEMA_VERSIONS,
    check_values,
    conform,
    features_to_table,
    table_to_phi,
    table_to_trajectories,
    trajectories_to_table,
)
from coactive.errors import DatasetError, SchemaVersionError
from coactive.simulation.trajectory import Trajectory

MANIFEST = "dataset.json"
FORMAT = "coactive.dataset"
PER_TASK_TABLES = ("trajectories", "features", "renders")


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _task_order(task_ids: Iterable[str]) -> list[str]:
    """Catalogue order (base tasks, then variants), unknown ids last in name order."""
    from coactive.simulation.catalogue import catalogue

    rank = {t.task_id: i for i, t in enumerate(catalogue(include_variants=True))}
    return sorted(set(task_ids), key=lambda t: (rank.get(t, len(rank)), t))


class Dataset:
    """A dataset directory. ``Dataset(path)`` opens an existing one; :meth:`create` makes or
    reopens one for writing."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not (self.path / MANIFEST).is_file():
            raise DatasetError(
                f"{self.path} is not a dataset (no {MANIFEST}); build one with "
                f"`coactive generate --out {self.path}`"
            )
        self._check_manifest(self.manifest())

    # Manifest ----------------------------------------------------------------------------

    @classmethod
    def create(cls, path: str | Path, generation: dict[str, Any] | None = None) -> Dataset:
        """Create the dataset directory (or open the existing one). ``generation`` holds the
        parameters the data is made with (seed, candidates per task); a dataset made with other
        parameters refuses to take more data with :class:`DatasetError`."""
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        for t in DATASET_TABLES:
            (path / t).mkdir(exist_ok=True)
        with _locked(path):
            mf = path / MANIFEST
            if not mf.is_file():
                atomic_write_json(
                    mf,
                    {
                        "format": FORMAT,
                        "package_version": __version__,
                        "schema_versions": dict(SCHEMA_VERSIONS),
                        "generation": dict(generation) if generation else None,
                        "created_at": _now(),
                        "tasks": {},
                    },
                )
        ds = cls(path)
        if generation:
            ds._claim_generation(dict(generation))
        return ds

    def manifest(self) -> dict[str, Any]:
        """The manifest as last written."""
        try:
            return json.loads((self.path / MANIFEST).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise DatasetError(f"cannot read {self.path / MANIFEST}: {exc}") from None

    def _check_manifest(self, m: dict[str, Any]) -> None:
        if m.get("format") != FORMAT:
            raise DatasetError(
                f"{self.path / MANIFEST}: format {m.get('format')!r}, expected {FORMAT!r}"
            )
        found = m.get("schema_versions") or {}
        for table in DATASET_TABLES:  # a study's tables (rounds, trace, cells) live elsewhere
            expected = SCHEMA_VERSIONS[table]
            readable = READABLE_VERSIONS.get(table, (expected,))
            if table in found and int(found[table]) not in readable:
                raise SchemaVersionError(
                    f"table {table!r} of {self.path}: found schema version {found[table]}, "
                    f"expected {expected}; regenerate the dataset with this version of coactive"
                )

    def _update(self, fn) -> dict[str, Any]:
        with _locked(self.path):
            m = self.manifest()
            fn(m)
            m["package_version"] = __version__
            atomic_write_json(self.path / MANIFEST, m)
            return m

    def _claim_generation(self, generation: dict[str, Any]) -> None:
        def claim(m: dict[str, Any]) -> None:
            old = m.get("generation")
            if old is None:
                m["generation"] = generation
                return
            # A parameter the manifest does not record (an older manifest) is adopted.
            diff = {k: (old[k], v) for k, v in generation.items() if k in old and old[k] != v}
            if diff:
                what = ", ".join(
                    f"{k}={a!r} (this run: {b!r})" for k, (a, b) in sorted(diff.items())
                )
                raise DatasetError(
                    f"{self.path} was generated with {what}; mixing parameters would give an "
                    "inconsistent dataset: use the same parameters to resume, or another --out"
                )
            m["generation"] = {**old, **generation}

        self._update(claim)

    @property
    def generation(self) -> dict[str, Any] | None:
        return self.manifest().get("generation")

    def task_status(self) -> dict[str, dict[str, Any]]:
        """Per-task entries of the manifest (``status``, ``n_candidates``, ``rendered``, ...)."""
        return dict(self.manifest().get("tasks") or {})

    def mark_task(self, task_id: str, **info: Any) -> None:
        """Record ``info`` (for example ``status="done"``) for ``task_id`` in the manifest."""

        def mark(m: dict[str, Any]) -> None:
            m.setdefault("tasks", {})[task_id] = {**info, "updated_at": _now()}

        self._update(mark)

    # Per-task tables -----------------------------------------------------------------------

    def table_dir(self, table: str) -> Path:
        if table not in DATASET_TABLES:
            raise DatasetError(
                f"unknown dataset table {table!r}; known: {', '.join(DATASET_TABLES)}"
            )
        return self.path / table

    def part_path(self, table: str, task_id: str) -> Path:
        return self.table_dir(table) / part_name(task_id)

    def has_part(self, table: str, task_id: str) -> bool:
        return self.part_path(table, task_id).is_file()

    def write_table(self, table: str, task_id: str, data: pa.Table) -> Path:
        """Replace ``task_id``'s part of a per-task table with ``data`` atomically."""
        if table not in PER_TASK_TABLES:
            raise DatasetError(
                f"{table!r} is not a per-task table; use append_labels/append_feedback"
            )
        ids = set(data.column("task_id").to_pylist())
        if ids - {task_id}:
            raise DatasetError(
                f"{table} rows for task {task_id!r} name other tasks: {sorted(ids - {task_id})}"
            )
        return write_table(self.table_dir(table), task_id, data, table)

    def write_trajectories(self, task_id: str, trajectories: Sequence[Trajectory]) -> Path:
        """Write ``task_id``'s candidates, in planner order."""
        return self.write_table("trajectories", task_id, trajectories_to_table(trajectories))

    def write_features(self, task_id: str, features: Any, phi: np.ndarray | None = None) -> Path:
        """Write ``task_id``'s features: a FeatureSet (``.trajectory_ids``, ``.phi``), or ids
        and an (n, 219) array."""
        if phi is None:
            ids, phi = getattr(features, "trajectory_ids", None), getattr(features, "phi", None)
            if ids is None or phi is None:
                raise DatasetError("write_features needs a FeatureSet or (trajectory_ids, phi)")
        else:
            ids = features
        return self.write_table("features", task_id, features_to_table(task_id, list(ids), phi))

    def write_renders(self, task_id: str, renders: pa.Table | Sequence[dict[str, Any]]) -> Path:
        """Write ``task_id``'s render records (``video_path`` relative to the dataset)."""
        table = renders if isinstance(renders, pa.Table) else pa.Table.from_pylist(list(renders))
        for rel in table.column("video_path").to_pylist():
            self.resolve_media(rel)  # refuses paths that leave the dataset
        return self.write_table("renders", task_id, table)

    def _per_task(self, table: str, task_ids: Iterable[str] | None) -> list[Path]:
        if task_ids is None:
            return part_files(self.table_dir(table))
        paths = [self.part_path(table, t) for t in task_ids]
        missing = [part_key(p.name) for p in paths if not p.is_file()]
        if missing:
            raise DatasetError(f"{self.path}: no {table} for tasks {missing}")
        return paths

    def read_table(self, table: str, task_ids: Iterable[str] | None = None, **kw: Any) -> pa.Table:
        """A whole table (per-task tables optionally limited to ``task_ids``)."""
        if table in PER_TASK_TABLES:
            return read_table(
                self.table_dir(table), table, files=self._per_task(table, task_ids), **kw
            )
        out = read_table(self.table_dir(table), table, **kw)
        if task_ids is not None:
            out = out.filter(pc.is_in(out.column("task_id"), pa.array(list(task_ids), pa.string())))
        return out

    def read_trajectories(self, task_ids: Iterable[str] | None = None) -> list[Trajectory]:
        """Trajectories of ``task_ids`` (default every task), task by task in planner order."""
        return table_to_trajectories(self.read_table("trajectories", task_ids))

    def read_features(self, task_ids: Iterable[str] | None = None) -> pa.Table:
        """The ``features`` table (trajectory_id, task_id, phi_o, phi_e)."""
        return self.read_table("features", task_ids)

    def read_renders(self, task_ids: Iterable[str] | None = None) -> pa.Table:
        return self.read_table("renders", task_ids)

    def task_ids(self) -> list[str]:
        """Tasks with both trajectories and features, in catalogue order."""
        have = [
            set(part_key(p.name) for p in part_files(self.table_dir(t)))
            for t in ("trajectories", "features")
        ]
        return _task_order(have[0] & have[1])

    def has_variants(self) -> bool:
        """Whether the dataset holds a generalisation variant (``~object``, ``~env``, ``~both``)."""
        return any("~" in t for t in self.task_ids())

    def candidate_set(self, task_id: str, with_trajectories: bool = False) -> CandidateSet:
        """The candidates of ``task_id`` with their features (and geometry, if asked)."""
        from coactive.simulation.catalogue import get_task

        feats = (
            read_part(self.part_path("features", task_id), "features")
            if self.has_part("features", task_id)
            else None
        )
        if feats is None:
            raise DatasetError(
                f"{self.path}: no features for task {task_id!r}; "
                f"tasks here: {', '.join(self.task_ids()) or 'none'}"
            )
        ids, phi = table_to_phi(feats)
        trajs = None
        if with_trajectories:
            by_id = {t.trajectory_id: t for t in self.read_trajectories([task_id])}
            missing = [i for i in ids if i not in by_id]
            if missing:
                raise DatasetError(
                    f"{self.path}: task {task_id!r} has features but no trajectories "
                    f"for {missing[:5]}"
                )
            trajs = tuple(by_id[i] for i in ids)
        return CandidateSet(
            task=get_task(task_id), trajectory_ids=tuple(ids), phi=phi, trajectories=trajs
        )

    def candidate_sets(
        self, task_ids: Iterable[str] | None = None, with_trajectories: bool = False
    ) -> list[CandidateSet]:
        """:meth:`candidate_set` for each of ``task_ids`` (default every task), in order."""
        ids = self.task_ids() if task_ids is None else list(task_ids)
        return [self.candidate_set(t, with_trajectories=with_trajectories) for t in ids]

    def resolve_media(self, relative: str) -> Path:
        """The absolute path of a media file named relative to the dataset; a path that would
        leave the dataset directory raises :class:`DatasetError`."""
        root = self.path.resolve()
        p = (root / relative).resolve()
        if Path(relative).is_absolute() or not p.is_relative_to(root):
            raise DatasetError(f"media path {relative!r} leaves the dataset directory")
        return p

    # Append-only tables --------------------------------------------------------------------

    def _append(self, table: str, data: pa.Table | Sequence[dict[str, Any]]) -> Path:
        t = data if isinstance(data, pa.Table) else pa.Table.from_pylist(list(data))
        t = conform(t, table)
        check_values(t, table)
        # Time-ordered, unique names: part files sort in write order.
        key = f"{time.time_ns():020d}-{uuid.uuid4().hex[:12]}"
        return write_parquet_atomic(self.table_dir(table) / part_name(key), t)

    def append_labels(self, labels: pa.Table | Sequence[dict[str, Any]]) -> Path:
        """Add a batch of labels as one new part file, durably (fsynced) before returning."""
        return self._append("labels", labels)

    def append_feedback(self, events: pa.Table | Sequence[dict[str, Any]]) -> Path:
        """Add a batch of feedback events as one new part file, durably."""
        return self._append("feedback", events)

    def read_labels(self) -> pa.Table:
        """Every label, each ``label_id`` once, in write order."""
        return self._read_unique_files("labels", part_files(self.table_dir("labels")))

    def read_feedback(self) -> pa.Table:
        """Every feedback event, each ``event_id`` once, in write order."""
        return self._read_unique_files("feedback", part_files(self.table_dir("feedback")))

    def compact(self, table: str) -> Path | None:
        """Merge an append-only table's part files into one (atomically written before the
        merged files are removed); returns the new file, or None when there was nothing to do."""
        if table not in ("labels", "feedback"):
            raise DatasetError(f"only labels and feedback are compacted, not {table!r}")
        with _locked(self.path, name=f".{table}.compact.lock"):
            files = part_files(self.table_dir(table))
            if len(files) < 2:
                return None
            merged = self._read_unique_files(table, files)
            # Named to sort right after the newest merged file, before any later append.
            key = part_key(files[-1].name) + "-c"
            out = write_parquet_atomic(self.table_dir(table) / part_name(key), merged)
            for f in files:
                f.unlink()
            return out

    def _read_unique_files(self, table: str, files: list[Path]) -> pa.Table:
        key = "label_id" if table == "labels" else "event_id"
        t = read_table(self.table_dir(table), table, files=files)
        if t.num_rows == 0:
            return t
        # Keep each id's first occurrence (duplicates only arise mid-compaction).
        keep = pa.array(np.arange(t.num_rows) == np.array(_first_index(t.column(key).to_pylist())))
        return t.filter(keep)


def _first_index(keys: list[Any]) -> list[int]:
    first: dict[Any, int] = {}
    return [first.setdefault(k, i) for i, k in enumerate(keys)]


@contextmanager
def _locked(path: Path, name: str = ".dataset.lock"):
    """An exclusive advisory lock on the dataset (manifest read-modify-write, compaction)."""
    with open(Path(path) / name, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


__all__ = ["MANIFEST", "PER_TASK_TABLES", "Dataset"]
