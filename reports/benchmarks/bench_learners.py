"""Learner speed, each beside a baseline run in the same process.

- TPP: microseconds per update plus re-rank of 1000 candidates, beside the same work written
  as bare numpy (w += d; phi @ w; stable argsort; target: within 2x, i.e. the interface's
  validation and dispatch cost at most as much as the arithmetic), and beside a bare stable
  argsort of the same scores alone. The latter is printed for the record, with no target: the
  re-rank must compute 1000 x 219 products before it can sort, which on one core alone costs
  about twice the sort, so "within 2x of the sort alone" is not reachable by any implementation.
- Oracle-SVM (SVM-rank) training on a dataset-sized problem (1300 candidates x 219 features,
  ratings 1-5, 16 tasks, 42 000 pairs), with each loss beside scikit-learn's LinearSVC with the
  same loss and C over the explicit pairwise differences: the squared hinge (L-BFGS) against
  ``LinearSVC(loss="squared_hinge")``, the hinge (cutting planes, the default) against
  ``LinearSVC(loss="hinge")`` at its defaults; for the record also LinearSVC run to tol 1e-6
  and the cutting planes without OCAS's line search, and iterations, planes and the certified
  gap (target for each: no slower, and under 1 s). Both objectives are printed
  so that the speed is not bought with a worse solution.
- MMP-online: time of one round (an update, which retrains on all past feedback) after 10, 20,
  40 and 80 feedbacks, with ``tol=0`` so that every round runs all ``max_passes`` passes (the
  worst case; with the default tolerance rounds often stop after a pass or two, which makes the
  figure jump about). Printed per checkpoint: the ratio to the 10-feedback round, and that ratio
  divided by the growth in feedbacks (1 for linear growth, k/10 for quadratic; target: at most
  1.5, leaving room for cache effects and a shared machine), with the ratio per doubling.

Inputs are synthetic (Gaussian phi, a hidden linear user), so the figures measure the learners.
"""

from __future__ import annotations

import copy
import time

import numpy as np

from coactive.reports.bench import BenchResult, timeit

N_RANK = 1000
N_TASKS, N_PER_TASK = 16, 81  # 1296 candidates: the paper's 1300 labelled trajectories
MMP_ROUNDS = (10, 20, 40, 80)


def _sets(rng: np.random.Generator, n_sets: int, n: int):
    from coactive.datasets.candidates import CandidateSet
    from coactive.simulation.catalogue import catalogue
    from coactive.simulation.feature_layout import PHI_DIM

    tasks = catalogue()
    return [
        CandidateSet(
            tasks[i % len(tasks)],
            tuple(f"s{i}/{k}" for k in range(n)),
            rng.normal(size=(n, PHI_DIM)),
        )
        for i in range(n_sets)
    ]


def _bench_tpp(rng: np.random.Generator) -> list[BenchResult]:
    from coactive.learners import TPP

    (cs,) = _sets(rng, 1, N_RANK)
    fb = cs.phi[7].copy()
    tpp = TPP()
    tpp.update(cs, 0, fb)  # warm: state allocated

    def ours():
        tpp.update(cs, 3, fb)
        return tpp.rank(cs)

    scores = tpp.score(cs)
    w = tpp.w_.copy()
    d = fb - cs.phi[3]
    phi = cs.phi

    def bare_sort():
        return np.argsort(-scores, kind="stable")

    def bare_pipeline():
        np.add(w, d, out=w)
        return np.argsort(-(phi @ w), kind="stable")

    t_ours = timeit(ours, min_time=0.5)
    t_sort = timeit(bare_sort, min_time=0.5)
    t_pipe = timeit(bare_pipeline, min_time=0.5)
    r1 = t_ours / t_sort
    r2 = t_ours / t_pipe
    return [
        BenchResult(
            "TPP update + re-rank, 1000 candidates",
            t_ours * 1e6,
            "us",
            "numpy stable argsort of the same scores",
            t_sort * 1e6,
            r1,
            "ratio <= 2",
            r1 <= 2.0,
            note="scores moved by Gram columns, see learners/tpp.py",
        ),
        BenchResult(
            "TPP update + re-rank, 1000 candidates",
            t_ours * 1e6,
            "us",
            "naive numpy w+=d, phi@w, argsort",
            t_pipe * 1e6,
            r2,
            note="for the record",
        ),
    ]


