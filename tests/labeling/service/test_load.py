"""Load and crash: 32 labellers rating at once against a real server process; nothing
acknowledged is lost or duplicated, even when the server is SIGKILLed mid-load.

Reduced size (32 x 60 ratings); the full-size run with the throughput and latency targets is
``reports/benchmarks/bench_service.py`` (``make bench``)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pyarrow.dataset as pads

from coactive.labeling.service.store import read_snapshot
from coactive.reports.benchmarks.bench_service import make_load_dataset, run_load
from tests.labeling.service._util import ServerProcess

K = 3


def stored(root: Path) -> list[dict]:
    t = pads.dataset(root / "labels").to_table()  # plain pyarrow.dataset, as any reader would
    return t.select(["label_id", "labeller", "trajectory_id"]).to_pylist() if t.num_rows else []


def check_invariants(rows: list[dict]) -> None:
    ids = Counter(r["label_id"] for r in rows)
    assert max(ids.values(), default=1) == 1, "a label stored twice"
    pairs = Counter((r["labeller"], r["trajectory_id"]) for r in rows)
    assert max(pairs.values(), default=1) == 1, "a labeller rated a trajectory twice"
    per = Counter(r["trajectory_id"] for r in rows)
    assert max(per.values(), default=0) <= K, "a trajectory got more than K ratings"


def test_32_concurrent_labellers_lose_and_duplicate_nothing(tmp_path):
    root, tokens = make_load_dataset(tmp_path / "ds", 32, per_task=60)
    with ServerProcess(root, "--ratings-per-trajectory", str(K), "--flush-rows", "500",
                       "--compact-parts", "4") as server:
        res = run_load(server.url, tokens, per_labeller=60)
    print(f"\nload: {res.summary()}")
    assert res.errors == [] and res.exhausted == 0
    assert len(res.acked) == 32 * 60
    rows = stored(root)
    assert {r["label_id"] for r in rows} == set(res.acked)
    assert len(rows) == 32 * 60
    check_invariants(rows)
    for r in rows:  # attributed to whoever held the token
        assert res.acked[r["label_id"]] == (r["labeller"], r["trajectory_id"])


def test_sigkill_mid_load_keeps_every_acknowledged_rating_exactly_once(tmp_path):
    root, tokens = make_load_dataset(tmp_path / "ds", 32, per_task=60)
    # small segments and eager compaction, so the kill can land in any phase of the store
    args = ("--ratings-per-trajectory", str(K), "--flush-rows", "97", "--compact-parts", "3")
    server = ServerProcess(root, *args).start()
    try:
        res = run_load(server.url, tokens, per_labeller=60, stop_after_acks=700,
                       on_stop=server.kill)
    finally:
        server.kill()
    print(f"\nbefore the kill: {res.summary()}")
    assert len(res.acked) >= 700
    assert res.errors, "the kill should have broken some requests in flight"

    in_log = len(set(res.acked) - {r["label_id"] for r in stored(root)})
    print(f"acknowledged but only in the write-ahead log at the kill: {in_log}")
    snapshot = read_snapshot(root, "labels").column("label_id").to_pylist()
    assert set(res.acked) <= set(snapshot)  # parts + log hold them before any recovery

    server = ServerProcess(root, *args).start()  # recovery runs before it serves
    try:
        rows = stored(root)
        got = Counter(r["label_id"] for r in rows)
        missing = [i for i in res.acked if got[i] != 1]
        assert not missing, f"{len(missing)} acknowledged ratings lost or duplicated"
        check_invariants(rows)
        # labelling goes on after the restart without handing anyone a trajectory twice
        more = run_load(server.url, tokens, per_labeller=10)
        assert more.errors == [] and len(more.acked) == 320
    finally:
        server.stop()
    rows = stored(root)
    check_invariants(rows)
    assert set(res.acked) | set(more.acked) <= {r["label_id"] for r in rows}
