"""Atomic, versioned table I/O: crash safety and readability by every reader."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from coactive.datasets import io, schemas
from coactive.errors import SchemaVersionError
from tests.datasets.fakes import make_trajectory


def _table(rng, n, task="m01-cereal"):
    return schemas.trajectories_to_table([make_trajectory(rng, task, i) for i in range(n)])


def test_part_names_round_trip_and_are_visible_to_pyarrow():
    for key in ("m01-cereal", "m01-cereal~object", "weird/key with space"):
        name = io.part_name(key)
        assert "/" not in name and not name.startswith((".", "_"))
        assert io.part_key(name) == key


def test_interrupted_write_leaves_old_data(tmp_path, rng, monkeypatch):
    old = _table(rng, 3)
    path = io.write_table(tmp_path, "m01-cereal", old, "trajectories")
    new = _table(rng, 5)

    def boom(table, where):
        pq.write_table(table, where)  # the temp file is fully written ...
        raise OSError("disk on fire")  # ... and then the writer dies

    monkeypatch.setattr(io, "_write_parquet_file", boom)
    with pytest.raises(OSError, match="disk on fire"):
        io.write_table(tmp_path, "m01-cereal", new, "trajectories")
    assert sorted(os.listdir(tmp_path)) == [path.name]  # no temp file left behind
    assert io.read_table(tmp_path, "trajectories").equals(old)


def test_killed_writer_leaves_old_data(tmp_path, rng):
    """SIGKILL a process half-way through writing a large replacement part file."""
    old = _table(rng, 3)
    io.write_table(tmp_path, "m01-cereal", old, "trajectories")
    script = textwrap.dedent(f"""
        import os, signal, pyarrow.parquet as pq
        from coactive.datasets import io
        from tests.datasets.fakes import make_trajectory
        from coactive.datasets.schemas import trajectories_to_table
        import numpy as np
        real = pq.write_table
        def dying(table, where, **kw):
            real(table, where, **kw)
            os.kill(os.getpid(), signal.SIGKILL)   # after the temp file, before the rename
        io._write_parquet_file = lambda t, w: dying(t, w)
        rng = np.random.default_rng(1)
        t = trajectories_to_table([make_trajectory(rng, "m01-cereal", i) for i in range(50)])
        io.write_table({str(tmp_path)!r}, "m01-cereal", t, "trajectories")
    """)
    proc = subprocess.run([sys.executable, "-c", script], cwd=os.getcwd(), capture_output=True)
    assert proc.returncode == -9, proc.stderr.decode()[-2000:]
    # The orphaned temp file is hidden from every reader; the old part is intact.
    assert any(n.startswith(".") for n in os.listdir(tmp_path))
    assert io.read_table(tmp_path, "trajectories").equals(old)
    import pyarrow.dataset as pads

    assert pads.dataset(tmp_path).to_table().num_rows == 3


def test_wrong_version_on_disk_is_refused(tmp_path, rng):
    t = _table(rng, 2)
    s = t.schema.with_metadata({**t.schema.metadata, schemas.VERSION_KEY: b"0"})
    pq.write_table(t.replace_schema_metadata(s.metadata), tmp_path / io.part_name("x"))
    with pytest.raises(SchemaVersionError) as e:
        io.read_table(tmp_path, "trajectories")
    assert "trajectories" in str(e.value) and "found schema version 0" in str(e.value)


def test_empty_table_dir_reads_as_empty_declared_schema(tmp_path):
    t = io.read_table(tmp_path / "missing", "labels")
    assert t.num_rows == 0 and t.schema.names == schemas.schema("labels").names


def test_atomic_json(tmp_path):
    io.atomic_write_json(tmp_path / "m.json", {"a": 1})
    io.atomic_write_json(tmp_path / "m.json", {"a": 2})
    assert (tmp_path / "m.json").read_text().strip().startswith("{")
    assert os.listdir(tmp_path) == ["m.json"]
    import json

    assert json.loads((tmp_path / "m.json").read_text()) == {"a": 2}


def test_read_table_filter_and_columns(tmp_path, rng):
    import pyarrow.dataset as pads

    io.write_table(tmp_path, "a", _table(rng, 3, "m01-cereal"), "trajectories")
    io.write_table(tmp_path, "b", _table(rng, 2, "e01-eggs"), "trajectories")
    t = io.read_table(
        tmp_path,
        "trajectories",
        columns=["trajectory_id"],
        filter=pads.field("task_id") == "e01-eggs",
    )
    assert t.column("trajectory_id").to_pylist() == ["e01-eggs/0", "e01-eggs/1"]
    assert isinstance(t, pa.Table)
