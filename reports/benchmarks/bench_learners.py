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
- MMP-online's solvers on one problem: 400 past feedbacks (81 candidates each, so 82 labels
  with ybar, 219 features, C = 1), solved from scratch without a pass cap until the duality gap
  is at most 1e-4 of the primal, by today's BCFW (the reference) and by the working-set solver
  (``solver="working-set"``), on identical data in this process (target: the working set at
  least 5x faster, both gaps within the tolerance and the two primals within it of each other;
  printed: both primals, gaps and passes). The working-set solver's first use in a process
  (loading its compiled loop from numba's cache, or compiling it) is timed apart and printed.
- MMP-online, reference: time of one round (an update, which retrains on all past feedback)
  after 10, 20, 40 and 80 feedbacks, with ``tol=0`` so that every round runs all ``max_passes``
  passes (the worst case; with the default tolerance rounds often stop after a pass or two,
  which makes the figure jump about). Printed per checkpoint: the ratio to the 10-feedback
  round, and that ratio divided by the growth in feedbacks (1 for linear growth, k/10 for
  quadratic; target: at most 1.5, leaving room for cache effects and a shared machine), with
  the ratio per doubling.
- MMP-online, a study cell's rounds: cost per round (mean of the 10 rounds before each of 50,
  100 and 200 feedbacks, warm-started as in a study) and the mean relative duality gap over
  the rounds, for today's default (BCFW, 10 passes, tol 1e-3), the working set with the same
  cap, and the working set without a cap (every round to 1e-3 of the primal). For the record.

Inputs are synthetic (Gaussian phi, a hidden linear user), so the figures measure the learners.

Routes measured for MMP-online's solver (issue 13), on the 400-feedback problem at C = 1 to a
gap of 1e-4, CPU seconds of one process on this 2-core machine while others ran (so only
ratios mean much); today's BCFW took 23-26 s (1783 passes):
- compiling today's loop as it is (numba): 16 s (1.5x); a full pass reads all 57 MB of psi,
  so it is bound by memory, and BCFW needs ~1500 of them.
- gap sampling on the full problem (Osokin et al. 2016: blocks drawn in proportion to their
  last gaps, every tenth pass cyclic): 708k block visits against 587k cyclic, no fewer; its
  9 s against 16 s came from revisiting cached blocks.
- working sets (shipped): each block's support plus its most violated label, compiled; 13-18
  full passes and 2000-2900 working-set passes, 0.4-0.5 s (about 50x). Variants, all slower:
  keeping labels that lost their mass (0.99 s against 0.45), adding each block's 3 most
  violated (1.1 s), 2 or 5 pairwise steps per block visit with the block's scores kept up to
  date (20% fewer passes, 0.47 and 1.3 s), visiting only the blocks whose gap is above the
  mean or drawing them by gap (1.2-2.3 s: many more full passes), random or alternating
  orders (no gain).
- the working-set loop in numpy: 7 ms a working-set pass against 0.12 ms compiled.
- every block's pairwise step at once with one exact line search (vectorised, numpy): after
  300 iterations (1.6 s) the gap is still 64% of the primal (it is plain batch Frank-Wolfe).
- conjugate gradients on the support's face between working-set passes (GPCG-like, numpy):
  warm rounds 1.3-2.8x faster, cold solves slower; not shipped.
