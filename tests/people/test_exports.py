"""Both preference exports round-trip: reading them back gives the same pairs and judgements as
the scripted people made through the service."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq

from coactive.datasets import Dataset
from coactive.labeling.export import read_jsonl, read_pairs
from coactive.labeling.judgements import judgements
from coactive.labeling.service_cli import main
from coactive.labeling.sources import read_feedback


def _by_hand(scenario) -> set[tuple]:
    """(labeller, kind, first, second, preference) of what the people posted."""
    out = set()
    for name, p in scenario.people.items():
        for r in p.reranks:
            if r["pick"] != r["shown"]:  # nothing better: no judgement
                out.add((name, "rerank", r["pick"], r["shown"], 1.0))
        for c in p.pairwise:
            if c["preference"] == "equal":
                out.add((name, "pairwise", c["shown"], c["other"], 0.5))
            elif c["preference"] == "better":
                out.add((name, "pairwise", c["shown"], c["other"], 1.0))
            else:
                out.add((name, "pairwise", c["other"], c["shown"], 1.0))
    return out


def _key(j) -> tuple:
    return (j.labeller, j.kind, j.first, j.second, j.preference)


def test_jsonl_and_pairs_round_trip(scenario, tmp_path, capsys):
    expected = _by_hand(scenario)
    assert any(k[1] == "pairwise" for k in expected) and any(k[1] == "rerank" for k in expected)
    from_tables = judgements(read_feedback(scenario.path))
    assert {_key(j) for j in from_tables} == expected

    jl = tmp_path / "prefs.jsonl"
    assert main(["labels", "export", "--dataset", str(scenario.path), "--format", "jsonl",
                 "--out", str(jl)]) == 0
    items, phi = read_jsonl(jl)
    assert items == from_tables  # same judgements, same order, same ids and authors
    ds = Dataset(scenario.path)
    cs = ds.candidate_set(items[0].task_id)
    i = cs.trajectory_ids.index(items[0].first)
    np.testing.assert_allclose(phi[items[0].first], cs.phi[i])  # the raw features

    pairs = tmp_path / "pairs.parquet"
    assert main(["labels", "export", "--dataset", str(scenario.path), "--format", "pairs",
                 "--out", str(pairs)]) == 0
    assert f"wrote {len(from_tables)} preference judgements (pairs)" in capsys.readouterr().out
    assert read_pairs(pairs) == from_tables
    t = pq.read_table(pairs)
    assert str(t.schema.field("preference").type) == "float"  # float32, as imitation wants
    row = t.slice(0, 1).to_pylist()[0]
    traj = {tr.trajectory_id: tr for tr in ds.read_trajectories([row["task_id"]])}
    obs = np.asarray(row["fragment1_obs"])
    assert obs.shape == (len(traj[row["fragment1_id"]].times), 14)
    np.testing.assert_allclose(obs[:, :7], traj[row["fragment1_id"]].waypoints)
    np.testing.assert_allclose(obs[:, 7:], traj[row["fragment1_id"]].item_poses)
    assert set(t.column("preference").to_pylist()) <= {0.5, 1.0}
