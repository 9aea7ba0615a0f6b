"""Studies on what people did: human ratings as the ground truth (nDCG by hand on a small
case, agreement in the report, regret with the ratings user), coverage refused or skipped,
and learners pre-trained on a consistent person's re-ranks starting higher."""

from __future__ import annotations

import json

import numpy as np
import pytest

from coactive.cli import main
from coactive.errors import ConfigError, DatasetError
from coactive.reports.study import load_config, read_rounds, read_study, run_study


def _dcg(gains, k):
    return sum(g / np.log2(i + 2) for i, g in enumerate(gains[:k]))


def _consensus(scenario, task):
    """By hand: each candidate's mean over the people of their first (not repeated) rating."""
    from coactive.datasets import Dataset

    ids = Dataset(scenario.path).candidate_set(task).trajectory_ids
    first: dict[str, list[int]] = {t: [] for t in ids}
    for p in scenario.people.values():
        seen = set()
        for post in p.posted:
            t = post["trajectory_id"]
            if t in first and t not in seen:
                first[t].append(post["rating"])
                seen.add(t)
    return ids, np.array([np.mean(first[t]) for t in ids])


def test_human_gains_match_a_hand_computation_and_the_report_shows_agreement(
        scenario, tmp_path, capsys):
    task = scenario.tasks[0]
    run = tmp_path / "run"
    assert main(["study", "--dataset", str(scenario.path), "--out", str(run), "--tasks", task,
                 "--gains-from", "human", "--rounds", "1", "--workers", "-1", "--no-record",
                 "--report"]) == 0
    ids, g = _consensus(scenario, task)
    # round 1 of untrained TPP ranks in candidate (planner) order: nDCG@k of that order
    ideal = np.sort(g)[::-1]
    row = read_rounds(run).iloc[0]
    assert row["ndcg1"] == pytest.approx(_dcg(g, 1) / _dcg(ideal, 1), abs=1e-12)
    assert row["ndcg3"] == pytest.approx(_dcg(g, 3) / _dcg(ideal, 3), abs=1e-12)
    study = read_study(run)
    assert study["config"]["gains_from"] == "human"
    people = study["people"]
    assert people["gains_from"] == "human" and people["consensus"] == "mean"
    assert people["agreement"]["trajectories"] == 10 and people["agreement"]["people"] == 3
    assert people["answered_by"]["user"] == "expert"  # the simulated expert answered
    report = (run / "report.md").read_text()
    assert "nDCG gains from human (mean consensus" in report
    assert "Krippendorff's alpha (ordinal)" in report and "over the 10 trajectories" in report
    assert "Single ratings:" in report
    assert "The robot's feedback came from: simulated expert" in report


def test_ratings_user_answers_with_the_people_and_regret_is_in_rating_points(scenario,
                                                                            tmp_path):
    task = scenario.tasks[1]
    run = tmp_path / "run"
    assert main(["study", "--dataset", str(scenario.path), "--out", str(run), "--tasks", task,
                 "--gains-from", "human", "--user", "ratings", "--rounds", "3", "--workers",
                 "-1", "--no-record", "--report"]) == 0
    _, g = _consensus(scenario, task)
    df = read_rounds(run)
    assert df.iloc[0]["regret"] == pytest.approx(g.max() - g[0])  # top: candidate 0
    assert (df["regret"] >= 0).all() and df["user"].eq("ratings").all()
    report = (run / "report.md").read_text()
    assert "Regret against the people's ratings (rating points)" in report
    assert "Its true scores are the same people's ratings" in report
    # calibrated: each labeller's bias and scale in the report
    run2 = tmp_path / "calibrated"
    assert main(["study", "--dataset", str(scenario.path), "--out", str(run2), "--tasks", task,
                 "--gains-from", "human", "--consensus", "calibrated", "--user", "ratings",
                 "--rounds", "1", "--workers", "-1", "--no-record", "--report"]) == 0
    labs = read_study(run2)["people"]["labellers"]
    assert labs["alice"]["bias"] > 0.3 and labs["carol"]["bias"] < -0.3
    assert "| alice |" in (run2 / "report.md").read_text()


