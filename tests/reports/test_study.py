"""The study runner: config precedence, the grid, cells, resume, determinism, Ray."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest

from coactive.datasets import Dataset
from coactive.errors import ConfigError, DatasetError
from coactive.reports.study import (
    StudyConfig,
    build_grid,
    load_config,
    read_cells,
    read_rounds,
    read_study,
    read_trace,
    study_tasks,
)
from tests.reports.conftest import BASE, SMALL_TABLE1, run_preset


def test_flags_win_over_file_which_wins_over_preset(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('preset = "regret-bound"\nrounds = 50\nalphas = [0.5, 1.0]\n[study]\nseeds = 2\n')
    cfg = load_config(None, f, {"rounds": 7, "seeds": None})
    assert cfg.study == "regret-bound" and cfg.user == "linear"  # from the preset
    assert cfg.alphas == (0.5, 1.0) and cfg.seeds == 2  # from the file
    assert cfg.rounds == 7  # the flag
    assert load_config("table1").rounds == 20 and load_config("table1").seeds == 10


@pytest.mark.parametrize("bad", [
    {"algorithms": ("tpp", "svm")}, {"alphas": (0.0,)}, {"alphas": (1.5,)}, {"rounds": 0},
    {"user": "robot"}, {"feedback": "shout"}, {"noises": (-0.1,)}, {"variants": ("moon",)},
    {"seeds": 1.5}, {"nonsense": 1},
])
def test_bad_settings_are_refused(bad):
    with pytest.raises(ConfigError):
        load_config(None, None, bad)


def test_unknown_preset_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="known: table1"):
        load_config("table2")
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(None, tmp_path / "nope.toml")


def test_grid_is_the_full_product():
    cfg = StudyConfig(algorithms=("tpp", "mmp-online"), user="linear", alphas=(0.25, 1.0),
                      noises=(0.0, 0.1, 0.2), seeds=4)
    cells = build_grid(cfg, ["a", "b"])
    # MMP-online's C is chosen over the whole study: one cell per grid value
    n_c = len(cfg.mmp_c_grid)
    assert len(cells) == (1 + n_c) * 2 * 3 * 2 * 4
    assert {c.c for c in cells if c.algorithm == "mmp-online"} == set(cfg.mmp_c_grid)
    assert {c.c for c in cells if c.algorithm == "tpp"} == {None}
    assert len({c.key for c in cells}) == len(cells)
    per_cell = dataclasses.replace(cfg, mmp_c_selection="cell")
    assert len(build_grid(per_cell, ["a", "b"])) == 2 * 2 * 3 * 2 * 4
    assert {c.seed for c in cells} == set(cfg.seed_values())
    # personas only multiply the expert's cells
    assert len(build_grid(StudyConfig(personas=("default", "cautious")), ["a"])) == 2
    assert len(build_grid(StudyConfig(user="linear", personas=("default", "cautious")), ["a"])) == 1


class _NoVariants:
    def task_ids(self):
        return list(BASE)

    def has_variants(self):
        return False


def test_generalization_on_a_dataset_without_variants_says_how_to_build_one():
    with pytest.raises(DatasetError, match="coactive generate --tasks all"):
        study_tasks(load_config("generalization"), _NoVariants())


def test_generalization_refuses_real_dataset_without_variants(base_only_dataset, tmp_path):
    with pytest.raises(DatasetError, match="coactive generate --tasks all"):
        run_preset("generalization", {}, base_only_dataset, tmp_path / "run")
    assert not (tmp_path / "run" / "rounds").exists()  # stopped before any work


def test_small_table1_rows_and_manifest(table1_run, tiny_dataset):
    df = read_rounds(table1_run)
    cfg = load_config("table1", overrides=SMALL_TABLE1)
    n_cells = len(SMALL_TABLE1["algorithms"]) * len(BASE) * SMALL_TABLE1["seeds"]
    assert len(df) == n_cells * SMALL_TABLE1["rounds"]
    assert sorted(df["round"].unique()) == list(range(1, 9))
    assert set(df["task_id"]) == set(BASE)  # base tasks only, not the variants
    assert df["bound"].isna().all()  # the expert has no w*
    assert ((df["ndcg1"] >= 0) & (df["ndcg1"] <= 1) & (df["ndcg3"] <= 1)).all()
    assert (df["regret"] >= 0).all()
    # avg_regret is the running mean of regret within each cell
    for _, g in df.groupby(["algorithm", "task_id", "seed"]):
        np.testing.assert_allclose(g["avg_regret"], g["regret"].cumsum() / g["round"])
    # the activity column follows the catalogue
    assert dict(df.groupby("task_id")["activity"].first()) == {
        "m01-cereal": "manipulation", "e01-eggs": "environment", "h01-knife": "human"}
    study = read_study(table1_run)
    import coactive

    assert study["coactive_version"] == coactive.__version__
    assert study["seeds"] == list(cfg.seed_values())
    assert study["config"]["algorithms"] == list(SMALL_TABLE1["algorithms"])
    cells = read_cells(table1_run)
    assert len(cells) == n_cells
    mmp = cells[cells["algorithm"] == "mmp-online"]
    assert set(mmp["C"]) <= {0.1, 10.0} and mmp["C"].notna().all()
    assert cells[cells["algorithm"] != "mmp-online"]["C"].isna().all()
    trace = read_trace(table1_run)
    assert len(trace) == len(df)
    assert trace["top_trajectory_id"].str.startswith(tuple(b + "/" for b in BASE)).all()


def test_regret_and_ndcg_are_those_of_the_shown_trajectory(table1_run, tiny_dataset):
    """Recompute round 1 of one TPP cell: TPP starts at w = 0, so it shows the planner's first
    candidate; its regret is max s* - s* of it, its nDCG@1 gain over the best gain."""
    from coactive.datasets import Dataset
    from coactive.labeling.preferences import ExpertUser

    df = read_rounds(table1_run)
    trace = read_trace(table1_run)
    sel = (df["algorithm"] == "tpp") & (df["task_id"] == "e01-eggs") & (df["round"] == 1)
    row = df[sel].iloc[0]
    top = trace[(trace["algorithm"] == "tpp") & (trace["task_id"] == "e01-eggs")
                & (trace["round"] == 1)].iloc[0]["top_trajectory_id"]
    cs = Dataset(tiny_dataset).candidate_set("e01-eggs", with_trajectories=True)
    assert top == cs.trajectory_ids[0]
    s = ExpertUser().score(cs)
    assert row["regret"] == pytest.approx(s.max() - s[0])
    labels = Dataset(tiny_dataset).read_labels().to_pandas().set_index("trajectory_id")["rating"]
    ratings = labels.loc[list(cs.trajectory_ids)].to_numpy(float)
    # the table1 preset uses the paper's exponential gains, 2^r - 1 (hand computation)
    assert read_study(table1_run)["config"]["ndcg_gain"] == "exponential"
    gains = 2.0 ** ratings - 1.0
    assert row["ndcg1"] == pytest.approx(gains[0] / gains.max())
    assert row["ndcg1"] != pytest.approx(ratings[0] / ratings.max())  # not the linear one


def _frame(run):
    return read_rounds(run).reset_index(drop=True)


def test_same_seeds_same_rows_and_other_seed_differs(tiny_dataset, tmp_path):
    over = dict(algorithms=("tpp", "manual"), seeds=2, rounds=6, noises=(0.3,), workers=-1,
                record=False, tasks=("e01-eggs",))
    run_preset("table1", over, tiny_dataset, tmp_path / "a")
    run_preset("table1", over, tiny_dataset, tmp_path / "b")
    pd.testing.assert_frame_equal(_frame(tmp_path / "a"), _frame(tmp_path / "b"))
    run_preset("table1", {**over, "seed": 99}, tiny_dataset, tmp_path / "c")
    a, c = _frame(tmp_path / "a"), _frame(tmp_path / "c")
    assert not set(a["seed"]) & set(c["seed"])
    assert not np.array_equal(a["ndcg3"].to_numpy(), c["ndcg3"].to_numpy()) or \
        not np.array_equal(a["regret"].to_numpy(), c["regret"].to_numpy())


def test_resume_skips_done_cells_and_rebuilds_a_torn_batch(tiny_dataset, tmp_path):
    from coactive.datasets.io import part_files

    over = dict(algorithms=("tpp", "geometric"), seeds=2, rounds=5, noises=(0.2,), workers=-1,
                record=False, batch_size=2)
    full = tmp_path / "full"
    run_preset("table1", over, tiny_dataset, full)
    run = tmp_path / "run"
    first = run_preset("table1", over, tiny_dataset, run)
    assert first.cells_run == first.cells_total == 12
    again = run_preset("table1", over, tiny_dataset, run)
    assert again.cells_run == 0
    # A batch that died after its rounds part but before its cells part is redone.
    victim = part_files(run / "cells")[0]
    victim.unlink()
    third = run_preset("table1", over, tiny_dataset, run)
    assert third.cells_run == 2
    pd.testing.assert_frame_equal(_frame(run), _frame(full))
    assert len(part_files(run / "rounds")) == len(part_files(run / "cells")) == 6


def test_a_run_with_another_config_is_refused(tiny_dataset, tmp_path):
    over = dict(algorithms=("geometric",), seeds=1, rounds=3, workers=-1, record=False,
                tasks=("m01-cereal",))
    run_preset("table1", over, tiny_dataset, tmp_path / "r")
    with pytest.raises(ConfigError, match="different config"):
        run_preset("table1", {**over, "rounds": 4}, tiny_dataset, tmp_path / "r")
    # workers and recording are not part of what a cell computes
    res = run_preset("table1", {**over, "batch_size": 3}, tiny_dataset, tmp_path / "r")
    assert res.cells_run == 0


def test_generalization_pretrained_and_oracle(tiny_dataset, tmp_path):
    run_preset("generalization", dict(
        seeds=2, rounds=4, record=False, tasks=("m01-cereal",),
        algorithms=("tpp-pretrained", "tpp", "oracle-svm", "manual"), pretrain_rounds=3),
        tiny_dataset, tmp_path / "g")
    df = read_rounds(tmp_path / "g")
    assert set(df["task_id"]) == set(
        f"m01-cereal~{k}" for k in ("object", "env", "both"))
    first = df[df["round"] == 1].set_index(["algorithm", "task_id", "seed"])
    # untrained TPP shows the planner's first candidate; pre-trained TPP has learned weights
    # and Oracle-SVM never changes its ranking
    tr = read_trace(tmp_path / "g")
    orc = tr[tr["algorithm"] == "oracle-svm"].groupby(["task_id", "seed"])["top_trajectory_id"]
    assert (orc.nunique() == 1).all()
    assert len(first) == 4 * 3 * 2
    # the report draws the curves and decides "pre-trained starts higher" from round 1
    from coactive.reports.report import build_report

    rep = build_report(tmp_path / "g")
    assert (tmp_path / "g" / "figures" / "generalization.png").exists()
    starts = [v for v in rep.verdicts if v.claim.startswith("TPP pre-trained starts higher")]
    assert len(starts) == 3
    for v in starts:
        kind = v.claim.split("~")[1].split()[0]
        r1 = df[(df["round"] == 1) & (df["task_id"] == f"m01-cereal~{kind}")]
        a = r1[r1["algorithm"] == "tpp-pretrained"].groupby("seed")["ndcg3"].mean().mean()
        b = r1[r1["algorithm"] == "tpp"].groupby("seed")["ndcg3"].mean().mean()
        assert v.held == (a > b) and v.values["a"] == pytest.approx(a)


def test_user_study_counts_and_cross_scores(tiny_dataset, tmp_path):
    run_preset("user-study", dict(
        personas=("cautious", "efficient"), feedback="rerank", seeds=1, rounds=10,
        record=False, satisfied_tol=0.05, max_tasks=2, noises=(0.0,)), tiny_dataset,
        tmp_path / "u")
    cells = read_cells(tmp_path / "u")
    assert set(cells["persona"]) == {"cautious", "efficient"}
    assert len(cells) == 2 * 2
    for _, c in cells.iterrows():
        cross = json.loads(c["cross_scores"])
        assert set(cross) == {"cautious", "efficient"} - {c["persona"]}
        assert 1 <= c["self_score"] <= 5
        assert c["n_rerank"] + c["n_zerog"] <= c["rounds_played"]
        if c["satisfied_round"] == c["satisfied_round"]:  # not NaN: the cell ended there
            assert c["rounds_played"] == c["satisfied_round"]
    df = read_rounds(tmp_path / "u")
    assert df.groupby(["persona", "task_id"])["round"].max().le(10).all()
    from coactive.reports.report import build_report

    rep = build_report(tmp_path / "u")
    md = rep.markdown.read_text()
    assert "User-study analogue" in md
    for persona, g in cells.groupby("persona"):
        line = next(ln for ln in md.splitlines() if ln.startswith(f"| {persona} |"))
        assert f"{g['self_score'].mean():.2f} ({g['self_score'].std(ddof=0):.2f})" in line
        assert f"{g['n_rerank'].mean():.1f} ({g['n_rerank'].std(ddof=0):.1f})" in line
    (v,) = [v for v in rep.verdicts if v.claim.startswith("Each user's learned")]
    cross = [np.mean(list(json.loads(c).values())) for c in cells["cross_scores"]]
    assert v.held == (cells["self_score"].mean() > np.mean(cross))
    # the gaps beside the paper's Table 2, and the personas measured without a learner
    from coactive.labeling.personas import persona_agreement
    from coactive.labeling.preferences import get_persona
    from coactive.reports.report import self_cross_gaps

    pairs = [(g["self_score"].mean(),
              np.mean([np.mean(list(json.loads(c).values())) for c in g["cross_scores"]]))
             for _, g in cells.groupby("persona")]
    a, s = self_cross_gaps(pairs)
    assert f"mean |self - cross| {a:.2f} and signed {s:+.2f}" in md
    assert "the paper's five users (its Table 2): 0.60 and +0.24" in md
    ds = Dataset(tiny_dataset)
    tasks = [t for t in ds.task_ids() if "~" not in t]  # the variants are not new tasks
    agree = persona_agreement(ds.candidate_sets(tasks, with_trajectories=True),
                              [get_persona("cautious"), get_persona("efficient")])
    assert f"| cautious | 1.00 | {agree.correlation[0][1]:.2f} |" in md


def test_self_cross_gaps():
    from coactive.reports.report import self_cross_gaps

    assert self_cross_gaps([(5.0, 4.0), (3.0, 4.0)]) == (1.0, 0.0)


@pytest.mark.ray
def test_ray_gives_the_same_rows_as_in_process(tiny_dataset, tmp_path):
    over = dict(algorithms=("tpp", "mmp-online", "geometric"), seeds=2, rounds=5,
                noises=(0.2,), record=False, mmp_c_grid=(1.0,))
    run_preset("table1", {**over, "workers": -1}, tiny_dataset, tmp_path / "local")
    res = run_preset("table1", {**over, "workers": 2}, tiny_dataset, tmp_path / "ray")
    assert res.cells_run == 18
    pd.testing.assert_frame_equal(_frame(tmp_path / "local"), _frame(tmp_path / "ray"))


def test_cli_study_report_and_view(tiny_dataset, tmp_path, capsys):
    from coactive.cli import main

    run = tmp_path / "cli"
    rc = main(["study", "--dataset", str(tiny_dataset), "--out", str(run), "--preset", "table1",
               "--algorithms", "tpp,geometric", "--seeds", "2", "--rounds", "3", "--noise", "0.2",
               "--tasks", "e01-eggs", "--workers", "-1", "--report"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "4 cells run (0 already done)" in out and "report.md" in out
    assert (run / "report.html").exists() and (run / "study.rrd").exists()
    assert read_study(run)["config"]["noises"] == [0.2]
    rc = main(["view", "--dataset", str(tiny_dataset), "--trajectory", "e01-eggs/001",
               "--save", str(tmp_path / "v.rrd")])
    assert rc == 0 and (tmp_path / "v.rrd").stat().st_size > 0
    # errors come back as exit code 2 with the message, not a traceback
    rc = main(["study", "--dataset", str(tiny_dataset), "--out", str(tmp_path / "bad"),
               "--algorithms", "tpp,svm", "--workers", "-1"])
    assert rc == 2 and "unknown algorithms ['svm']" in capsys.readouterr().err


def test_mmp_c_is_chosen_once_over_the_study(table1_run):
    """Study-level hindsight: every MMP-online cell of a setting uses the one C whose cells
    score best on average over all tasks and seeds, and its rows are those of RUN/mmp-grid."""
    from coactive.reports.study import MMP_GRID_DIR

    cells = read_cells(table1_run)
    mmp = cells[cells["algorithm"] == "mmp-online"]
    assert mmp["C"].nunique() == 1
    chosen = float(mmp["C"].iloc[0])
    means = {}
    for c in SMALL_TABLE1["mmp_c_grid"]:
        g = read_rounds(table1_run / MMP_GRID_DIR / f"C={c:g}")
        means[c] = ((g["ndcg1"] + g["ndcg3"]) / 2).mean()
    assert chosen == max(means, key=lambda c: (means[c], -c))
    got = read_rounds(table1_run)
    got = got[got["algorithm"] == "mmp-online"].reset_index(drop=True)
    want = read_rounds(table1_run / MMP_GRID_DIR / f"C={chosen:g}")
    pd.testing.assert_frame_equal(got, want.reset_index(drop=True))
    # the whole grid of cells, per C, is kept beside the choice
    n_cells = len(cells[cells["algorithm"] == "tpp"])
    for c in SMALL_TABLE1["mmp_c_grid"]:
        assert len(read_cells(table1_run / MMP_GRID_DIR / f"C={c:g}")) == n_cells


def test_per_cell_hindsight_keeps_each_cells_best(tiny_dataset, tmp_path):
    run_preset("table1", {**SMALL_TABLE1, "algorithms": ("mmp-online",),
                          "mmp_c_selection": "cell", "seeds": 2}, tiny_dataset, tmp_path / "pc")
    cells = read_cells(tmp_path / "pc")
    assert set(cells["C"]) <= set(SMALL_TABLE1["mmp_c_grid"])
    assert not (tmp_path / "pc" / "mmp-grid").exists()


def test_hindsight_on_the_first_seeds_only(tiny_dataset, tmp_path):
    """hindsight_seeds = 1: the C grid is played on the first seed, the other seeds play the C
    chosen there (cheaper: one MMP-online cell per cell of the study beyond the first seed)."""
    from coactive.reports.study import MMP_GRID_DIR

    over = {**SMALL_TABLE1, "algorithms": ("tpp", "mmp-online"), "hindsight_seeds": 1,
            "rounds": 5}
    res = run_preset("table1", over, tiny_dataset, tmp_path / "h")
    seeds = load_config("table1", overrides={k: v for k, v in over.items()}).seed_values()
    n_tasks = len(BASE)
    # tpp: 3 seeds x 3 tasks; mmp: 2 C x 1 seed x 3 tasks on the grid + 2 seeds x 3 tasks after
    assert res.cells_total == res.cells_run == 9 + 2 * n_tasks + 2 * n_tasks
    cells = read_cells(tmp_path / "h")
    mmp = cells[cells["algorithm"] == "mmp-online"]
    assert sorted(mmp["seed"]) == sorted(list(seeds) * n_tasks)
    assert mmp["C"].nunique() == 1  # one C for the setting, chosen on the first seed
    for c in SMALL_TABLE1["mmp_c_grid"]:
        grid = read_cells(tmp_path / "h" / MMP_GRID_DIR / f"C={c:g}")
        assert set(grid["seed"]) == {seeds[0]}
    assert run_preset("table1", over, tiny_dataset, tmp_path / "h").cells_run == 0  # resume
    with pytest.raises(ConfigError, match="fewer than the seeds"):
        load_config("table1", overrides={"hindsight_seeds": 10})
