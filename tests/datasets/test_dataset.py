"""The Dataset directory: per-task tables, append-only labels and feedback, readers."""

from __future__ import annotations

import datetime as dt
import json

import duckdb
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.dataset as pads
import pytest

from coactive.datasets import Dataset
from coactive.datasets.dataset import MANIFEST
from coactive.errors import DatasetError, SchemaVersionError
from coactive.simulation.feature_layout import PHI_DIM
from tests.datasets.fakes import make_trajectory

TASKS = ("m01-cereal", "e01-eggs~object")


def _label(i, traj="m01-cereal/0", source="human", rating=4):
    return dict(
        label_id=f"L{i}",
        trajectory_id=traj,
        task_id=traj.split("/")[0],
        labeller=f"ann{i % 3}",
        source=source,
        rating=rating,
        created_at=dt.datetime(2026, 1, 1, tzinfo=dt.UTC) + dt.timedelta(seconds=i),
        persona="expert" if source == "simulated" else None,
        seed=i if source == "simulated" else None,
    )


def _event(i):
    return dict(
        event_id=f"E{i}",
        task_id="m01-cereal",
        labeller="ann",
        source="human",
        kind="rerank" if i % 2 else "pairwise",
        shown_id="m01-cereal/0",
        feedback_id="m01-cereal/2",
        other_id=None if i % 2 else "m01-cereal/1",
        preference=None if i % 2 else "better",
        created_at=dt.datetime(2026, 1, 2, tzinfo=dt.UTC),
        alpha_achieved=0.5,
        xi=0.1,
        meta=None,
    )


@pytest.fixture
def filled(tmp_path, rng):
    ds = Dataset.create(tmp_path / "ds", generation={"seed": 3, "per_task": 4})
    for tid in TASKS:
        trajs = [make_trajectory(rng, tid, i) for i in range(4)]
        ds.write_trajectories(tid, trajs)
        ds.write_features(tid, [t.trajectory_id for t in trajs], rng.normal(size=(4, PHI_DIM)))
        ds.write_renders(
            tid,
            [
                dict(
                    trajectory_id=t.trajectory_id,
                    task_id=tid,
                    video_path=f"videos/{tid}/{i:03d}.webm",
                    width=320,
                    height=240,
                    fps=15.0,
                    frame_count=30,
                    codec="vp9",
                )
                for i, t in enumerate(trajs)
            ],
        )
    ds.append_labels([_label(i) for i in range(3)])
    ds.append_labels([_label(i, source="simulated", rating=2) for i in range(3, 5)])
    ds.append_feedback([_event(i) for i in range(2)])
    return ds


def test_open_requires_a_manifest(tmp_path):
    with pytest.raises(DatasetError, match="coactive generate"):
        Dataset(tmp_path)


def test_task_ids_candidate_sets_and_variants(filled, rng):
    assert filled.task_ids() == list(TASKS)  # catalogue order
    assert filled.has_variants()
    cs = filled.candidate_set("m01-cereal", with_trajectories=True)
    assert cs.n == 4 and cs.phi.shape == (4, PHI_DIM) and cs.task.task_id == "m01-cereal"
    assert [t.trajectory_id for t in cs.trajectories] == list(cs.trajectory_ids)
    assert [c.task_id for c in filled.candidate_sets()] == list(TASKS)
    with pytest.raises(DatasetError, match="no features for task 'h01-knife'"):
        filled.candidate_set("h01-knife")


def test_rewrite_replaces_a_task_part(filled, rng):
    trajs = [make_trajectory(rng, "m01-cereal", i) for i in range(2)]
    filled.write_trajectories("m01-cereal", trajs)
    got = filled.read_trajectories(["m01-cereal"])
    assert [t.trajectory_id for t in got] == ["m01-cereal/0", "m01-cereal/1"]
    np.testing.assert_array_equal(got[1].waypoints, trajs[1].waypoints)
    with pytest.raises(DatasetError, match="other tasks"):
        filled.write_trajectories("e01-eggs~object", trajs)


@pytest.mark.parametrize("table", ["trajectories", "features", "renders", "labels", "feedback"])
def test_every_reader_reads_each_table_dir_as_is(filled, table):
    d = filled.path / table
    expected = filled.read_table(table).num_rows
    assert expected > 0
    via_arrow = pads.dataset(d, format="parquet").to_table()
    assert via_arrow.num_rows == expected
    assert pd.read_parquet(d).shape[0] == expected
    con = duckdb.connect()
    n = con.execute(f"select count(*) from read_parquet('{d}/*.parquet')").fetchone()[0]
    assert n == expected
    if table == "labels":
        got = con.execute(
            f"select max(rating), min(created_at) from read_parquet('{d}/*.parquet')"
        ).fetchone()
        assert got[0] == 4


def test_labels_append_dedupe_and_compaction(filled):
    before = filled.read_labels()
    assert before.column("label_id").to_pylist() == [f"L{i}" for i in range(5)]
    assert before.column("source").to_pylist().count("simulated") == 2
    assert len(list((filled.path / "labels").glob("*.parquet"))) == 2
    out = filled.compact("labels")
    assert out is not None and list((filled.path / "labels").glob("*.parquet")) == [out]
    assert filled.read_labels().equals(before)
    # a crash between writing the merged file and removing the merged ones only duplicates
    filled.append_labels([_label(9)])
    import shutil

    shutil.copy(out, out.with_name("part-00000000000000000000-dup.parquet"))
    assert pads.dataset(filled.path / "labels").count_rows() == 11
    assert filled.read_labels().num_rows == 6


def test_append_refuses_bad_labels_and_writes_nothing(filled):
    n = len(list((filled.path / "labels").iterdir()))
    with pytest.raises(DatasetError, match="1-5"):
        filled.append_labels([_label(20, rating=0)])
    with pytest.raises(DatasetError, match="missing columns"):
        filled.append_labels(pa.table({"label_id": ["x"]}))
    assert len(list((filled.path / "labels").iterdir())) == n


def test_feedback_round_trip(filled):
    fb = filled.read_feedback()
    assert fb.column("kind").to_pylist() == ["pairwise", "rerank"]
    assert fb.column("other_id").to_pylist() == ["m01-cereal/1", None]


def test_media_paths_cannot_escape(filled):
    assert filled.resolve_media("videos/x/000.webm").is_relative_to(filled.path.resolve())
    for bad in ("../outside.webm", "/etc/passwd", "videos/../../x"):
        with pytest.raises(DatasetError, match="leaves"):
            filled.resolve_media(bad)


def test_manifest_version_and_generation_checks(filled):
    with pytest.raises(DatasetError, match="seed=3"):
        Dataset.create(filled.path, generation={"seed": 4, "per_task": 4})
    Dataset.create(filled.path, generation={"seed": 3, "per_task": 4})  # same: fine
    m = json.loads((filled.path / MANIFEST).read_text())
    m["schema_versions"]["features"] = 7
    (filled.path / MANIFEST).write_text(json.dumps(m))
    with pytest.raises(SchemaVersionError, match="'features'.*7.*expected 1"):
        Dataset(filled.path)


def test_generation_parameters_not_recorded_are_adopted(filled):
    Dataset.create(filled.path, generation={"seed": 3, "per_task": 4, "sampler": "x:y"})
    assert Dataset(filled.path).generation == {"seed": 3, "per_task": 4, "sampler": "x:y"}
    with pytest.raises(DatasetError, match="sampler='x:y'"):
        Dataset.create(filled.path, generation={"seed": 3, "sampler": "z:w"})
