"""The durable label store: group commit, segments to parts, recovery after a crash,
compaction, and a table that pyarrow.dataset can read at every moment."""

from __future__ import annotations

import shutil
import threading
import uuid
from pathlib import Path

import pyarrow.dataset as pads
import pytest

from coactive.datasets.dataset import Dataset
from coactive.labeling.service.store import LabelStore, read_snapshot, utc_now_us


def label(i: int, labeller: str = "alice") -> dict:
    return {"label_id": f"h-{uuid.uuid4().hex}", "trajectory_id": f"t{i}", "task_id": "m01-cereal",
            "labeller": labeller, "source": "human", "rating": 1 + i % 5,
            "created_at": utc_now_us(), "persona": None, "seed": None}


def event(i: int) -> dict:
    return {"event_id": f"h-{uuid.uuid4().hex}", "task_id": "m01-cereal", "labeller": "bob",
            "source": "human", "kind": "pairwise", "shown_id": f"t{i}", "feedback_id": f"t{i}",
            "other_id": f"t{i + 1}", "preference": "better", "created_at": utc_now_us(),
            "alpha_achieved": None, "xi": None, "meta": None}


def ids(root: Path, table: str = "labels") -> list[str]:
    col = "label_id" if table == "labels" else "event_id"
    t = pads.dataset(root / table).to_table()
    return t.column(col).to_pylist() if t.num_columns else []  # no part yet: no schema


def test_rows_acknowledged_are_in_parts_after_close(dataset):
    rows = [label(i) for i in range(50)]
    with LabelStore(dataset) as st:
        futs = [st.submit("labels", r) for r in rows]
        for f in futs:
            f.result(timeout=10)
        st.submit("feedback", event(0)).result(timeout=10)
        assert st.batches < len(rows) + 1  # concurrent submissions shared fsyncs
    assert sorted(ids(dataset)) == sorted(r["label_id"] for r in rows)
    assert len(ids(dataset, "feedback")) == 1
    assert not list((dataset / ".service" / "wal").glob("*.wal"))
    got = Dataset(dataset).read_labels().to_pylist()
    assert {r["label_id"]: r["rating"] for r in got} == {r["label_id"]: r["rating"] for r in rows}


def crash_image(dataset: Path, tmp_path: Path) -> Path:
    """What the disk holds if the process died right now: a copy of the directory taken
    while the store is live (acknowledged rows are fsynced, so they are in the copy)."""
    image = tmp_path / "crashed"
    shutil.copytree(dataset, image)
    return image


def test_crash_recovery_replays_the_log_once(dataset, tmp_path):
    st = LabelStore(dataset, flush_interval_s=60).open()
    try:
        acked = [st.submit("labels", label(i)).result(timeout=10)["label_id"] for i in range(20)]
        image = crash_image(dataset, tmp_path)
    finally:
        st.close()
    assert list((image / ".service" / "wal").glob("*.wal")), "rows should still be in the log"
    assert ids(image) == []  # not yet in a part...
    snapshot = read_snapshot(image, "labels").column("label_id").to_pylist()
    assert sorted(snapshot) == sorted(acked)
    with LabelStore(image):  # ...but start-up replays them, before any request
        assert sorted(ids(image)) == sorted(acked)
    assert sorted(ids(image)) == sorted(acked)  # and a second start adds nothing


def test_torn_last_record_is_dropped_and_the_rest_kept(dataset, tmp_path):
    st = LabelStore(dataset, flush_interval_s=60).open()
    try:
        acked = [st.submit("labels", label(i)).result(timeout=10)["label_id"] for i in range(5)]
        image = crash_image(dataset, tmp_path)
    finally:
        st.close()
    seg = next((image / ".service" / "wal").glob("*.wal"))
    with open(seg, "ab") as fh:
        fh.write(b'{"t":"labels","r":{"label_id":"h-torn","traj')  # died inside write()
    with LabelStore(image):
        pass
    assert sorted(ids(image)) == sorted(acked)


def test_crash_between_part_and_log_deletion_writes_no_duplicates(dataset, tmp_path):
    st = LabelStore(dataset, flush_interval_s=60).open()
    acked = [st.submit("labels", label(i)).result(timeout=10)["label_id"] for i in range(5)]
    image = crash_image(dataset, tmp_path)
    st.close()
    # the part of segment 1 landed (from the clean close) but the segment was still there
    seg = next((image / ".service" / "wal").glob("*.wal"))
    shutil.copy(dataset / "labels" / "part-human-s00000001.parquet", image / "labels")
    assert seg.name == "00000001.wal"
    with LabelStore(image):
        pass
    assert sorted(ids(image)) == sorted(acked)