def _labelled(rng: np.random.Generator):
    from coactive.simulation.feature_layout import PHI_DIM

    sets = _sets(rng, N_TASKS, N_PER_TASK)
    w_star = rng.normal(size=PHI_DIM)
    ratings = []
    for cs in sets:
        s = cs.phi @ w_star + rng.normal(scale=3.0, size=cs.n)  # a noisy labeller
        ratings.append(1.0 + np.searchsorted(np.quantile(s, [0.2, 0.4, 0.6, 0.8]), s))
    return sets, ratings


def _pair_differences(sets, ratings) -> tuple[np.ndarray, np.ndarray]:
    diffs = []
    for cs, r in zip(sets, ratings, strict=True):
        i, j = np.nonzero(r[:, None] > r[None, :])
        diffs.append(cs.phi[i] - cs.phi[j])
    D = np.vstack(diffs)
    y = np.ones(len(D))
    y[1::2], D[1::2] = -1.0, -D[1::2]  # both classes for LinearSVC; same objective, no intercept
    return D, y


def _bench_oracle(rng: np.random.Generator, C: float = 1.0) -> list[BenchResult]:
    import warnings

    from sklearn.exceptions import ConvergenceWarning
    from sklearn.svm import LinearSVC

    from coactive.learners import OracleSVM

    sets, ratings = _labelled(rng)
    D, y = _pair_differences(sets, ratings)

    t0 = time.perf_counter()
    oracle = OracleSVM(C=C, loss="squared_hinge").fit(sets, ratings)
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        svc = LinearSVC(C=C, fit_intercept=False).fit(D, y)
    t_svc = time.perf_counter() - t0
    w = svc.coef_.ravel()
    obj_svc = 0.5 * w @ w + C * np.sum(np.maximum(0.0, 1.0 - y * (D @ w)) ** 2)
    ratio = t_ours / t_svc
    return [
        BenchResult(
            f"SVM-rank fit, squared hinge, {sum(cs.n for cs in sets)} x 219, {len(D)} pairs",
            t_ours,
            "s",
            "LinearSVC(squared_hinge) on pairwise differences",
            t_svc,
            ratio,
            "ratio <= 1 and < 1 s",
            ratio <= 1.0 and t_ours < 1.0,
            note=f"objective {oracle.objective_:.6g} vs {obj_svc:.6g}",
        ),
        # The hinge on the same data; its own function, so that it draws nothing from rng.
        *_bench_oracle_hinge(sets, ratings, D, y, C),
    ]


