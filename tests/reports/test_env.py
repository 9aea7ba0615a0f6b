"""The environment API (``coactive.env``): a notebook loop over it gives the rows of
``coactive study`` for the same seeds, since the study plays its cells through it."""

from __future__ import annotations

import numpy as np
import pytest

import coactive.env
from coactive.errors import ConfigError
from coactive.learners import make_learner
from coactive.reports.study import load_config, read_rounds, read_trace, run_study


def _loop(env, learner, seed):
    rows = []
    ctx, info = env.reset(seed=seed)
    assert info["round"] == 1 and ctx.round == 1
    while True:
        ranking = learner.rank(ctx.candidates)
        nxt, reward, terminated, truncated, info = env.step(ranking)
        ev = info["feedback"]
        assert reward == -info["regret"]
        if ev.has_feedback:
            learner.update(ctx.candidates, ev.shown_index, ev.feedback_phi)
        rows.append(info)
        if terminated or truncated:
            assert nxt is None
            return rows
        ctx = nxt


@pytest.mark.parametrize("setting", [
    dict(preset="table1", user="expert", feedback="rerank", noise=0.2, alpha=1.0, subsample=0),
    dict(preset="regret-bound", user="linear", feedback="alpha", noise=0.1, alpha=0.5,
         subsample=6),
])
def test_an_env_loop_gives_the_study_rows(tiny_dataset, tmp_path, setting):
    task = "e01-eggs"
    cfg = load_config(setting["preset"], overrides=dict(
        algorithms=("tpp",), tasks=(task,), seeds=2, rounds=7, noises=(setting["noise"],),
        alphas=(setting["alpha"],), subsample=setting["subsample"], min_pool=0))
    run_study(cfg, tiny_dataset, tmp_path / "run", workers=-1, record=False)
    study = read_rounds(tmp_path / "run")
    trace = read_trace(tmp_path / "run")
    for seed in cfg.seed_values():
        env = coactive.env.make(tiny_dataset, tasks=[task], user=setting["user"],
                                feedback=setting["feedback"], noise=setting["noise"],
                                alpha=setting["alpha"], rounds=7, seed=seed,
                                subsample=setting["subsample"], ndcg_gain=cfg.ndcg_gain)
        rows = _loop(env, make_learner("tpp"), seed)
        want = study[study["seed"] == seed].sort_values("round")
        top = trace[trace["seed"] == seed].sort_values("round")["top_trajectory_id"]
        assert [r["top_id"] for r in rows] == top.tolist()
        for col in ("regret", "ndcg1", "ndcg3"):
            np.testing.assert_array_equal([r[col] for r in rows], want[col].to_numpy())
        xi = [np.nan if r["xi"] is None else r["xi"] for r in rows]
        np.testing.assert_array_equal(xi, want["xi"].to_numpy(dtype=float))


def test_several_tasks_give_a_changing_context_and_seeds_repeat(tiny_dataset):
    tasks = ["m01-cereal", "e01-eggs", "h01-knife"]
    env = coactive.env.make(tiny_dataset, tasks=tasks, user="linear", feedback="alpha",
                            alpha=0.5, rounds=30, seed=3, subsample=5)
    a = _loop(env, make_learner("tpp"), 3)
    assert len(a) == 30 and set(r["task_id"] for r in a) == set(tasks)
    b = _loop(env, make_learner("tpp"), 3)  # reset with the same seed: the same episode
    assert [r["top_id"] for r in a] == [r["top_id"] for r in b]
    assert [r["regret"] for r in a] == [r["regret"] for r in b]
    c = _loop(env, make_learner("tpp"), 4)
    assert [r["task_id"] for r in a] != [r["task_id"] for r in c]


def test_misuse_is_refused(tiny_dataset):
    env = coactive.env.make(tiny_dataset, tasks="e01-eggs", rounds=1, seed=0)
    ctx, _ = env.reset(seed=0)
    *_, terminated, truncated, _ = env.step(np.arange(ctx.candidates.n))
    assert truncated and not terminated
    with pytest.raises(ConfigError, match="episode has ended"):
        env.step(np.arange(ctx.candidates.n))
    with pytest.raises(ConfigError, match="seed"):
        env.reset(seed=-1)
    with pytest.raises(ConfigError, match="unknown user"):
        coactive.env.make(tiny_dataset, tasks="e01-eggs", user="robot")
