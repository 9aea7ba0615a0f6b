"""The labels table's version 2 (the ``repeat`` column) reads datasets written with version 1:
their rows read as not repeats, beside version-2 rows; a version this code does not know is
still refused."""

from __future__ import annotations

import datetime as dt
import json

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from coactive.datasets import Dataset
from coactive.datasets.schemas import SCHEMA_KEY, VERSION_KEY, schema
from coactive.errors import SchemaVersionError
from coactive.labeling.service.store import read_snapshot


def _v1_table(n: int, version: bytes = b"1") -> pa.Table:
    v2 = schema("labels")
    fields = [f for f in v2 if f.name != "repeat"]
    now = dt.datetime(2024, 1, 1, tzinfo=dt.UTC)
    rows = [{"label_id": f"old{i}", "trajectory_id": f"t/{i}", "task_id": "t", "labeller": "x",
             "source": "human", "rating": 3, "created_at": now, "persona": None, "seed": None}
            for i in range(n)]
    s = pa.schema(fields, metadata={SCHEMA_KEY: b"labels", VERSION_KEY: version})
    return pa.Table.from_pylist(rows, schema=s)


def test_a_version_1_dataset_reads_and_takes_version_2_rows(tmp_path):
    ds = Dataset.create(tmp_path / "ds")
    m = json.loads((ds.path / "dataset.json").read_text())
    m["schema_versions"]["labels"] = 1  # as a dataset made before the repeat column
    (ds.path / "dataset.json").write_text(json.dumps(m))
    pq.write_table(_v1_table(3), ds.path / "labels" / "part-0000-old.parquet")
    ds = Dataset(ds.path)
    t = ds.read_labels()
    assert t.num_rows == 3 and t.column("repeat").to_pylist() == [False] * 3
    assert read_snapshot(ds.path, "labels").column("repeat").to_pylist() == [False] * 3
    # a writer that leaves the new column out gets its default; one that sets it keeps it
    now = dt.datetime.now(dt.UTC)
    row = {"label_id": "new", "trajectory_id": "t/0", "task_id": "t", "labeller": "x",
           "source": "human", "rating": 4, "created_at": now, "persona": None, "seed": None}
    ds.append_labels([row])
    ds.append_labels([{**row, "label_id": "again", "repeat": True}])
    got = {r["label_id"]: r["repeat"] for r in ds.read_labels().to_pylist()}
    assert got == {"old0": False, "old1": False, "old2": False, "new": False, "again": True}


def test_an_unknown_version_is_still_refused(tmp_path):
    ds = Dataset.create(tmp_path / "ds")
    pq.write_table(_v1_table(1, b"7"), ds.path / "labels" / "part-0000-x.parquet")
    with pytest.raises(SchemaVersionError, match="version 7"):
        ds.read_labels()
