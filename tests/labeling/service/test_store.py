"""The durable label store: group commit, segments to parts, recovery after a crash,
compaction, and a table that pyarrow.dataset can read at every moment."""

from __future__ import annotations

import re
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


def test_concurrent_submissions_share_fsyncs(dataset, monkeypatch):
    """Group commit: eight clients, each waiting for its row before sending the next, with an
    fsync that takes 10 ms; the rows that queue during one fsync share the next. Measured:
    about 50 batches for the 200 rows (four rows per fsync); one fsync per row would be 200,
    and at most two rows per fsync 100 or more."""
    import os as _os
    import time as _time

    from coactive.labeling.service import store as store_mod

    real = _os.fsync

    def slow(fd):
        _time.sleep(0.01)
        return real(fd)

    monkeypatch.setattr(store_mod.os, "fsync", slow)
    acked: list[str] = []
    with LabelStore(dataset, flush_interval_s=60) as st:
        def client(k: int) -> None:
            for i in range(25):
                acked.append(st.submit("labels", label(100 * k + i)).result(timeout=30)
                             ["label_id"])

        threads = [threading.Thread(target=client, args=(k,)) for k in range(8)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        assert st.rows_written == 200
        assert st.batches <= 80, f"{st.batches} fsyncs for 200 rows: little sharing"
    assert sorted(ids(dataset)) == sorted(acked)


_PART_RE = re.compile(r"part-human-(?:s(\d{8})|c(\d{8})-(\d{8}))\.parquet")


def _segments(name: str) -> tuple[int, int] | None:
    """(first, last) log segment a service part file holds, from its name."""
    m = _PART_RE.search(name)
    if not m:
        return None
    return (int(m[1]), int(m[1])) if m[1] else (int(m[2]), int(m[3]))


def test_table_is_readable_at_every_moment_under_writes(dataset):
    """Four clients write 400 rows one at a time while parts are flushed and compacted
    continually, and three readers read all along:

    - the service's own reader (:meth:`LabelStore.read`) and another process's
      (:func:`read_snapshot`): every read succeeds (no FileNotFoundError or anything else),
      has unique ids and holds every row acknowledged before the read began;
    - a plain ``pyarrow.dataset`` reader of the part files: never an error but for a part
      removed by a compaction between its listing and its reading (the store's docstring: the
      part's segment is covered by a merged part), and never loses a row it has seen."""
    st = LabelStore(dataset, flush_rows=5, flush_interval_s=0.05, compact_parts=3).open()
    stop = threading.Event()
    lock = threading.Lock()
    acked: set[str] = set()
    errors: list[str] = []
    reads = {"store": 0, "snapshot": 0, "raw": 0, "raw-relisted": 0}

    def consistent(name: str, read) -> None:
        while not stop.is_set():
            with lock:
                before = set(acked)
            try:
                got = read().column("label_id").to_pylist()
            except BaseException as exc:  # noqa: BLE001 (FileNotFoundError included)
                errors.append(f"{name}: {exc!r}")
                return
            reads[name] += 1
            if len(set(got)) != len(got):
                errors.append(f"{name}: a read holds a row twice")
                return
            if missing := before - set(got):
                errors.append(f"{name}: {len(missing)} acknowledged rows missing from a read")
                return

    def raw() -> None:
        seen: set[str] = set()
        while not stop.is_set():
            try:
                t = pads.dataset(dataset / "labels").to_table()
            except FileNotFoundError as exc:
                gone = _segments(str(exc))
                now = [_segments(p.name) for p in (dataset / "labels").glob("part-human-c*")]
                if gone is None or not any(r != gone and r[0] <= gone[0] and gone[1] <= r[1]
                                           for r in now):
                    errors.append(f"raw: {exc!r} for a part no merged part covers")
                    return
                reads["raw-relisted"] += 1
                continue
            except BaseException as exc:  # noqa: BLE001
                errors.append(f"raw: {exc!r}")
                return
            got = set(t.column("label_id").to_pylist()) if t.num_columns else set()
            if lost := seen - got:
                errors.append(f"raw: {len(lost)} rows seen before are gone")
                return
            seen = got
            reads["raw"] += 1

    def client(k: int) -> None:
        for i in range(100):
            row = st.submit("labels", label(100 * k + i)).result(timeout=30)
            with lock:
                acked.add(row["label_id"])

    readers = [threading.Thread(target=consistent, args=("store", lambda: st.read("labels"))),
               threading.Thread(target=consistent,
                                args=("snapshot", lambda: read_snapshot(dataset, "labels"))),
               threading.Thread(target=raw)]
    for th in readers:
        th.start()
    try:
        clients = [threading.Thread(target=client, args=(k,)) for k in range(4)]
        for th in clients:
            th.start()
        for th in clients:
            th.join()
    finally:
        stop.set()
        for th in readers:
            th.join()
        st.close()
    assert not errors, errors
    assert min(reads["store"], reads["snapshot"], reads["raw"]) > 3, reads
    assert len(acked) == 400 and st.batches > 20  # many segments, so many compactions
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