def test_compaction_merges_parts_and_keeps_simulated_ones(dataset, tmp_path):
    sim = dict(label(999, labeller="sim-1"), source="simulated", persona="careful", seed=7)
    Dataset(dataset).append_labels([sim])
    st = LabelStore(dataset, flush_rows=3, flush_interval_s=60, compact_parts=4).open()
    acked = []
    for i in range(30):  # one at a time: a segment every 3 rows -> 10 parts -> compactions
        acked.append(st.submit("labels", label(i)).result(timeout=10)["label_id"])
    st.close()
    names = sorted(p.name for p in (dataset / "labels").glob("part-*.parquet"))
    human = [n for n in names if n.startswith("part-human-")]
    assert len(human) < 4 and any(n.startswith("part-human-c") for n in human), names
    assert len(names) - len(human) == 1  # the simulated part is untouched
    got = ids(dataset)
    assert sorted(got) == sorted([*acked, sim["label_id"]])  # every row exactly once


def test_half_finished_compaction_is_repaired_at_start(dataset, tmp_path):
    st = LabelStore(dataset, flush_rows=2, flush_interval_s=60, compact_parts=100).open()
    acked = [st.submit("labels", label(i)).result(timeout=10)["label_id"] for i in range(6)]
    st.close()
    parts = sorted((dataset / "labels").glob("part-human-s*.parquet"))
    assert len(parts) == 3
    keep = {p.name: p.read_bytes() for p in parts}
    st = LabelStore(dataset, compact_parts=100).open()
    st.compact()
    st.close()
    for name, data in keep.items():  # as if the crash came before the merged parts were deleted
        (dataset / "labels" / name).write_bytes(data)
    assert len(ids(dataset)) == 12  # a raw reader sees duplicates now...
    with LabelStore(dataset):
        pass
    assert sorted(ids(dataset)) == sorted(acked)  # ...and start-up removes them


def test_table_is_readable_at_every_moment_under_writes(dataset):
    st = LabelStore(dataset, flush_rows=5, flush_interval_s=0.05, compact_parts=3).open()
    stop = threading.Event()
    errors: list[BaseException] = []
    reads = [0]

    def reader():
        while not stop.is_set():
            try:
                t = pads.dataset(dataset / "labels").to_table()
                assert t.num_rows >= 0
                reads[0] += 1
            except FileNotFoundError:
                # a file listed just before compaction removed it: retrying sees the new one
                continue
            except BaseException as exc:  # noqa: BLE001
                errors.append(exc)
                return

    th = threading.Thread(target=reader)
    th.start()
    try:
        futs = [st.submit("labels", label(i)) for i in range(400)]
        acked = [f.result(timeout=30)["label_id"] for f in futs]
    finally:
        stop.set()
        th.join()
        st.close()
    assert not errors, errors[0]
    assert reads[0] > 3
    assert sorted(ids(dataset)) == sorted(acked)


def test_closed_store_refuses_rows(dataset):
    st = LabelStore(dataset)
    from coactive.errors import ConfigError, DatasetError

    with pytest.raises(DatasetError):
        st.submit("labels", label(0))
    with pytest.raises(ConfigError):
        LabelStore(dataset, flush_rows=0)


def test_a_failed_fsync_acknowledges_nothing_and_leaves_the_log_clean(dataset, monkeypatch,
                                                                      tmp_path):
    import os as _os

    from coactive.errors import DatasetError
    from coactive.labeling.service import store as store_mod

    real = _os.fsync
    fail = {"n": 1}

    def flaky(fd):
        if fail["n"]:
            fail["n"] -= 1
            raise OSError(5, "I/O error")
        return real(fd)

    st = LabelStore(dataset, flush_interval_s=60).open()
    monkeypatch.setattr(store_mod.os, "fsync", flaky)
    try:
        bad = label(0)
        with pytest.raises(DatasetError, match="could not write"):
            st.submit("labels", bad).result(timeout=10)
        good = st.submit("labels", label(1)).result(timeout=10)
        image = crash_image(dataset, tmp_path)
    finally:
        monkeypatch.setattr(store_mod.os, "fsync", real)
        st.close()
    assert ids(dataset) == [good["label_id"]]
    # the failed batch's bytes were cut off the log: a crash now replays only the good row
    with LabelStore(image):
        pass
    assert ids(image) == [good["label_id"]]
