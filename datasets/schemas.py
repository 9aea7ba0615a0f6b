"""The Arrow schemas of every table coactive writes, declared once and versioned.

A dataset directory holds the tables ``trajectories``, ``features``, ``renders``, ``labels`` and
``feedback``; a study's RUN directory holds ``rounds`` (the results), ``trace`` (what was shown
and answered per round) and ``cells`` (one row per finished cell). Each Parquet file carries
its table's name and schema version in the Arrow schema metadata (``coactive.schema``,
``coactive.version``) so that a reader can refuse a file written by an incompatible version
(:class:`coactive.errors.SchemaVersionError`) instead of misreading it.

Bump a table's entry in :data:`SCHEMA_VERSIONS` whenever its columns or their meaning change.
Where older files stay readable, :data:`READABLE_VERSIONS` lists the versions a reader accepts
and :data:`ADDED_COLUMNS` the columns added since, with the value an older file's rows take
(readers fill it in, and a writer may leave such a column out: :func:`conform` fills it too).

This module also converts between the project's records and Arrow tables:
:func:`trajectories_to_table` / :func:`table_to_trajectories` (lossless round trip) and
:func:`features_to_table` / :func:`table_to_phi`.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np
import pyarrow as pa

from coactive.errors import DatasetError, SchemaVersionError
from coactive.simulation.feature_layout import FEATURE_GROUPS, PHI_DIM, PHI_E_DIM, PHI_O_DIM
from coactive.simulation.trajectory import Trajectory

SCHEMA_KEY = b"coactive.schema"
VERSION_KEY = b"coactive.version"

SCHEMA_VERSIONS: dict[str, int] = {
    "trajectories": 1,
    "features": 1,
    "renders": 1,
    "labels": 2,
    "feedback": 1,
    "rounds": 2,
    "trace": 2,
    "cells": 2,
}
"""The version of each table this code writes (and reads)."""

READABLE_VERSIONS: dict[str, tuple[int, ...]] = {
    "labels": (1, 2),
    "rounds": (1, 2),
    "trace": (1, 2),
    "cells": (1, 2),
}
"""Older versions still read (upgraded on reading with :data:`ADDED_COLUMNS`); a table not
listed reads its :data:`SCHEMA_VERSIONS` version only."""

ADDED_COLUMNS: dict[str, dict[str, tuple[int, object]]] = {
    "labels": {"repeat": (2, False)},
    # the round's task in a context stream (null: the cell's own task_id)
    "rounds": {"context_task": (2, None)},
    "trace": {"context_task": (2, None)},
    # the cell's wall time (unknown for older runs)
    "cells": {"seconds": (2, None)},
}
"""table -> column -> (the version that added it, the value rows of older files take; None:
they stay null)."""

DATASET_TABLES: tuple[str, ...] = ("trajectories", "features", "renders", "labels", "feedback")
"""The tables of a dataset directory (``rounds`` lives in a study's RUN directory)."""

LABEL_SOURCES: tuple[str, ...] = ("human", "simulated")
FEEDBACK_KINDS: tuple[str, ...] = ("rerank", "pairwise", "zerog", "alpha")
PREFERENCES: tuple[str, ...] = ("better", "worse", "equal")

_POSE = pa.list_(pa.float64(), 7)
_TS = pa.timestamp("us", tz="UTC")

_FIELDS: dict[str, list[pa.Field]] = {
    "trajectories": [
        pa.field("task_id", pa.string(), nullable=False),
        pa.field("trajectory_id", pa.string(), nullable=False),
        pa.field("arm", pa.string(), nullable=False),
        pa.field("waypoints", pa.list_(_POSE), nullable=False),  # (N, 7) joint angles, rad
        pa.field("times", pa.list_(pa.float64()), nullable=False),  # (N,) seconds
        pa.field("item_poses", pa.list_(_POSE), nullable=False),  # (N, 7) x y z qw qx qy qz
        pa.field("planner", pa.string(), nullable=False),
        pa.field("seed", pa.int64(), nullable=False),
        pa.field("family", pa.string(), nullable=False),
        pa.field("meta", pa.string(), nullable=False),  # JSON object
    ],
    "features": [
        pa.field("trajectory_id", pa.string(), nullable=False),
        pa.field("task_id", pa.string(), nullable=False),
        pa.field("phi_o", pa.list_(pa.float64(), PHI_O_DIM), nullable=False),
        pa.field("phi_e", pa.list_(pa.float64(), PHI_E_DIM), nullable=False),
    ],
    "renders": [
        pa.field("trajectory_id", pa.string(), nullable=False),
        pa.field("task_id", pa.string(), nullable=False),
        pa.field("video_path", pa.string(), nullable=False),  # relative to the dataset directory
        pa.field("width", pa.int32(), nullable=False),
        pa.field("height", pa.int32(), nullable=False),
        pa.field("fps", pa.float64(), nullable=False),
        pa.field("frame_count", pa.int32(), nullable=False),
        pa.field("codec", pa.string(), nullable=False),
    ],
    "labels": [
        pa.field("label_id", pa.string(), nullable=False),
        pa.field("trajectory_id", pa.string(), nullable=False),
        pa.field("task_id", pa.string(), nullable=False),
        pa.field("labeller", pa.string(), nullable=False),
        pa.field("source", pa.string(), nullable=False),  # human | simulated
        pa.field("rating", pa.int8(), nullable=False),  # Likert 1-5
        pa.field("created_at", _TS, nullable=False),
        pa.field("persona", pa.string(), nullable=True),  # simulated labellers only
        pa.field("seed", pa.int64(), nullable=True),  # simulated labellers only
        # v2: an unannounced re-showing of a trajectory this labeller had rated (test-retest);
        # never counted in a consensus. Files of v1 read as false.
        pa.field("repeat", pa.bool_(), nullable=True),
    ],
    "feedback": [
        pa.field("event_id", pa.string(), nullable=False),
        pa.field("task_id", pa.string(), nullable=False),
        pa.field("labeller", pa.string(), nullable=False),
        pa.field("source", pa.string(), nullable=False),  # human | simulated
        pa.field("kind", pa.string(), nullable=False),  # rerank | pairwise | zerog | alpha
        pa.field(
            "shown_id", pa.string(), nullable=False
        ),  # the trajectory shown (top of the ranking)
        pa.field("feedback_id", pa.string(), nullable=False),  # the one the user gave back
        pa.field("other_id", pa.string(), nullable=True),  # pairwise: the second trajectory
        pa.field("preference", pa.string(), nullable=True),  # pairwise: better | worse | equal
        pa.field("created_at", _TS, nullable=False),
        pa.field("alpha_achieved", pa.float64(), nullable=True),
        pa.field("xi", pa.float64(), nullable=True),
        pa.field("meta", pa.string(), nullable=True),  # JSON object, free-form
    ],
    "rounds": [
        pa.field("study", pa.string(), nullable=False),
        pa.field("algorithm", pa.string(), nullable=False),
        pa.field("user", pa.string(), nullable=False),
        pa.field("persona", pa.string(), nullable=True),
        pa.field("alpha", pa.float64(), nullable=False),
        pa.field("noise", pa.float64(), nullable=False),
        pa.field("feedback", pa.string(), nullable=False),
        pa.field("task_id", pa.string(), nullable=False),
        pa.field("activity", pa.string(), nullable=False),
        pa.field("seed", pa.int64(), nullable=False),
        pa.field("round", pa.int32(), nullable=False),  # from 1
        pa.field("context_task", pa.string(), nullable=True),  # the round's task (v2)
        pa.field("regret", pa.float64(), nullable=False),
        pa.field("avg_regret", pa.float64(), nullable=False),  # REG_T so far
        pa.field("ndcg1", pa.float64(), nullable=False),
        pa.field("ndcg3", pa.float64(), nullable=False),
        pa.field("alpha_achieved", pa.float64(), nullable=True),
        pa.field("xi", pa.float64(), nullable=True),
        pa.field("bound", pa.float64(), nullable=True),
    ],
    "trace": [
        pa.field("algorithm", pa.string(), nullable=False),
        pa.field("persona", pa.string()),
        pa.field("alpha", pa.float64(), nullable=False),
        pa.field("noise", pa.float64(), nullable=False),
        pa.field("task_id", pa.string(), nullable=False),
        pa.field("seed", pa.int64(), nullable=False),
        pa.field("round", pa.int32(), nullable=False),
        pa.field("context_task", pa.string()),  # the round's task (v2)
        pa.field("top_trajectory_id", pa.string(), nullable=False),
        pa.field("feedback_kind", pa.string(), nullable=False),
        pa.field("feedback_id", pa.string()),
        pa.field("satisfied", pa.bool_(), nullable=False),
    ],
    "cells": [
        pa.field("algorithm", pa.string(), nullable=False),
        pa.field("user", pa.string(), nullable=False),
        pa.field("persona", pa.string()),
        pa.field("alpha", pa.float64(), nullable=False),
        pa.field("noise", pa.float64(), nullable=False),
        pa.field("feedback", pa.string(), nullable=False),
        pa.field("task_id", pa.string(), nullable=False),
        pa.field("activity", pa.string(), nullable=False),
        pa.field("seed", pa.int64(), nullable=False),
        pa.field("cell", pa.string(), nullable=False),
        pa.field("C", pa.float64()),
        pa.field("rounds_played", pa.int32(), nullable=False),
        pa.field("satisfied_round", pa.int32()),
        pa.field("n_rerank", pa.int32(), nullable=False),
        pa.field("n_zerog", pa.int32(), nullable=False),
        pa.field("n_alpha", pa.int32(), nullable=False),
        pa.field("final_top_id", pa.string(), nullable=False),
        pa.field("self_score", pa.float64(), nullable=False),
        pa.field("cross_scores", pa.string(), nullable=False),  # JSON {persona: score}
        pa.field("R", pa.float64(), nullable=False),
        pa.field("norm_w", pa.float64()),
        pa.field("seconds", pa.float64()),  # the cell's wall time (v2)
        pa.field("batch", pa.string(), nullable=False),
    ],
}


def _extra_metadata(name: str) -> dict[bytes, bytes]:
    if name == "features":
        layout = {g: [s.start, s.stop] for g, s in FEATURE_GROUPS.items()}
        return {
            b"coactive.feature_groups": json.dumps(layout).encode(),
            b"coactive.phi_layout": json.dumps(
                {"phi_o": [0, PHI_O_DIM], "phi_e": [PHI_O_DIM, PHI_DIM]}
            ).encode(),
        }
    return {}


def schema(name: str) -> pa.Schema:
    """The declared schema of table ``name``, with its name and version in the metadata."""
    try:
        fields = _FIELDS[name]
    except KeyError:
        raise DatasetError(f"unknown table {name!r}; known: {', '.join(_FIELDS)}") from None
    meta = {SCHEMA_KEY: name.encode(), VERSION_KEY: str(SCHEMA_VERSIONS[name]).encode()}
    meta.update(_extra_metadata(name))
    return pa.schema(fields, metadata=meta)


def check_schema(found: pa.Schema, name: str, where: str = "") -> None:
    """Raise :class:`SchemaVersionError` unless ``found`` was written as table ``name`` at the
    version this code reads."""
    meta = found.metadata or {}
    place = f" in {where}" if where else ""
    got_name = meta.get(SCHEMA_KEY, b"").decode() or None
    got_version = meta.get(VERSION_KEY, b"").decode() or None
    expected = str(SCHEMA_VERSIONS[name])
    readable = {str(v) for v in READABLE_VERSIONS.get(name, (SCHEMA_VERSIONS[name],))}
    if got_name != name:
        raise SchemaVersionError(
            f"table {name!r}{place}: expected a file of schema {name!r} version {expected}, "
            f"found schema {got_name!r} version {got_version!r}"
        )
    if got_version != expected and got_version not in readable:
        raise SchemaVersionError(
            f"table {name!r}{place}: found schema version {got_version}, expected {expected}; "
            "regenerate the dataset with this version of coactive"
        )


def conform(table: pa.Table, name: str) -> pa.Table:
    """``table`` with exactly the declared columns of ``name``, in order, cast to the declared
    types and carrying the declared metadata; a missing or unexpected column raises
    :class:`DatasetError` naming it."""
    target = schema(name)
    have = set(table.column_names)
    want = [f.name for f in target]
    added = ADDED_COLUMNS.get(name, {})
    fill = [c for c in want if c not in have and c in added]
    for c in fill:  # a column added in a later version: the value older rows take
        table = table.append_column(
            c, pa.array([added[c][1]] * table.num_rows, target.field(c).type))
    have |= set(fill)
    missing = [c for c in want if c not in have]
    extra = sorted(have - set(want))
    if missing or extra:
        raise DatasetError(
            f"table {name!r}: missing columns {missing}, unexpected columns {extra}; "
            f"expected {want}"
        )
    cols = []
    for f in target:
        col = table.column(f.name)
        if not col.type.equals(f.type):
            try:
                col = col.cast(f.type)
            except (pa.ArrowInvalid, pa.ArrowNotImplementedError) as exc:
                raise DatasetError(
                    f"table {name!r}, column {f.name!r}: expected {f.type}, "
                    f"found {col.type} ({exc})"
                ) from None
        if not f.nullable and col.null_count:
            raise DatasetError(f"table {name!r}, column {f.name!r}: {col.null_count} nulls")
        cols.append(col)
    return pa.Table.from_arrays(cols, schema=target)


def fill_added(table: pa.Table, name: str) -> pa.Table:
    """``table`` (read with the declared schema) with the nulls of columns added since an older
    version replaced by the value those rows take (:data:`ADDED_COLUMNS`)."""
    for col, (_, default) in ADDED_COLUMNS.get(name, {}).items():
        if default is not None and col in table.column_names and table.column(col).null_count:
            import pyarrow.compute as pc

            i = table.column_names.index(col)
            table = table.set_column(i, table.schema.field(col),
                                     pc.fill_null(table.column(col), default))
    return table


def check_values(table: pa.Table, name: str) -> None:
    """Value checks the types cannot express (Likert range, enumerations); raises
    :class:`DatasetError` naming the column, the allowed values and an offending one."""
    import pyarrow.compute as pc

    def enum(col: str, allowed: Sequence[str], nullable: bool = False) -> None:
        values = table.column(col)
        ok = pc.is_in(values, value_set=pa.array(list(allowed), pa.string()))
        if nullable:
            ok = pc.or_kleene(ok, pc.is_null(values))
        bad = pc.filter(values, pc.invert(pc.fill_null(ok, False)))
        if len(bad):
            raise DatasetError(
                f"table {name!r}, column {col!r}: {bad[0].as_py()!r} is not one of {list(allowed)}"
            )

    def unique(col: str) -> None:
        values = table.column(col)
        if pc.count_distinct(values).as_py() != len(values):
            raise DatasetError(f"table {name!r}: column {col!r} holds duplicate values")

    if name == "labels":
        r = table.column("rating")
        if len(r) and (pc.min(r).as_py() < 1 or pc.max(r).as_py() > 5):
            raise DatasetError(f"table 'labels': rating must be 1-5, found {pc.min_max(r).as_py()}")
        enum("source", LABEL_SOURCES)
        unique("label_id")
    elif name == "feedback":
        enum("source", LABEL_SOURCES)
        enum("kind", FEEDBACK_KINDS)
        enum("preference", PREFERENCES, nullable=True)
        unique("event_id")


# Records <-> tables ------------------------------------------------------------------------


def _nested(arrays: Sequence[np.ndarray], width: int | None) -> pa.Array:
    """A list<fixed_size_list<width>> (or list<float64> when ``width`` is None) column from
    per-row numpy arrays, built in one pass over the concatenated values."""
    lengths = np.fromiter((a.shape[0] for a in arrays), dtype=np.int64, count=len(arrays))
    offsets = np.zeros(len(arrays) + 1, dtype=np.int32)
    np.cumsum(lengths, out=offsets[1:])
    flat = (
        np.concatenate([np.asarray(a, dtype=np.float64).reshape(-1) for a in arrays])
        if arrays
        else np.zeros(0)
    )
    values: pa.Array = pa.array(flat, type=pa.float64())
    if width is not None:
        values = pa.FixedSizeListArray.from_arrays(values, width)
    return pa.ListArray.from_arrays(pa.array(offsets, type=pa.int32()), values)


def _unnest(col: pa.ChunkedArray | pa.Array, width: int | None) -> list[np.ndarray]:
    arr = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    lengths = arr.value_lengths().to_numpy(zero_copy_only=False).astype(np.int64)
    inner = arr.flatten()
    if width is not None:
        inner = inner.flatten()
    flat = inner.to_numpy(zero_copy_only=False)
    if width is not None:
        flat = flat.reshape(-1, width)
    return np.split(flat, np.cumsum(lengths)[:-1]) if len(lengths) else []


def trajectories_to_table(trajectories: Sequence[Trajectory]) -> pa.Table:
    """The ``trajectories`` table of ``trajectories`` (one row each, in the given order)."""
    trajs = list(trajectories)
    ids = [t.trajectory_id for t in trajs]
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})
        raise DatasetError(f"duplicate trajectory ids: {dup}")
    cols = {
        "task_id": pa.array([t.task_id for t in trajs], pa.string()),
        "trajectory_id": pa.array(ids, pa.string()),
        "arm": pa.array([t.arm for t in trajs], pa.string()),
        "waypoints": _nested([t.waypoints for t in trajs], 7),
        "times": _nested([t.times for t in trajs], None),
        "item_poses": _nested([t.item_poses for t in trajs], 7),
        "planner": pa.array([t.planner for t in trajs], pa.string()),
        "seed": pa.array([int(t.seed) for t in trajs], pa.int64()),
        "family": pa.array([t.family for t in trajs], pa.string()),
        "meta": pa.array(
            [json.dumps(t.meta, sort_keys=True, default=_json_default) for t in trajs], pa.string()
        ),
    }
    return conform(pa.table(cols), "trajectories")