def test_unrated_tasks_are_refused_with_counts_or_skipped(scenario, people_dir, tmp_path):
    from coactive.reports.benchmarks.bench_study import synthetic_dataset

    synthetic_dataset(people_dir, ["h04-skewers"], per_task=10, seed=5)  # nobody rated it
    over = dict(gains_from="human", rounds=1, tasks=(scenario.tasks[0], "h04-skewers"))
    with pytest.raises(DatasetError) as e:
        run_study(load_config(None, None, over), people_dir, tmp_path / "a", workers=-1,
                  record=False)
    assert "h04-skewers: 0 of 10 candidates rated, by 0 people" in str(e.value)
    assert "--skip-unrated" in str(e.value)
    assert not (tmp_path / "a").exists()  # refused before anything ran
    res = run_study(load_config(None, None, {**over, "skip_unrated": True}), people_dir,
                    tmp_path / "b", workers=-1, record=False)
    assert res.cells_total == 1
    assert read_study(tmp_path / "b")["people"]["skipped_tasks"] == ["h04-skewers"]
    with pytest.raises(DatasetError, match="nobody called 'zed' rated"):
        run_study(load_config(None, None, {**over, "gains_from": "human:zed"}), people_dir,
                  tmp_path / "c", workers=-1, record=False)


@pytest.mark.parametrize("bad, match", [
    ({"gains_from": "robots"}, "gains_from"),
    ({"user": "ratings"}, "answers with people's ratings"),
    ({"user": "ratings", "gains_from": "human", "feedback": "zerog"}, "zero-G"),
    ({"consensus": "calibrated"}, "needs gains_from 'human'"),
    ({"consensus": "calibrated", "gains_from": "human:alice"}, "needs gains_from 'human'"),
    ({"pretrain_from": "human:"}, "pretrain_from"),
    ({"consensus": "median", "gains_from": "human"}, "consensus must be one of"),
])
def test_bad_people_settings_are_refused(bad, match):
    with pytest.raises(ConfigError, match=match):
        load_config(None, None, bad)


def test_new_fields_at_their_defaults_keep_old_fingerprints():
    """A RUN made before the people fields existed still resumes."""
    import dataclasses
    import hashlib

    from coactive.reports.study.config import ADDED_FIELDS

    cfg = load_config(None, None, {"algorithms": ("tpp", "mmp-online"), "seeds": 3})
    old = {k: v for k, v in cfg.to_dict().items() if k not in ADDED_FIELDS}
    assert cfg.fingerprint() == hashlib.sha1(
        json.dumps(old, sort_keys=True).encode()).hexdigest()[:16]
    assert dataclasses.replace(cfg, gains_from="human").fingerprint() != cfg.fingerprint()


def test_pretraining_on_a_consistent_persons_reranks_starts_higher(scenario, tmp_path, capsys):
    """Each person re-ranked every task once through the service; a learner pre-trained on
    that person's re-ranks of the *other* tasks (pretrain_on others: each test task is held
    out) ranks the test task's candidates better at round 1 than the untrained learner does,
    by the same person's ratings. Deterministic (round 1 involves no user randomness);
    tolerance: at least 0.1 nDCG@3 better on average over the 11 tasks (seen: 0.15-0.4)."""
    results = {}
    for name in scenario.people:
        over = dict(algorithms=("tpp", "tpp-pretrained", "mmp-online", "mmp-online-pretrained"),
                    user="ratings", gains_from=f"human:{name}", pretrain_from=f"human:{name}",
                    rounds=1, mmp_c_grid=(1.0,))
        run = tmp_path / name
        run_study(load_config(None, None, over), scenario.path, run, workers=-1, record=False)
        df = read_rounds(run)
        results[name] = df.groupby("algorithm")["ndcg3"].mean()
        pre = read_study(run)["people"]["pretraining"]
        reranks = scenario.people[name].reranks
        assert pre["events"]["rerank"] == len(reranks) == len(scenario.tasks)
        assert pre["events"]["rerank_used"] == sum(r["pick"] != r["shown"] for r in reranks)
    with capsys.disabled():
        print("\nround-1 nDCG@3 on held-out tasks, by each person's own ratings: " + "; ".join(
            f"{n}: TPP {r['tpp']:.3f} -> pre-trained {r['tpp-pretrained']:.3f}, MMP-online "
            f"{r['mmp-online']:.3f} -> {r['mmp-online-pretrained']:.3f}"
            for n, r in results.items()))
    for r in results.values():
        assert r["tpp-pretrained"] >= r["tpp"] + 0.1
        assert r["mmp-online-pretrained"] >= r["mmp-online"] + 0.05


def test_the_environment_api_takes_people_as_the_ground_truth(scenario):
    import coactive.env

    task = scenario.tasks[2]
    env = coactive.env.make(scenario.path, tasks=[task], user="ratings", gains_from="human",
                            rounds=2, seed=0)
    ctx, _ = env.reset(seed=0)
    _, g = _consensus(scenario, task)
    np.testing.assert_allclose(env.true_scores(task), g)  # s* = the people's mean rating
    _, reward, _, _, info = env.step(np.arange(ctx.candidates.n))
    assert info["regret"] == pytest.approx(g.max() - g[0]) == -reward
    assert info["ndcg1"] == pytest.approx(g[0] / g.max())
