"""Likert labellers and ``coactive label simulate``."""

from __future__ import annotations

import numpy as np
import pytest

from coactive.errors import ConfigError
from coactive.labeling.checks import synthetic_candidate_set
from coactive.labeling.likert import LikertLabeller, label_dataset, rating_histogram
from coactive.labeling.preferences import ExpertUser, LinearUser
from coactive.simulation.catalogue import BASE_TASKS

TASKS = {t.task_id: t for t in BASE_TASKS}


@pytest.fixture(scope="module")
def sets():
    rng = np.random.default_rng(3)
    return [
        synthetic_candidate_set(TASKS[t], 30, rng) for t in ("m01-cereal", "e01-eggs", "h01-knife")
    ]


def test_noiseless_affine_ratings_follow_scores(sets):
    user = LinearUser(seed=4)
    for cs in sets:
        s = user.score(cs)
        r = LikertLabeller(user, noise=0.0, method="affine").rate(cs)
        assert r.dtype == np.int8 and r.min() == 1 and r.max() == 5
        assert r[np.argmax(s)] == 5 and r[np.argmin(s)] == 1
        order = np.argsort(s)
        assert np.all(np.diff(r[order]) >= 0)  # monotone in s*
        expected = np.clip(np.rint(1 + 4 * (s - s.min()) / (s.max() - s.min())), 1, 5)
        assert np.array_equal(r, expected)


def test_robust_ratings_are_not_squeezed_by_a_catastrophic_candidate(sets):
    """One disastrous candidate makes min-max rate nearly everything else 5; the robust scale
    (10th percentile to best) keeps using the whole 1-5 range, monotone in s*."""
    from coactive.labeling.likert import ROBUST_LOW_PERCENTILE

    cs = sets[0]
    user = LinearUser(seed=4)
    s = np.asarray(user.score(cs), dtype=np.float64).copy()
    s[0] = s.min() - 50 * (s.max() - s.min())  # a spill
    affine = LikertLabeller(user, noise=0.0, method="affine").rate(cs, s)
    robust = LikertLabeller(user, noise=0.0).rate(cs, s)
    assert np.mean(affine[1:] == 5) > 0.8
    assert len(set(robust[1:].tolist())) >= 4
    order = np.argsort(s)
    assert np.all(np.diff(robust[order]) >= 0)
    lo = np.percentile(s, ROBUST_LOW_PERCENTILE)
    assert np.all(robust[s <= lo] == 1) and robust[np.argmax(s)] == 5
    expected = np.clip(np.rint(1 + 4 * np.clip((s - lo) / (s.max() - lo), 0, 1)), 1, 5)
    assert np.array_equal(robust, expected)


def test_scale_invariance_bias_and_noise(sets):
    w = LinearUser(seed=9).w_
    cs = sets[1]
    a = LikertLabeller(LinearUser(w=w), noise=0.2, seed=5).rate(cs)
    b = LikertLabeller(LinearUser(w=1e4 * w), noise=0.2, seed=5).rate(cs)
    assert np.array_equal(a, b)  # noise is in units of the task's spread
    c = LikertLabeller(LinearUser(w=w), noise=0.2, seed=6).rate(cs)
    assert not np.array_equal(a, c)
    clean = LikertLabeller(LinearUser(w=w), noise=0.0).rate(cs)
    up = LikertLabeller(LinearUser(w=w), noise=0.0, bias=1.0).rate(cs)
    assert np.all(up >= clean) and up.mean() > clean.mean()
    noisy = np.concatenate(
        [LikertLabeller(LinearUser(w=w), noise=0.3, seed=k).rate(cs) for k in range(20)]
    )
    assert 0.3 < np.mean(noisy != np.tile(clean, 20)) < 0.95
    q = LikertLabeller(LinearUser(w=w), noise=0.0, method="quantile").rate(cs)
    hist = rating_histogram(q)
    assert min(hist.values()) >= 3  # by rank: every rating used
    with pytest.raises(ConfigError):
        LikertLabeller(LinearUser(w=w), noise=-1.0)


def test_expert_ratings_differ_by_persona(sets):
    cs = sets[2]
    r = {
        p: LikertLabeller(ExpertUser(p, use_fk=False), noise=0.0).rate(cs)
        for p in ("default", "efficient", "safety-first")
    }
    assert not np.array_equal(r["default"], r["efficient"])
    assert not np.array_equal(r["efficient"], r["safety-first"])


def test_label_dataset_writes_labels(tmp_path, sets, capsys):
    from coactive.cli import main
    from coactive.datasets import Dataset

    ds = Dataset.create(tmp_path / "ds")
    for cs in sets:
        ds.write_trajectories(cs.task_id, cs.trajectories)
        ds.write_features(cs.task_id, list(cs.trajectory_ids), cs.phi)
    table = label_dataset(ds, ExpertUser("cautious", use_fk=False), seed=3, noise=0.1)
    assert table.num_rows == sum(cs.n for cs in sets)
    back = ds.read_labels()
    assert back.num_rows == table.num_rows
    assert set(back.column("source").to_pylist()) == {"simulated"}
    assert set(back.column("labeller").to_pylist()) == {"sim:expert:cautious"}
    assert set(back.column("persona").to_pylist()) == {"cautious"}
    ratings = np.array(back.column("rating").to_pylist())
    assert ratings.min() >= 1 and ratings.max() <= 5 and len(set(ratings)) >= 4
    # the same labeller and seed rate a task the same, whatever else is labelled
    again = label_dataset(
        ds,
        ExpertUser("cautious", use_fk=False),
        seed=3,
        noise=0.1,
        task_ids=[sets[1].task_id],
        write=False,
    )
    first = table.filter(np.array(table.column("task_id").to_pylist()) == sets[1].task_id)
    assert again.column("rating").to_pylist() == first.column("rating").to_pylist()
    # the command line, with the linear user (no trajectories needed)
    rc = main(["label", "simulate", "--dataset", str(ds.path), "--user", "linear", "--seed", "7"])
    out = capsys.readouterr().out
    assert rc == 0
    assert f"labelled {table.num_rows} trajectories of 3 tasks as sim:linear:seed7" in out
    counts = [int(line.split(":")[1].split()[0]) for line in out.splitlines()[1:6]]
    assert sum(counts) == table.num_rows
    assert ds.read_labels().num_rows == 2 * table.num_rows