def _json_default(obj: object) -> object:
    # numpy scalars and arrays show up in planner meta (timings, counts)
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"meta value of type {type(obj).__name__} is not JSON serialisable")


def table_to_trajectories(table: pa.Table) -> list[Trajectory]:
    """The :class:`Trajectory` records of a ``trajectories`` table, in row order."""
    table = conform(table, "trajectories")
    wps = _unnest(table.column("waypoints"), 7)
    times = _unnest(table.column("times"), None)
    poses = _unnest(table.column("item_poses"), 7)
    py = {
        c: table.column(c).to_pylist()
        for c in ("task_id", "trajectory_id", "arm", "planner", "seed", "family", "meta")
    }
    return [
        Trajectory(
            trajectory_id=py["trajectory_id"][i],
            task_id=py["task_id"][i],
            arm=py["arm"][i],
            waypoints=wps[i],
            times=times[i],
            item_poses=poses[i],
            planner=py["planner"][i],
            seed=int(py["seed"][i]),
            family=py["family"][i],
            meta=json.loads(py["meta"][i]),
        )
        for i in range(table.num_rows)
    ]


def features_to_table(task_id: str, trajectory_ids: Sequence[str], phi: np.ndarray) -> pa.Table:
    """The ``features`` table of one task: row i is ``trajectory_ids[i]`` with ``phi[i]``
    split into phi_O (first 144) and phi_E (last 75)."""
    phi = np.ascontiguousarray(phi, dtype=np.float64)
    ids = list(trajectory_ids)
    if phi.shape != (len(ids), PHI_DIM):
        raise DatasetError(
            f"phi must be ({len(ids)}, {PHI_DIM}) for {len(ids)} ids, got {phi.shape}"
        )
    if not np.all(np.isfinite(phi)):
        bad = [ids[i] for i in np.flatnonzero(~np.all(np.isfinite(phi), axis=1))]
        raise DatasetError(f"features of {bad[:5]} hold NaN or inf")
    if len(set(ids)) != len(ids):
        raise DatasetError("duplicate trajectory ids in features")
    po = pa.FixedSizeListArray.from_arrays(pa.array(phi[:, :PHI_O_DIM].reshape(-1)), PHI_O_DIM)
    pe = pa.FixedSizeListArray.from_arrays(pa.array(phi[:, PHI_O_DIM:].reshape(-1)), PHI_E_DIM)
    return conform(
        pa.table(
            {
                "trajectory_id": pa.array(ids, pa.string()),
                "task_id": pa.array([task_id] * len(ids), pa.string()),
                "phi_o": po,
                "phi_e": pe,
            }
        ),
        "features",
    )


def table_to_phi(table: pa.Table) -> tuple[list[str], np.ndarray]:
    """(trajectory ids, (n, 219) phi) of a ``features`` table, in row order."""

    def dense(name: str, width: int) -> np.ndarray:
        arr = table.column(name).combine_chunks()
        return arr.flatten().to_numpy(zero_copy_only=False).reshape(-1, width)

    phi = np.hstack([dense("phi_o", PHI_O_DIM), dense("phi_e", PHI_E_DIM)])
    return table.column("trajectory_id").to_pylist(), phi


__all__ = [
    "ADDED_COLUMNS",
    "DATASET_TABLES",
    "FEEDBACK_KINDS",
    "LABEL_SOURCES",
    "PREFERENCES",
    "READABLE_VERSIONS",
    "SCHEMA_KEY",
    "SCHEMA_VERSIONS",
    "VERSION_KEY",
    "check_schema",
    "check_values",
    "conform",
    "features_to_table",
    "fill_added",
    "schema",
    "table_to_phi",
    "table_to_trajectories",
    "trajectories_to_table",
]
