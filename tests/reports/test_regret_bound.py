"""The regret bound TPP inherits from the Preference Perceptron (Shivaswamy and Joachims 2012;
:mod:`coactive.labeling.bound`), and TPP against Geometric.

1. **The proof, round by round, on TPP's own weights.** With s* = w* . phi, y_t the top of TPP's
   ranking and ybar_t the user's answer, the proof rests on two facts about w_{T+1}:

   - w* . w_{T+1} = sum_t (s*(ybar_t) - s*(y_t)) >= alpha T REG_T - sum_t xi_t
     (alpha-informative feedback with slacks xi_t);
   - ||w_{T+1}||^2 <= 4 R^2 T, because w_t . phi(y_t) >= w_t . phi(ybar_t) (y_t maximised w_t
     and ybar_t is one of the round's candidates) and ||phi(ybar_t) - phi(y_t)|| <= 2 R.

   Cauchy-Schwarz joins them into REG_T <= sum xi / (alpha T) + 2 R ||w*|| / (alpha sqrt T).
   Both facts are checked at every T here, on a context stream built at library level (each
   round a task drawn, seeded, from six, and a fresh subsample of its candidate pool: what the
   science-fidelity issue adds to the study as ``--context stream``), with R recomputed here from
   the pool's features (centred per task, see :mod:`coactive.labeling.bound`).
2. **The reduced regret-bound preset**: below the bound at every T, with R and ||w*|| recomputed
   from the dataset's own features file and the user's seed, not read from the run's tables;
   the study's ``R`` and ``norm_w`` columns are checked against those values.
3. **TPP above Geometric**: on planner datasets, one dataset seed per replicate (fast), and on
   the default dataset (slow).
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

import numpy as np
import pyarrow.compute as pc
import pyarrow.dataset as pads
import pytest

from coactive.datasets import Dataset
from coactive.datasets.candidates import CandidateSet
from coactive.labeling.bound import measured_R, regret_bound
from coactive.labeling.feedback import NoiseModel, SimulatedUser
from coactive.labeling.preferences import LinearUser
from coactive.learners import TPP
from coactive.reports.report import build_report, loglog_slope
from coactive.reports.study import load_config, read_cells, read_rounds
from coactive.seeding import derive_seed
from coactive.simulation.feature_layout import PHI_DIM

from .conftest import BASE, run_in_process

# ------------------------------------------------------------------------------------------
# 1. The proof on a context stream

STREAM_TASKS = ("m01-cereal", "m03-soda", "e01-eggs", "e03-milk", "h01-knife", "h02-scissors")
POOL = 40
"""Candidates per task in the stream's pool."""
K = 10
"""Candidates drawn afresh from the pool each round."""
ROUNDS = 300


@pytest.fixture(scope="module")
def pool(tmp_path_factory) -> list[CandidateSet]:
    """The stream's pool: synthetic arm motions with the project's real features
    (:func:`~coactive.reports.benchmarks.bench_study.synthetic_dataset`), read back through
    the Dataset API, each dimension divided by its std over the pool (the study's scaling,
    computed here), so that no unit dominates."""
    from coactive.reports.benchmarks.bench_study import synthetic_dataset

    out = synthetic_dataset(tmp_path_factory.mktemp("pool") / "ds", STREAM_TASKS,
                            per_task=POOL, seed=5)
    sets = Dataset(out).candidate_sets(list(STREAM_TASKS))
    std = np.vstack([cs.phi for cs in sets]).std(axis=0)
    scale = np.where(std > 1e-6, std, 1.0)
    return [dataclasses.replace(cs, phi=cs.phi / scale) for cs in sets]


def independent_R(phis) -> float:
    """max over contexts x and their candidates of ||phi - mean_x(phi)||, in plain numpy."""
    return max(float(np.sqrt(((p - p.sum(axis=0) / len(p)) ** 2).sum(axis=1)).max())
               for p in phis)