At C = 0.1 the working set took 0.14 s against 8.3 s, at C = 10 about 4 s against 640 s.
Warm-started rounds (a study cell) are another matter: one new block disturbs the whole dual,
and a 400-round cell to a 1e-3 gap every round costs about what today's capped 10 passes cost
(25 s against 21 s), though those leave a mean relative gap of 8% (see the cell lines).
"""

from __future__ import annotations

import copy
import time

import numpy as np

from coactive.reports.bench import BenchResult, timeit

N_RANK = 1000
N_TASKS, N_PER_TASK = 16, 81  # 1296 candidates: the paper's 1300 labelled trajectories
MMP_ROUNDS = (10, 20, 40, 80)
MMP_SOLVE_FEEDBACKS, MMP_SOLVE_TOL = 400, 1e-4
MMP_CELL_ROUNDS = (50, 100, 200)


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
            f"MMP-online round with {base} past feedbacks, BCFW",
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
                f"MMP-online round with {t} past feedbacks, BCFW",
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


def _mmp_stream(rng: np.random.Generator, n: int):
    """n rounds of re-rank feedback on fresh sets of 81: the best by a hidden linear user's noisy
    scores (noise, so that the problem is not separable and slacks stay active)."""
    sets = _sets(rng, n, N_PER_TASK)
    w_star = rng.normal(size=sets[0].phi.shape[1])
    return [
        (cs, cs.phi[int(np.argmax(cs.phi @ w_star + rng.normal(scale=3.0, size=cs.n)))])
        for cs in sets
    ]


def _bench_mmp_solve(rng: np.random.Generator) -> list[BenchResult]:
    from coactive.learners import MMPOnline

    stream = _mmp_stream(rng, MMP_SOLVE_FEEDBACKS)
    t0 = time.perf_counter()
    first = MMPOnline(solver="working-set").update(stream[0][0], 0, stream[0][1])
    t_first = time.perf_counter() - t0
    del first

    def unsolved(solver: str) -> MMPOnline:
        """Every example but the last added, none solved: the last update solves from scratch."""
        m = MMPOnline(C=1.0, max_passes=None, tol=MMP_SOLVE_TOL, solver=solver)
        for cs, fb in stream[:-1]:
            m._add_example(cs, 0, fb)
        return m

    def solve(m: MMPOnline) -> tuple[MMPOnline, float]:
        cs, fb = stream[-1]
        t0 = time.perf_counter()
        m.update(cs, 0, fb)
        return m, time.perf_counter() - t0

    runs = [solve(unsolved("working-set")) for _ in range(3)]
    new, t_new = runs[0][0], float(np.median([t for _, t in runs]))
    ref, t_ref = solve(unsolved("bcfw"))
    speedup = t_ref / t_new
    tol_ref, tol_new = MMP_SOLVE_TOL * ref.primal_, MMP_SOLVE_TOL * new.primal_
    exact = ref.duality_gap_ <= tol_ref and new.duality_gap_ <= tol_new
    agree = abs(new.primal_ - ref.primal_) <= max(tol_ref, tol_new)
    labels = new.blocks_.n_rows
    return [
        BenchResult(
            f"MMP-online solve to gap <= {MMP_SOLVE_TOL:g} of the primal, {MMP_SOLVE_FEEDBACKS} "
            f"feedbacks ({labels} labels x {new.w_.size}), working set",
            t_new,
            "s",
            "today's BCFW, no pass cap",
            t_ref,
            speedup,
            "speedup >= 5, both gaps <= tol, primals within tol",
            speedup >= 5.0 and exact and agree,
            note=f"primal {new.primal_:.6f} gap {new.duality_gap_:.3g} "
            f"({new.duality_gap_ / new.primal_:.2g}), {new.passes_} full + "
            f"{new.inner_passes_} working-set passes; reference primal {ref.primal_:.6f} "
            f"gap {ref.duality_gap_:.3g} ({ref.duality_gap_ / ref.primal_:.2g}), "
            f"{ref.passes_} passes; |difference| {abs(new.primal_ - ref.primal_):.3g}",
        ),
        BenchResult(
            "MMP-online working set, first use in a process",
            t_first,
            "s",
            note="loads the compiled loop from numba's cache (compiles it when there is none)",
        ),
    ]


def _bench_mmp_cell(rng: np.random.Generator) -> list[BenchResult]:
    from coactive.learners import MMPOnline

    stream = _mmp_stream(rng, max(MMP_CELL_ROUNDS))
    variants = {
        "BCFW, 10 passes (default)": {},
        "working set, 10 passes": {"solver": "working-set"},
        "working set, no cap": {"solver": "working-set", "max_passes": None},
    }
    out, base = [], None
    for label, params in variants.items():
        m = MMPOnline(C=1.0, tol=1e-3, **params)
        times, gaps = [], []
        for cs, fb in stream:
            t0 = time.perf_counter()
            m.update(cs, int(m.rank(cs)[0]), fb)
            times.append(time.perf_counter() - t0)
            gaps.append(m.duality_gap_ / m.primal_)
        per = {k: float(np.mean(times[k - 10 : k])) for k in MMP_CELL_ROUNDS}
        last = max(MMP_CELL_ROUNDS)
        base = per if base is None else base
        out.append(
            BenchResult(
                f"MMP-online round with {last} past feedbacks, {label}",
                per[last] * 1e3,
                "ms",
                "default" if per is not base else "",
                None if per is base else base[last] * 1e3,
                None if per is base else per[last] / base[last],
                note="per round at "
                + ", ".join(f"{k}: {per[k] * 1e3:.1f} ms" for k in MMP_CELL_ROUNDS)
                + f"; {len(stream)} rounds {sum(times):.2f} s; mean relative gap "
                f"{np.mean(gaps):.2g}, last {gaps[-1]:.2g}",
            )
        )
    return out


def run() -> list[BenchResult]:
    from threadpoolctl import threadpool_limits

    rng = np.random.default_rng(20131205)
    # One core, as the rest of ``make bench`` measures (and as the study runs per Ray worker).
    with threadpool_limits(limits=1, user_api="blas"):
        return [
            *_bench_tpp(rng),
            *_bench_oracle(rng),
            *_bench_mmp_solve(rng),
            *_bench_mmp(rng),
            *_bench_mmp_cell(rng),
        ]


__all__ = ["run"]
