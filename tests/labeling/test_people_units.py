"""The pieces behind people in the benchmark, one at a time: sources, the labeller model and
consensus, persona files, the Likert labeller's thresholds, the ratings user, judgements."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pandas as pd
import pyarrow as pa
import pytest

from coactive.errors import ConfigError, DatasetError, SchemaVersionError
from coactive.labeling.sources import Source, human_ratings, parse_source, repeat_pairs


@pytest.mark.parametrize("text, kind, who", [
    ("simulated", "simulated", None), ("human", "human", None),
    ("human:alice", "human", "alice"), (" human:b.o-b ", "human", "b.o-b")])
def test_sources_parse(text, kind, who):
    s = parse_source(text)
    assert (s.kind, s.labeller) == (kind, who) and parse_source(s.text) == s


@pytest.mark.parametrize("bad", ["", "robots", "human:", "simulated:x", ":alice", None])
def test_bad_sources_are_refused(bad):
    with pytest.raises(ConfigError):
        parse_source(bad)
    with pytest.raises(ConfigError, match="--from"):
        parse_source("simulated", what="--from", allowed=("human",))


def _labels(rows) -> pd.DataFrame:
    now = pd.Timestamp("2024-01-01", tz="UTC")
    return pd.DataFrame([{"label_id": f"{i}", "task_id": "t", "source": "human",
                          "created_at": now + pd.Timedelta(seconds=i), "persona": None,
                          "seed": None, "repeat": False, **r} for i, r in enumerate(rows)])


def test_human_ratings_keep_the_first_original_and_pair_the_repeats():
    df = _labels([{"labeller": "a", "trajectory_id": "x", "rating": 2},
                  {"labeller": "a", "trajectory_id": "x", "rating": 4, "repeat": True},
                  {"labeller": "b", "trajectory_id": "x", "rating": 5},
                  {"labeller": "sim", "trajectory_id": "x", "rating": 1, "source": "simulated"}])
    r = human_ratings(df)
    assert sorted(zip(r["labeller"], r["rating"], strict=True)) == [("a", 2.0), ("b", 5.0)]
    assert list(human_ratings(df, Source("human", "b"))["rating"]) == [5.0]
    p = repeat_pairs(df)
    assert p[["labeller", "original", "repeat"]].values.tolist() == [["a", 2, 4]]
    with pytest.raises(DatasetError, match="people who rated: a, b"):
        human_ratings(df, "human:zed")


def test_effects_recover_bias_and_scale_of_labellers_who_share_a_latent():
    from coactive.labeling.quality import consensus, fit_effects

    rng = np.random.default_rng(0)
    z = rng.normal(0, 1, 200)
    truth = {"a": (0.6, 1.3), "b": (0.0, 1.0), "c": (-0.6, 1 / 1.3)}
    rows = [{"labeller": lab, "trajectory_id": f"t{j}", "task_id": "t",
             "rating": 3 + b + s * z[j] + rng.normal(0, 0.1)}
            for lab, (b, s) in truth.items() for j in range(200)]
    df = pd.DataFrame(rows)
    eff = fit_effects(df)
    for lab, (b, s) in truth.items():
        assert eff.bias[lab] == pytest.approx(b, abs=0.05)
        assert eff.scale[lab] == pytest.approx(s, rel=0.05)
        assert eff.calibrated[lab]
    cal = consensus(df, "calibrated", eff)
    raw = consensus(df, "mean")
    # calibrated ratings of one trajectory agree across labellers far better than raw ones
    spread = lambda c: np.mean([np.ptp(v) for v in c.per_trajectory.values()])  # noqa: E731
    assert spread(cal) < 0.3 * spread(raw)
    assert cal.effects is eff and raw.effects is None


def test_consensus_gain_is_the_mean_of_the_raters_gains():
    from coactive.labeling.quality import consensus

    df = pd.DataFrame([{"labeller": "a", "trajectory_id": "x", "task_id": "t", "rating": 1.0},
                       {"labeller": "b", "trajectory_id": "x", "task_id": "t", "rating": 5.0},
                       {"labeller": "a", "trajectory_id": "y", "task_id": "t", "rating": 4.0}])
    c = consensus(df)
    assert c.gain("x") == 3.0 and c.rating("x") == 3.0 and c.raters("y") == 1
    assert c.gain("x", "exponential") == pytest.approx(((2 - 1) + (32 - 1)) / 2)  # not 2^3 - 1
    assert c.gain("y", "exponential") == 15.0
    with pytest.raises(ConfigError):
        consensus(df, "median")


def test_a_labeller_without_overlap_is_not_calibrated():
    from coactive.labeling.quality import fit_effects

    df = pd.DataFrame([{"labeller": "solo", "trajectory_id": f"s{j}", "task_id": "t",
                        "rating": 1.0 + j % 5} for j in range(10)]
                      + [{"labeller": lab, "trajectory_id": f"t{j}", "task_id": "t",
                          "rating": 1.0 + (j + k) % 5} for k, lab in enumerate("ab")
                         for j in range(10)])
    eff = fit_effects(df)
    assert not eff.calibrated["solo"] and eff.bias["solo"] == 0 and eff.scale["solo"] == 1
    assert eff.calibrated["a"] and eff.overlap["solo"] == 0


def test_persona_files_round_trip_and_are_found_by_name(tmp_path):
    from coactive.labeling.persona_files import (
        LikertProfile,
        PersonaFile,
        find_persona,
        load_persona_file,
        persona_path,
        save_persona,
    )
    from coactive.labeling.preferences import ExpertUser, Persona, get_persona

    p = Persona("mine", {"tilt": 2.5}, safe_distance=0.7)
    pf = PersonaFile(p, likert=LikertProfile(0.07, 0.1, (1.4, 2.6, 3.5, 4.6)), fit={"n": 3})
    path = save_persona(persona_path(tmp_path, "mine"), pf)
    back = load_persona_file(path)
    assert back.persona == p and back.likert == pf.likert and back.fit["n"] == 3
    with pytest.raises(ConfigError, match="exists"):
        save_persona(path, pf)
    assert get_persona("mine", [tmp_path]) == p  # a dataset directory
    assert find_persona("mine", [path]).persona == p  # the file itself
    assert find_persona("other", [tmp_path, path]) is None
    with pytest.raises(ConfigError, match="nor a persona file"):
        get_persona("other", [tmp_path])
    with pytest.raises(ConfigError, match="unknown persona"):
        get_persona("mine")  # not built in, nowhere searched
    assert ExpertUser(get_persona("mine", [tmp_path])).labeller_id == "sim:expert:mine"
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "coactive.persona", "version": 9}')
    with pytest.raises(SchemaVersionError, match="version 9"):
        load_persona_file(bad)
    with pytest.raises(ConfigError, match="persona name"):
        persona_path(tmp_path, "../x")


def test_likert_thresholds_at_the_rounding_points_change_nothing(rng):
    from coactive.labeling.checks import synthetic_candidate_set
    from coactive.labeling.likert import LikertLabeller
    from coactive.labeling.preferences import LinearUser
    from coactive.simulation.catalogue import catalogue

    cs = synthetic_candidate_set(catalogue()[0], 40, rng)
    user = LinearUser(seed=3)
    plain = LikertLabeller(user, noise=0.1, seed=2).rate(cs)
    cut = LikertLabeller(user, noise=0.1, seed=2, thresholds=(1.5, 2.5, 3.5, 4.5)).rate(cs)
    assert np.array_equal(plain, cut)
    strict = LikertLabeller(user, noise=0.0, thresholds=(4.0, 4.3, 4.6, 4.9)).rate(cs)
    assert strict.mean() < LikertLabeller(user, noise=0.0).rate(cs).mean()
    with pytest.raises(ConfigError, match="4 increasing"):
        LikertLabeller(user, thresholds=(1, 3, 2, 4))


def test_the_ratings_user_scores_rated_candidates_and_nothing_else(rng):
    from coactive.labeling.checks import synthetic_candidate_set
    from coactive.labeling.registry import spec
    from coactive.simulation.catalogue import catalogue

    cs = synthetic_candidate_set(catalogue()[0], 5, rng)
    ratings = {t: float(i % 3 + 1) for i, t in enumerate(cs.trajectory_ids)}
    s = spec("ratings")
    assert s.capabilities.ratings and not s.capabilities.edits and s.capabilities.true_scores
    with pytest.raises(ConfigError, match="--gains-from human"):
        s.make()
    m = s.make(ratings=ratings, ratings_source="human:alice")
    assert list(m.score(cs)) == [1.0, 2.0, 3.0, 1.0, 2.0]
    assert m.labeller_id == "ratings:human:alice"
    with pytest.raises(ConfigError, match="rated candidates only"):
        s.make(ratings={}).score(cs)


def test_judgements_and_the_records_learners_train_on(rng):
    from coactive.labeling.checks import synthetic_candidate_set
    from coactive.labeling.judgements import judgements, training_records
    from coactive.simulation.catalogue import catalogue

    cs = synthetic_candidate_set(catalogue()[0], 5, rng)
    ids = cs.trajectory_ids
    now = dt.datetime(2024, 1, 1, tzinfo=dt.UTC)

    def ev(i, kind, shown, fb, other=None, pref=None, who="alice", src="human"):
        return {"event_id": f"e{i}", "task_id": cs.task_id, "labeller": who, "source": src,
                "kind": kind, "shown_id": shown, "feedback_id": fb, "other_id": other,
                "preference": pref, "created_at": now + dt.timedelta(seconds=i),
                "alpha_achieved": None, "xi": None, "meta": None}

    from coactive.datasets.schemas import schema

    fb = pa.Table.from_pylist([
        ev(0, "rerank", ids[0], ids[3]),                       # pick 3 beats top 0
        ev(1, "rerank", ids[0], ids[0]),                       # nothing better: nothing
        ev(2, "pairwise", ids[1], ids[1], ids[2], "better"),   # 1 beats 2
        ev(3, "pairwise", ids[1], ids[4], ids[4], "worse"),    # 4 beats 1
        ev(4, "pairwise", ids[2], ids[2], ids[3], "equal"),    # neither
        ev(5, "rerank", ids[0], ids[2], who="bob"),
    ], schema=schema("feedback"))
    js = judgements(fb, "human:alice")
    assert [(j.first, j.second, j.preference) for j in js] == [
        (ids[3], ids[0], 1.0), (ids[1], ids[2], 1.0), (ids[4], ids[1], 1.0),
        (ids[2], ids[3], 0.5)]
    assert len(judgements(fb, "human")) == 5 and judgements(fb, "simulated") == []
    recs = training_records(js, {cs.task_id: cs})[cs.task_id]
    assert len(recs) == 3  # equal gives no record
    full, shown, phi = recs[0]  # a re-rank: the whole set, the top shown, the pick's phi
    assert full is cs and shown == 0 and np.array_equal(phi, cs.phi[3])
    pair, shown, phi = recs[1]  # a side-by-side: the pair alone, the loser shown
    assert pair.trajectory_ids == (ids[2], ids[1]) and shown == 0
    assert np.array_equal(phi, cs.phi[1])