@dataclasses.dataclass
class Stream:
    """Per round t = 1..T of one stream: what the proof is about."""

    regret: np.ndarray
    """s*(y*_t) - s*(y_t) on the round's context."""
    gain: np.ndarray
    """s*(ybar_t) - s*(y_t) (0 without feedback: ybar = y)."""
    xi: np.ndarray
    """max(0, alpha regret_t - gain_t), from the true scores."""
    dot: np.ndarray
    """w* . w_{t+1}, TPP's weights after the round."""
    sq: np.ndarray
    """||w_{t+1}||^2."""
    step: np.ndarray
    """w_t . (phi(y_t) - phi(ybar_t)), >= 0 when y_t maximised w_t."""

    @property
    def avg_regret(self) -> np.ndarray:
        return np.cumsum(self.regret) / np.arange(1, self.regret.size + 1)


def play_stream(pool, pref: LinearUser, *, alpha: float, sigma: float = 0.0, slack: float = 0.0,
                seed: int = 0, learn: bool = True) -> Stream:
    """ROUNDS rounds of TPP with an alpha-informative simulated user on a context stream.
    ``learn=False`` never updates (the candidate order every round): a ranker that learns
    nothing, for contrast."""
    rng = np.random.default_rng(seed)
    user = SimulatedUser(pref, "alpha", alpha=alpha, noise=NoiseModel(sigma=sigma),
                         slack=slack, seed=seed + 1)
    tpp = TPP()
    w_star = np.asarray(pref.w_)
    rows = []
    for _ in range(ROUNDS):
        cs = pool[int(rng.integers(len(pool)))]
        idx = np.sort(rng.choice(cs.n, size=K, replace=False))
        ctx = CandidateSet(task=cs.task, trajectory_ids=tuple(cs.trajectory_ids[i] for i in idx),
                           phi=cs.phi[idx])
        w_t = tpp.weights
        ranking = tpp.rank(ctx)
        y = int(ranking[0])
        s = ctx.phi @ w_star
        ev = user.feedback(ctx, ranking)
        assert ev.shown_index == y
        fb = np.asarray(ev.feedback_phi) if ev.has_feedback else ctx.phi[y]
        if ev.has_feedback:
            assert any(np.array_equal(fb, row) for row in ctx.phi)  # inside the candidate set
            if learn:
                tpp.update(ctx, y, fb)
        regret = float(s.max() - s[y])
        gain = float(w_star @ fb - s[y])
        xi = max(0.0, alpha * regret - gain)
        assert ev.xi == pytest.approx(xi, abs=1e-9)  # the user's record agrees with s*
        w = tpp.weights
        rows.append((regret, gain, xi, float(w_star @ w), float(w @ w),
                     float(w_t @ (ctx.phi[y] - fb))))
    return Stream(*(np.array(c) for c in zip(*rows, strict=True)))


def _bound(R: float, norm_w: float, alpha: float, xi: np.ndarray) -> np.ndarray:
    T = np.arange(1, xi.size + 1)
    return np.cumsum(xi) / (alpha * T) + 2.0 * R * norm_w / (alpha * np.sqrt(T))


def test_the_bound_module_computes_R_and_the_bound_as_here(pool):
    """labeling.bound's R (with its centring) and bound are the values derived here."""
    R = independent_R([cs.phi for cs in pool])
    assert max(measured_R(cs.phi, cs.phi.mean(axis=0)) for cs in pool) == pytest.approx(R)
    # the centring matters: without it R is about 1.5x larger on these features
    assert max(measured_R(cs.phi) for cs in pool) > 1.3 * R
    xi = np.random.default_rng(0).exponential(0.1, 50)
    np.testing.assert_allclose(regret_bound(None, R, 0.7, 0.3, xi), _bound(R, 0.7, 0.3, xi),
                               rtol=1e-12)


@pytest.mark.parametrize(("alpha", "sigma", "slack"), [(1.0, 0.0, 0.0), (0.25, 0.0, 0.0),
                                                       (0.5, 0.1, 0.1)])
