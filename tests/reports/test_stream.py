"""The regret-bound preset's context stream: one learner per cell across the study's tasks, each
round a task drawn (seeded) with a fresh subsample of its candidates, so that the regret study
is a real test of the bound rather than a finite sum divided by T."""

from __future__ import annotations

import numpy as np
import pytest

from coactive.errors import ConfigError, DatasetError
from coactive.reports.report import build_report, zero_regret_fractions
from coactive.reports.study import load_config, read_cells, read_rounds, read_study, run_study

STREAM_TASKS = ("m01-cereal", "m03-soda", "e01-eggs", "e03-milk", "h01-knife", "h02-scissors")
POOL = 60
"""Candidates per task of the test's pool (the preset itself asks for 500)."""


@pytest.fixture(scope="module")
def pool(tmp_path_factory):
    from coactive.reports.benchmarks.bench_study import synthetic_dataset

    return synthetic_dataset(tmp_path_factory.mktemp("pool") / "ds", STREAM_TASKS,
                             per_task=POOL, seed=13)


STREAM = dict(algorithms=("tpp",), alphas=(0.25, 1.0), noises=(0.0, 0.1), rounds=150, seeds=2,
              subsample=20, min_pool=POOL)


@pytest.fixture(scope="module")
def stream_run(pool, tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "stream"
    run_study(load_config("regret-bound", overrides=STREAM), pool, run, workers=-1,
              record=False)
    return run


def test_the_preset_is_a_stream_over_a_large_pool():
    cfg = load_config("regret-bound")
    assert cfg.context == "stream" and cfg.subsample == 30 and cfg.min_pool >= 500


def test_stream_cells_rank_a_drawn_task_each_round(stream_run):
    df = read_rounds(stream_run)
    assert len(df) == 2 * 2 * 2 * 150  # one cell per alpha, noise and seed, not per task
    assert set(df["task_id"]) == {"stream"} and set(df["context_task"]) == set(STREAM_TASKS)
    # each cell visits every task, in a seeded order that differs between seeds
    orders = {seed: g.sort_values("round")["context_task"].tolist()
              for seed, g in df[(df["alpha"] == 1.0) & (df["noise"] == 0)].groupby("seed")}
    a, b = orders.values()
    assert a != b and all(set(o) == set(STREAM_TASKS) for o in (a, b))
    cells = read_cells(stream_run)
    assert set(cells["task_id"]) == {"stream"} and set(cells["activity"]) == {"mixed"}
    # the activity of a round is its context's
    acts = {"m": "manipulation", "e": "environment", "h": "human"}
    assert (df["activity"] == df["context_task"].str[0].map(acts)).all()
    assert read_study(stream_run)["config"]["context"] == "stream"


def test_tpp_below_the_bound_and_regret_to_measure(stream_run, pool, tmp_path):
    """The theorem at every T on the stream, and the study has something to measure. The same
    study with one task per cell and its whole candidate set (the old regret study) has zero
    regret in nearly every round after round 50, so its slope is a finite sum divided by T; the
    stream leaves far fewer such rounds. Measured on this pool (60 per task, 20 a round):
    zero-regret shares after round 50 at alpha 0.25 of 1.00 (tasks) against 0.51 (stream,
    noise 0) and 0.42 (stream, noise 0.1); on the paper-scale pool of 500 per task with the
    preset's 30 a round, 0.48 (noise 0), 0.27 (0.1) and 0.03 (0.3) at alpha 0.25, and 0.52 at
    alpha 0.5 without noise, the one setting of alpha <= 0.5 just above half."""
    df = read_rounds(stream_run)
    assert (df["avg_regret"] <= df["bound"] + 1e-12).all()
    z = zero_regret_fractions(df).set_index(["alpha", "noise"])
    run_study(load_config("regret-bound", overrides=dict(STREAM, context="task", subsample=0)),
              pool, tmp_path / "tasks", workers=-1, record=False)
    zt = zero_regret_fractions(read_rounds(tmp_path / "tasks")).set_index(["alpha", "noise"])
    assert zt.loc[(0.25, 0.0), "zero"] > 0.8, zt
    assert z.loc[(0.25, 0.0), "zero"] < zt.loc[(0.25, 0.0), "zero"] - 0.3, (z, zt)
    assert z.loc[(0.25, 0.1), "zero"] < 0.5, z
    rep = build_report(stream_run)
    (v,) = [v for v in rep.verdicts if v.claim.startswith("The regret study has something")]
    assert v.held == bool(z.loc[[0.25], "zero"].max() < 0.5)
    md = rep.markdown.read_text()
    assert "Context stream" in md and "zero-regret rounds" in md


def test_a_small_pool_and_pre_training_are_refused(tiny_dataset, tmp_path):
    with pytest.raises(DatasetError, match="at least 500 candidates per task"):
        run_study(load_config("regret-bound", overrides=dict(rounds=2, seeds=1)),
                  tiny_dataset, tmp_path / "r", workers=-1, record=False)
    with pytest.raises(ConfigError, match="no other tasks to train on"):
        load_config("regret-bound", overrides=dict(algorithms=("tpp-pretrained",)))


def test_a_stream_with_one_seed_repeats(pool, tmp_path):
    over = dict(STREAM, rounds=30, seeds=1, alphas=(0.5,))
    for name in ("a", "b"):
        run_study(load_config("regret-bound", overrides=over), pool, tmp_path / name,
                  workers=-1, record=False)
    a, b = read_rounds(tmp_path / "a"), read_rounds(tmp_path / "b")
    assert a["context_task"].tolist() == b["context_task"].tolist()
    np.testing.assert_array_equal(a["regret"], b["regret"])
