"""The regret-bound preset, reduced, with fixed seeds: the theorem holds at every T, the rate
is at least the bound's, less informative feedback costs regret; and TPP beats Geometric on
the default dataset (slow)."""

from __future__ import annotations

import numpy as np
import pytest

from coactive.reports.report import build_report, loglog_slope
from coactive.reports.study import load_config, read_cells, read_rounds, run_study
from tests.reports.conftest import run_preset

REDUCED = dict(algorithms=("tpp",), alphas=(0.25, 1.0), noises=(0.0, 0.2), rounds=120, seeds=3,
               workers=-1, record=False, seed=11)


@pytest.fixture(scope="module")
def bound_run(tiny_dataset, tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "bound"
    run_preset("regret-bound", REDUCED, tiny_dataset, run)
    return run


def test_tpp_regret_below_the_bound_at_every_T(bound_run):
    """A theorem for any feedback sequence given the achieved slacks: a violation is a bug."""
    df = read_rounds(bound_run)
    assert len(df) == 2 * 2 * 3 * 3 * 120
    assert df["bound"].notna().all() and df["xi"].notna().all()
    assert (df["avg_regret"] <= df["bound"] + 1e-12).all()
    # the bound is recomputed here from its parts: R, ||w*||, alpha and the xi so far
    cells = read_cells(bound_run).set_index(["alpha", "noise", "task_id", "seed"])
    for key, g in df.groupby(["alpha", "noise", "task_id", "seed"]):
        c = cells.loc[key]
        T = g["round"].to_numpy()
        alpha = key[0]
        expect = np.cumsum(g["xi"]) / (alpha * T) + 2 * c["R"] * c["norm_w"] / (alpha * np.sqrt(T))
        np.testing.assert_allclose(g["bound"], expect, rtol=1e-9)


def test_noiseless_alpha_one_slope_at_most_minus_0_3(bound_run):
    df = read_rounds(bound_run)
    sub = df[(df["alpha"] == 1.0) & (df["noise"] == 0.0)]
    curve = sub.groupby("round")["avg_regret"].mean()
    assert loglog_slope(curve.index.to_numpy(), curve.to_numpy()) <= -0.3


def test_less_informative_feedback_costs_more_regret(bound_run):
    df = read_rounds(bound_run)
    last = df[(df["round"] == 120) & (df["noise"] == 0.0)]
    by_alpha = last.groupby("alpha")["avg_regret"].mean()
    assert by_alpha[0.25] > by_alpha[1.0]
    # the achieved alpha is what was asked for, or more (least-improvement feedback)
    fb = df[df["noise"] == 0.0]
    assert (fb["alpha_achieved"] >= fb["alpha"] - 1e-9).all()


def test_regret_verdicts_match_the_numbers(bound_run):
    rep = build_report(bound_run)
    df = read_rounds(bound_run)
    by = {v.claim: v for v in rep.verdicts}
    below = by["TPP's average regret below the bound at every T (every cell)"]
    assert below.held == bool((df["avg_regret"] <= df["bound"] * (1 + 1e-9) + 1e-12).all())
    for alpha in (0.25, 1.0):
        v = by[f"TPP's log-log slope of average regret vs T (alpha {alpha:g}, noise 0) at least "
               "as steep as the bound's -0.5"]
        sub = df[(df["alpha"] == alpha) & (df["noise"] == 0.0)]
        c = sub.groupby("round")["avg_regret"].mean()
        slope = loglog_slope(c.index.to_numpy(), c.to_numpy())
        assert v.values["slope"] == pytest.approx(slope)
        assert v.held == (slope <= -0.5)
        assert f"TPP slope {slope:.2f}" in v.evidence
    v = by["Final average regret grows as alpha shrinks (noise 0)"]
    last = df[(df["round"] == 120) & (df["noise"] == 0.0)].groupby("alpha")["avg_regret"].mean()
    assert v.held == bool(last[0.25] > last[1.0])
    assert (bound_run / "figures" / "regret_loglog.png").stat().st_size > 1000
    assert "regret_loglog.png" in rep.markdown.read_text()


@pytest.mark.slow
@pytest.mark.sim
def test_tpp_beats_geometric_on_the_default_dataset(tmp_path):
    """The default dataset (`coactive generate` on the planner) with the simulated expert and
    re-rank feedback. CI runs it reduced (three tasks, one per activity type, 20 candidates,
    3 seeds); COACTIVE_FULL_SCALE=1 runs the default itself (16 tasks x 80, 10 seeds).
    Claim: TPP's mean nDCG@1 over the 20 rounds is above Geometric's, by more than the
    95% confidence half-width of the per-seed difference."""
    import os

    pytest.importorskip("coactive.simulation.planner")
    from coactive.datasets.build import generate
    from coactive.reports.report import mean_ci

    full = os.environ.get("COACTIVE_FULL_SCALE") == "1"
    ds = tmp_path / "ds"
    rep = generate(ds, tasks=None if full else "m01-cereal,e01-eggs,h01-knife",
                   per_task=80 if full else 20, seed=0, workers=2, progress=False)
    assert not rep.failed, rep.failed
    cfg = load_config("table1", overrides=dict(algorithms=("tpp", "geometric"),
                                               seeds=10 if full else 3))
    run_study(cfg, ds, tmp_path / "run", workers=2 if full else -1, record=False)
    df = read_rounds(tmp_path / "run")
    per_seed = df.groupby(["algorithm", "seed"])["ndcg1"].mean().unstack("algorithm")
    diff, half = mean_ci((per_seed["tpp"] - per_seed["geometric"]).to_numpy())
    assert diff > 0, f"TPP - Geometric nDCG@1 = {diff:.3f} +- {half:.3f}"
    assert diff > half or len(per_seed) < 3, f"not resolved: {diff:.3f} +- {half:.3f}"
