"""Schema declarations and the record <-> table round trip."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from coactive.datasets import schemas
from coactive.errors import DatasetError, SchemaVersionError
from coactive.simulation.feature_layout import FEATURE_GROUPS, PHI_DIM
from tests.datasets.fakes import make_trajectory


def _same(a, b) -> None:
    assert a.trajectory_id == b.trajectory_id and a.task_id == b.task_id and a.arm == b.arm
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    np.testing.assert_array_equal(a.times, b.times)
    np.testing.assert_array_equal(a.item_poses, b.item_poses)
    assert (a.planner, a.seed, a.family, a.meta) == (b.planner, b.seed, b.family, b.meta)


def test_trajectories_round_trip_through_parquet(tmp_path, rng):
    trajs = [make_trajectory(rng, "m01-cereal", i, seed=int(rng.integers(2**62))) for i in range(7)]
    table = schemas.trajectories_to_table(trajs)
    assert table.schema.equals(schemas.schema("trajectories"), check_metadata=True)
    pq.write_table(table, tmp_path / "t.parquet")
    back = pq.read_table(tmp_path / "t.parquet")
    schemas.check_schema(back.schema, "trajectories")
    out = schemas.table_to_trajectories(back)
    assert len(out) == len(trajs)
    for a, b in zip(trajs, out, strict=True):
        _same(a, b)
    # slices (as produced by filters) convert too
    sliced = schemas.table_to_trajectories(back.slice(2, 3))
    for a, b in zip(trajs[2:5], sliced, strict=True):
        _same(a, b)


def test_features_round_trip_and_layout(rng):
    phi = rng.normal(size=(4, PHI_DIM))
    ids = [f"t/{i}" for i in range(4)]
    table = schemas.features_to_table("t", ids, phi)
    got_ids, got = schemas.table_to_phi(table)
    assert got_ids == ids
    np.testing.assert_array_equal(got, phi)
    import json

    layout = json.loads(table.schema.metadata[b"coactive.feature_groups"])
    assert {k: slice(*v) for k, v in layout.items()} == FEATURE_GROUPS


def test_features_refuse_bad_shapes_and_nan(rng):
    with pytest.raises(DatasetError, match=r"\(3, 219\)"):
        schemas.features_to_table("t", ["a", "b", "c"], rng.normal(size=(3, 218)))
    phi = rng.normal(size=(2, PHI_DIM))
    phi[1, 5] = np.nan
    with pytest.raises(DatasetError, match="NaN"):
        schemas.features_to_table("t", ["a", "b"], phi)


def test_check_schema_names_table_and_versions():
    s = schemas.schema("labels")
    bumped = s.with_metadata({**s.metadata, schemas.VERSION_KEY: b"99"})
    with pytest.raises(SchemaVersionError) as e:
        schemas.check_schema(bumped, "labels")
    msg = str(e.value)
    assert "labels" in msg and "99" in msg and str(schemas.SCHEMA_VERSIONS["labels"]) in msg
    with pytest.raises(SchemaVersionError, match="found schema 'features'"):
        schemas.check_schema(schemas.schema("features"), "labels")
    with pytest.raises(SchemaVersionError):
        schemas.check_schema(pa.schema([("a", pa.int8())]), "labels")


def test_conform_reports_missing_and_extra_columns():
    t = pa.table({"label_id": ["x"], "bogus": [1]})
    with pytest.raises(DatasetError) as e:
        schemas.conform(t, "labels")
    assert "trajectory_id" in str(e.value) and "bogus" in str(e.value)


def test_check_values_for_labels_and_feedback():
    import datetime as dt

    now = dt.datetime.now(dt.UTC)
    row = dict(
        label_id="a",
        trajectory_id="t/0",
        task_id="t",
        labeller="x",
        source="human",
        rating=3,
        created_at=now,
        persona=None,
        seed=None,
    )
    ok = schemas.conform(pa.Table.from_pylist([row]), "labels")
    schemas.check_values(ok, "labels")
    for bad, match in (({"rating": 6}, "1-5"), ({"source": "robot"}, "robot")):
        t = schemas.conform(pa.Table.from_pylist([{**row, **bad}]), "labels")
        with pytest.raises(DatasetError, match=match):
            schemas.check_values(t, "labels")
    dup = schemas.conform(pa.Table.from_pylist([row, row]), "labels")
    with pytest.raises(DatasetError, match="duplicate"):
        schemas.check_values(dup, "labels")
    ev = dict(
        event_id="e",
        task_id="t",
        labeller="x",
        source="simulated",
        kind="pairwise",
        shown_id="t/0",
        feedback_id="t/1",
        other_id="t/1",
        preference="sideways",
        created_at=now,
        alpha_achieved=None,
        xi=None,
        meta=None,
    )
    t = schemas.conform(pa.Table.from_pylist([ev]), "feedback")
    with pytest.raises(DatasetError, match="sideways"):
        schemas.check_values(t, "feedback")


def test_rounds_schema_declared():
    s = schemas.schema("rounds")
    for col in (
        "study",
        "algorithm",
        "round",
        "regret",
        "avg_regret",
        "ndcg1",
        "ndcg3",
        "alpha_achieved",
        "xi",
        "bound",
        "seed",
    ):
        assert col in s.names
    assert s.field("round").type == pa.int32() and s.field("seed").type == pa.int64()


def test_round_trip_property():
    from hypothesis import given, settings
    from hypothesis import strategies as st

    @settings(max_examples=40, deadline=None)
    @given(st.lists(st.tuples(st.integers(2, 40), st.integers(0, 2**63 - 1)), min_size=0,
                    max_size=6), st.integers(0, 2**32 - 1))
    def check(shapes, seed):
        rng = np.random.default_rng(seed)
        trajs = [make_trajectory(rng, "h01-knife", i, n=n, seed=s) for i, (n, s) in
                 enumerate(shapes)]
        back = schemas.table_to_trajectories(schemas.trajectories_to_table(trajs))
        assert len(back) == len(trajs)
        for a, b in zip(trajs, back, strict=True):
            _same(a, b)

    check()
