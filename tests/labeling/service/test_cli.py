"""``coactive labellers add``, ``coactive labels stats|export`` and ``coactive label serve
--help`` through the real dispatcher."""

from __future__ import annotations

import json

import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
from fastapi.testclient import TestClient

from coactive.cli import main
from coactive.labeling.service.app import create_app
from coactive.labeling.service.auth import registry_path, token_hash


def test_labellers_add_prints_a_token_and_stores_only_its_hash(dataset, capsys):
    assert main(["labellers", "add", "dana", "--dataset", str(dataset), "--admin"]) == 0
    token = capsys.readouterr().out.strip()
    assert len(token) >= 32
    text = registry_path(dataset).read_text()
    assert token not in text
    entry = json.loads(text)["labellers"][0]
    assert entry["name"] == "dana" and entry["admin"] is True
    assert entry["token_sha256"] == token_hash(token)
    # a second labeller of the same name, or a bad name, is refused with a message
    assert main(["labellers", "add", "dana", "--dataset", str(dataset)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert main(["labellers", "add", "../x", "--dataset", str(dataset)]) == 2


def test_stats_and_export_see_acknowledged_ratings(dataset, tokens, task_ids, tmp_path, capsys):
    tids = next(iter(task_ids.values()))
    with TestClient(create_app(dataset, flush_interval_s=60)) as c:
        for name, r in (("alice", 2), ("bob", 3)):
            for tid in tids[:2]:
                resp = c.post("/api/ratings", json={"trajectory_id": tid, "rating": r},
                              headers={"Authorization": f"Bearer {tokens[name]}"})
                assert resp.status_code == 201
        # still running, rows only in the write-ahead log: stats and export see them
        assert main(["labels", "stats", "--dataset", str(dataset), "--json"]) == 0
        stats = json.loads(capsys.readouterr().out)
        assert stats["ratings"] == 4
        assert {r["labeller"]: r["ratings"] for r in stats["labellers"]} == {"alice": 2, "bob": 2}
        # alice always 2, bob always 3: one step apart on both trajectories
        assert stats["alpha_ordinal"] is not None and stats["alpha_ordinal"] < 0.5
        out_csv, out_pq = tmp_path / "labels.csv", tmp_path / "labels.parquet"
        assert main(["labels", "export", "--dataset", str(dataset), "--out", str(out_csv)]) == 0
        assert main(["labels", "export", "--dataset", str(dataset), "--out", str(out_pq)]) == 0
    assert pacsv.read_csv(out_csv).num_rows == 4
    t = pq.read_table(out_pq)
    assert t.num_rows == 4 and set(t.column("source").to_pylist()) == {"human"}
    assert main(["labels", "stats", "--dataset", str(dataset)]) == 0
    assert "alpha" in capsys.readouterr().out
    bad = str(tmp_path / "x.txt")
    assert main(["labels", "export", "--dataset", str(dataset), "--out", bad]) == 2


def test_serve_help_names_the_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["label", "serve", "--help"])
    out = capsys.readouterr().out
    assert "127.0.0.1" in out and "--ratings-per-trajectory" in out and "--admin-token" in out