def test_the_proof_holds_round_by_round_on_tpps_weights(pool, alpha, sigma, slack):
    """Each inequality of the proof at every T, on TPP's own w_{T+1}, for a random unit w*
    (noiseless and alpha 1 or 0.25; noisy with slack, so that sum xi > 0)."""
    R = independent_R([cs.phi for cs in pool])
    pref = LinearUser(seed=3)
    st = play_stream(pool, pref, alpha=alpha, sigma=sigma, slack=slack, seed=17)
    T = np.arange(1, ROUNDS + 1)
    scale = 1e-9 * (1.0 + np.abs(st.dot) + np.cumsum(np.abs(st.gain)))
    # w* . w_{T+1} is the sum of the user's gains (the update adds phi(ybar) - phi(y)) ...
    np.testing.assert_allclose(st.dot, np.cumsum(st.gain), rtol=0, atol=scale.max())
    # ... which alpha-informative feedback bounds below
    assert np.all(st.dot >= alpha * T * st.avg_regret - np.cumsum(st.xi) - scale)
    # y_t maximised w_t over the round's candidates, and ybar_t is one of them
    assert np.all(st.step >= -1e-9 * (1.0 + np.abs(st.sq).max()))
    assert np.all(st.sq <= 4.0 * R**2 * T * (1 + 1e-12))
    bound = _bound(R, pref.norm_w_, alpha, st.xi)
    assert np.all(st.avg_regret <= bound + 1e-12)
    assert st.regret[:20].sum() > 0  # there was something to learn
    if slack > 0:
        assert st.xi.sum() > 0  # the slack term is exercised


def _leading_direction(pool) -> np.ndarray:
    """The unit direction along which the pool's centred features vary most (sign fixed)."""
    X = np.vstack([cs.phi - cs.phi.mean(axis=0) for cs in pool])
    v = np.linalg.svd(X, full_matrices=False)[2][0]
    return v * np.sign(v[np.argmax(np.abs(v))])


def test_on_a_context_stream_the_bound_is_within_a_small_factor_of_the_regret(pool):
    """A setting where the bound has something to say. A random unit w* in 219 dimensions puts
    most of its weight where the candidates barely differ, so its regret sits far below
    2 R ||w*|| / sqrt(T) (measured REG_T / bound about 0.03 on this stream). Here w* is the
    direction along which the pool's features vary most, alpha is 1, and each round is a new
    context (task drawn from six, 10 of its 40 candidates), so TPP cannot memorise one set.

    Measured (seed 17): REG_T / bound is 0.09 at T = 1, 0.08 at T = 50 and 0.06 at T = 300
    (at most 0.10): TPP stays within about 10-16x of its bound, while a ranker that learns
    nothing (TPP never updated) crosses the bound at T = 87 and ends 1.9x above it. So the
    bound separates learning from not learning here, and a learner that learns the wrong way
    (TPP's update sign flipped) breaks it. (The random w* of the test above: 0.02-0.03.)"""
    R = independent_R([cs.phi for cs in pool])
    pref = LinearUser(w=_leading_direction(pool))
    st = play_stream(pool, pref, alpha=1.0, seed=17)
    bound = _bound(R, pref.norm_w_, 1.0, st.xi)
    ratio = st.avg_regret / bound
    assert np.all(ratio <= 1.0), f"above the bound at T = {np.argmax(ratio > 1) + 1}"
    assert ratio.max() >= 0.06 and ratio[49] >= 0.04 and ratio[-1] >= 0.03, ratio[[0, 49, -1]]
    still = play_stream(pool, pref, alpha=1.0, seed=17, learn=False)
    still_ratio = still.avg_regret / _bound(R, pref.norm_w_, 1.0, still.xi)
    assert still_ratio[-1] > 1.3, still_ratio[[0, 49, -1]]


# ------------------------------------------------------------------------------------------
# 2. The reduced regret-bound preset