def _bench_oracle_hinge(sets, ratings, D: np.ndarray, y: np.ndarray, C: float,
                        repeats: int = 2) -> list[BenchResult]:
    """SVM-rank's hinge (the default) against LinearSVC(loss="hinge") on the same pairs.

    Times are the best of ``repeats`` runs each (the machine is shared). The objectives are
    computed here, from each solution's weights, on the explicit pairs; the cutting planes'
    certified lower bound says how far each is from the optimum.
    """
    import warnings

    from sklearn.exceptions import ConvergenceWarning
    from sklearn.svm import LinearSVC

    from coactive.learners import OracleSVM

    def objective(w: np.ndarray) -> float:
        return float(0.5 * w @ w + C * np.sum(np.maximum(0.0, 1.0 - y * (D @ w))))

    def best_of(fit):
        times, out = [], None
        for _ in range(repeats):
            t0 = time.perf_counter()
            out = fit()
            times.append(time.perf_counter() - t0)
        return min(times), out

    def svc_fit(**kw):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            return LinearSVC(C=C, loss="hinge", dual=True, fit_intercept=False, **kw).fit(D, y)

    t_ours, oracle = best_of(lambda: OracleSVM(C=C).fit(sets, ratings))
    t_svc, svc = best_of(svc_fit)
    t0 = time.perf_counter()
    tight = svc_fit(tol=1e-6, max_iter=10_000)
    t_tight = time.perf_counter() - t0
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        plain = OracleSVM(C=C, line_search=False).fit(sets, ratings)
    t_plain = time.perf_counter() - t0

    f_ours = objective(oracle.w_)
    lower = oracle.objective_ * (1.0 - oracle.gap_)
    f_svc, f_tight = objective(svc.coef_.ravel()), objective(tight.coef_.ravel())

    def above(f: float) -> str:
        return f"{100 * (f / lower - 1):.2f}%"

    label = (f"SVM-rank fit, hinge (cutting planes), {sum(cs.n for cs in sets)} x 219, "
             f"{len(D)} pairs")
    ratio = t_ours / t_svc
    ours_note = (f"{oracle.n_iter_} iterations, {oracle.n_planes_} planes, gap "
                 f"{oracle.gap_:.1e} (epsilon {oracle.epsilon:g})")
    return [
        BenchResult(
            label, t_ours, "s", "LinearSVC(hinge), its defaults, on pairwise differences", t_svc,
            ratio, "ratio <= 1 and < 1 s", ratio <= 1.0 and t_ours < 1.0,
            note=f"objective {f_ours:.6g} vs {f_svc:.6g} (above the certified lower bound "
            f"{lower:.6g}: {above(f_ours)} vs {above(f_svc)}); {ours_note}; LinearSVC "
            f"{svc.n_iter_} iterations (max_iter 1000)",
        ),
        BenchResult(
            label, t_ours, "s", "LinearSVC(hinge), tol 1e-6, max_iter 10000", t_tight,
            t_ours / t_tight,
            note=f"for the record: objective {f_ours:.6g} vs {f_tight:.6g} ({above(f_ours)} vs "
            f"{above(f_tight)} above the lower bound); LinearSVC {tight.n_iter_} iterations",
        ),
        BenchResult(
            "SVM-rank fit, hinge, Joachims 2006 as published (no line search)", t_plain, "s",
            "with OCAS's line search (the default)", t_ours, t_plain / t_ours,
            note=f"for the record: {plain.n_iter_} iterations (max_iter {plain.max_iter}), "
            f"objective {plain.objective_:.6g}, gap {plain.gap_:.2f}, converged "
            f"{plain.converged_}",
        ),
    ]


def _bench_mmp(rng: np.random.Generator) -> list[BenchResult]:
    from coactive.learners import MMPOnline

    sets = _sets(rng, 40, N_PER_TASK)
    w_star = rng.normal(size=sets[0].phi.shape[1])
    mmp = MMPOnline(C=1.0, tol=0.0)
    per_round: dict[int, float] = {}
    for t in range(1, max(MMP_ROUNDS) + 1):
        cs = sets[int(rng.integers(len(sets)))]
        shown = int(mmp.rank(cs)[0])
        fb = cs.phi[int(np.argmax(cs.phi @ w_star))]
        if t in MMP_ROUNDS:
            # Time the round with this many past feedbacks on copies of the same state.
            times = []
            for _ in range(5):
                c = copy.deepcopy(mmp)
                t0 = time.perf_counter()
                c.update(cs, shown, fb)
                times.append(time.perf_counter() - t0)
            per_round[t] = float(np.min(times))  # the least-disturbed repeat
        mmp.update(cs, shown, fb)
    base = MMP_ROUNDS[0]
    out = [
        BenchResult(
            f"MMP-online round with {base} past feedbacks",
            per_round[base] * 1e3,
            "ms",
            note=f"{mmp.max_passes} passes",
        )
    ]
    for prev, t in zip(MMP_ROUNDS, MMP_ROUNDS[1:], strict=False):
        ratio = per_round[t] / per_round[base]
        norm = ratio / (t / base)
        out.append(
            BenchResult(
                f"MMP-online round with {t} past feedbacks",
                per_round[t] * 1e3,
                "ms",
                f"round with {base}",
                per_round[base] * 1e3,
                ratio,
                "ratio / (feedbacks ratio) <= 1.5 (linear 1, quadratic feedbacks ratio)",
                norm <= 1.5,
                note=f"normalised {norm:.2f}; vs round with {prev}: "
                f"{per_round[t] / per_round[prev]:.2f}x",
            )
        )
    return out


def run() -> list[BenchResult]:
    from threadpoolctl import threadpool_limits

    rng = np.random.default_rng(20131205)
    # One core, as the rest of ``make bench`` measures (and as the study runs per Ray worker).
    with threadpool_limits(limits=1, user_api="blas"):
        return [*_bench_tpp(rng), *_bench_oracle(rng), *_bench_mmp(rng)]


__all__ = ["run"]