REDUCED = dict(algorithms=("tpp",), alphas=(0.25, 1.0), noises=(0.0, 0.2), rounds=120, seeds=3,
               seed=11, context="task", subsample=0, min_pool=0)
"""The regret-bound preset, reduced, one task per cell (the tests below check per-task
invariants; the preset's own context stream is tested in test_stream.py)."""


@pytest.fixture(scope="module")
def bound_run(tiny_dataset, tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "bound"
    run_in_process(load_config("regret-bound", overrides=REDUCED), tiny_dataset, run)
    return run


def _features_from_disk(dataset_dir: Path, task_ids) -> dict[str, np.ndarray]:
    """task id -> (n, 219) phi in candidate order, read from the features part files with plain
    pyarrow and scaled as the study scales them (std over every candidate it loads, <= 1e-6
    left at 1)."""
    table = pads.dataset(Path(dataset_dir) / "features", format="parquet").to_table()
    raw = {}
    for tid in task_ids:
        sub = table.filter(pc.equal(table["task_id"], tid))
        raw[tid] = np.hstack([np.array(sub["phi_o"].to_pylist()),
                              np.array(sub["phi_e"].to_pylist())])
        assert raw[tid].shape == (10, PHI_DIM)
    std = np.vstack(list(raw.values())).std(axis=0)
    scale = np.where(std > 1e-6, std, 1.0)
    return {tid: phi / scale for tid, phi in raw.items()}


def _w_star(seed: int) -> np.ndarray:
    """The study's linear user of a cell seed: a standard normal vector from the seed derived
    for it, scaled to unit norm (the seeding contract of coactive.reports.study)."""
    v = np.random.default_rng(derive_seed(seed, "linear-user")).standard_normal(PHI_DIM)
    return v / np.sqrt(v @ v)


def test_tpp_regret_below_the_bound_at_every_T(bound_run, tiny_dataset):
    """A theorem for any feedback sequence given the achieved slacks: a violation is a bug.
    R and ||w*|| come from the dataset's features file and the seeds, and the run's own R,
    norm_w and bound columns must equal them."""
    df = read_rounds(bound_run)
    assert len(df) == 2 * 2 * 3 * 3 * 120
    assert df["bound"].notna().all() and df["xi"].notna().all()
    phi = _features_from_disk(tiny_dataset, BASE)
    R = {tid: independent_R([p]) for tid, p in phi.items()}
    cells = read_cells(bound_run).set_index(["alpha", "noise", "task_id", "seed"])
    for key, g in df.groupby(["alpha", "noise", "task_id", "seed"]):
        alpha, _, tid, seed = key
        c = cells.loc[key]
        assert c["R"] == pytest.approx(R[tid], rel=1e-9), (key, c["R"], R[tid])
        assert c["norm_w"] == pytest.approx(1.0, rel=1e-12)
        g = g.sort_values("round")
        # the first round shows candidate 0 (zero weights: planner order): its regret under
        # the w* derived here is the study's
        s = phi[tid] @ _w_star(seed)
        assert g["regret"].iloc[0] == pytest.approx(s.max() - s[0], rel=1e-9, abs=1e-12)
        expect = _bound(R[tid], 1.0, alpha, g["xi"].to_numpy())
        np.testing.assert_allclose(g["bound"], expect, rtol=1e-9)
        assert (g["avg_regret"].to_numpy() <= expect + 1e-12).all(), key


def test_noiseless_alpha_one_slope_at_least_as_steep_as_the_bounds(bound_run):
    """The report's claim, as it states it: the log-log slope of REG_T is <= -0.5."""
    df = read_rounds(bound_run)
    sub = df[(df["alpha"] == 1.0) & (df["noise"] == 0.0)]
    curve = sub.groupby("round")["avg_regret"].mean()
    assert loglog_slope(curve.index.to_numpy(), curve.to_numpy()) <= -0.5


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


# ------------------------------------------------------------------------------------------
# 3. TPP above Geometric

def _planner_dataset(out: Path, tasks, per_task: int, seed: int) -> Path:
    """What ``coactive generate --tasks ... --per-task N --seed S`` writes (trajectories and
    features of the planner's candidates), built in this process, without Ray."""
    import coactive.simulation.planner  # noqa: F401 (a broken planner fails here, never skips)
    from coactive.datasets.build import build_task

    ds = Dataset.create(out, {"seed": seed, "per_task": per_task})
    for tid in tasks:
        res = build_task(tid, per_task, seed)
        ds.write_table("trajectories", tid, res["trajectories"])
        ds.write_table("features", tid, res["features"])
    return out


def _tpp_minus_geometric(dataset: Path, run: Path, seeds: int, seed: int = 0):
    """Per user seed: TPP's mean nDCG@1 over the table1 preset's 20 rounds minus Geometric's."""
    cfg = load_config("table1", overrides=dict(algorithms=("tpp", "geometric"), seeds=seeds,
                                               seed=seed))
    run_in_process(cfg, dataset, run)
    per_seed = read_rounds(run).groupby(["algorithm", "seed"])["ndcg1"].mean().unstack(
        "algorithm")
    return (per_seed["tpp"] - per_seed["geometric"]).to_numpy()


@pytest.mark.sim
def test_tpp_beats_geometric_across_planner_datasets(tmp_path):
    """Claim: over datasets drawn from the planner (three tasks, one per activity type, 10
    candidates each; one dataset seed per replicate, the user's seed with it), TPP's mean
    nDCG@1 over the 20 rounds is above Geometric's by more than the 95% confidence half-width
    of the per-dataset difference. Measured: differences 0.51, 0.05, 0.14, 0.26, 0.43, 0.17,
    0.57, 0.11 for dataset seeds 0-7 (mean 0.28 +- 0.16); about 15 s."""
    from coactive.reports.report import mean_ci

    diffs = []
    for seed in range(8):
        ds = _planner_dataset(tmp_path / f"ds{seed}", BASE, 10, seed)
        diffs.extend(_tpp_minus_geometric(ds, tmp_path / f"run{seed}", seeds=1, seed=seed))
    diff, half = mean_ci(np.array(diffs))
    assert diff > 0 and diff > half, f"TPP - Geometric nDCG@1 = {diff:.3f} +- {half:.3f}: {diffs}"


@pytest.mark.slow
@pytest.mark.sim
def test_tpp_beats_geometric_on_the_default_dataset(tmp_path):
    """On one fixed dataset, the default (`coactive generate` on the planner, seed 0), with the
    simulated expert and re-rank feedback; replicates vary the user's noise only, so the
    interval is over user noise, not over datasets (the test above varies datasets). CI runs
    it reduced (three tasks, one per activity type, 20 candidates, 3 seeds);
    COACTIVE_FULL_SCALE=1 runs the default itself (16 tasks x 80, 10 seeds).
    Claim: TPP's mean nDCG@1 over the 20 rounds is above Geometric's, by more than the
    95% confidence half-width of the per-seed difference."""
    import coactive.simulation.planner  # noqa: F401 (a broken planner fails here, never skips)
    from coactive.datasets.build import generate
    from coactive.reports.report import mean_ci

    full = os.environ.get("COACTIVE_FULL_SCALE") == "1"
    ds = tmp_path / "ds"
    rep = generate(ds, tasks=None if full else ",".join(BASE),
                   per_task=80 if full else 20, seed=0, workers=2, progress=False)
    assert not rep.failed, rep.failed
    diffs = _tpp_minus_geometric(ds, tmp_path / "run", seeds=10 if full else 3)
    diff, half = mean_ci(diffs)
    assert diff > 0, f"TPP - Geometric nDCG@1 = {diff:.3f} +- {half:.3f}"
    assert diff > half, f"not resolved: {diff:.3f} +- {half:.3f}"
    assert math.isfinite(half)
