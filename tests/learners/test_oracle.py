"""Oracle-SVM: the pairwise losses by sorting against brute force, the working-set QP against
its optimality conditions, and both losses against scikit-learn's LinearSVC on the explicit
pair differences (same C: LinearSVC's per-sample C is our per-pair C)."""

import warnings

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.stats import kendalltau
from sklearn.exceptions import ConvergenceWarning
from sklearn.svm import LinearSVC

from coactive.errors import ConfigError, NotFittedError
from coactive.learners import OracleSVM, check_learner
from coactive.learners.oracle import _PairwiseHinge, _PairwiseSquaredHinge, _simplex_qp
from coactive.simulation.feature_layout import PHI_DIM

from .conftest import likert, random_sets


def test_sorted_loss_equals_brute_force_over_pairs(rng):
    n = 70
    groups = rng.integers(0, 3, n)
    ratings = rng.integers(1, 6, n).astype(float)
    s = rng.normal(scale=0.7, size=n)
    loss, grad = _PairwiseSquaredHinge(groups, ratings)(s)
    bl, bg, pairs = 0.0, np.zeros(n), 0
    for i in range(n):
        for j in range(n):
            if groups[i] == groups[j] and ratings[i] > ratings[j]:
                pairs += 1
                m = 1 - (s[i] - s[j])
                if m > 0:
                    bl += m * m
                    bg[i] -= 2 * m
                    bg[j] += 2 * m
    assert loss == pytest.approx(bl, rel=1e-12)
    np.testing.assert_allclose(grad, bg, atol=1e-10)
    assert _PairwiseSquaredHinge(groups, ratings).n_pairs == pairs


@pytest.mark.parametrize("grid", [2, 8, 1024, None])
def test_most_violated_constraint_equals_brute_force(rng, grid):
    """Count of active pairs and per-candidate (better - worse) counts. Scores on a dyadic grid
    (exact in binary) put many pairs exactly on the margin, 1 - (s_i - s_j) = 0: not active."""
    for _ in range(30):
        n = int(rng.integers(2, 90))
        groups = rng.integers(0, 4, n)
        ratings = rng.integers(1, 6, n).astype(float)
        s = rng.normal(scale=1.2, size=n)
        if grid is not None:
            s = np.round(s * grid) / grid
        count, g = _PairwiseHinge(groups, ratings).most_violated(s)
        bc, bg, bl = 0, np.zeros(n), 0.0
        for i in range(n):
            for j in range(n):
                if groups[i] == groups[j] and ratings[i] > ratings[j]:
                    m = 1.0 - (s[i] - s[j])
                    if m > 0:
                        bc += 1
                        bg[i] += 1
                        bg[j] -= 1
                        bl += m
        assert count == bc
        np.testing.assert_array_equal(g, bg)
        assert _PairwiseHinge(groups, ratings).loss(s) == pytest.approx(bl, rel=1e-12, abs=1e-12)


def _qp_problem(rng, k, d, duplicates):
    A = rng.normal(size=(k, d))
    A[0] = 0.0  # the xi >= 0 plane
    if duplicates:
        A[2] = A[1]  # a repeated plane (singular reduced Hessian on that face)
        A[3] = 0.5 * (A[1] + A[4])  # an affinely dependent one
    b = rng.uniform(0.0, 1.0, size=k)
    b[0] = 0.0
    return A, b


@pytest.mark.parametrize("k,d,duplicates", [(6, 10, False), (12, 5, False), (15, 8, True),
                                            (40, 3, True)])
def test_working_set_qp_is_solved_exactly(rng, k, d, duplicates):
    """KKT conditions of min C/2 ||A^T lam||^2 - b.lam on the simplex, and no worse than SLSQP,
    including more planes than dimensions and repeated planes."""
    C = 3.0
    for _ in range(3):
        A, b = _qp_problem(rng, k, d, duplicates)
        lam0 = np.zeros(k)
        lam0[0] = 1.0
        lam = _simplex_qp(A, b, C, lam0)
        assert np.all(lam >= 0) and lam.sum() == pytest.approx(1.0, abs=1e-12)
        grad = C * A @ (A.T @ lam) - b
        mu = lam @ grad
        assert grad.min() >= mu - 1e-9  # no plane would improve by entering
        np.testing.assert_allclose(grad[lam > 0], mu, atol=1e-9)  # free planes balanced

        def f(x, A=A, b=b):
            return 0.5 * C * np.sum((A.T @ x) ** 2) - b @ x

        ref = minimize(f, np.full(k, 1.0 / k), method="SLSQP", bounds=[(0, None)] * k,
                       constraints=[{"type": "eq", "fun": lambda x: x.sum() - 1.0}],
                       options={"ftol": 1e-14, "maxiter": 2000})
        assert f(lam) <= ref.fun + 1e-9


def _labelled(rng, n_sets, n_candidates):
    w_star = rng.normal(size=PHI_DIM)
    sets = random_sets(rng, n_sets, n_candidates)
    return w_star, sets, [likert(cs.phi @ w_star) for cs in sets]


def _pair_differences(sets, ratings):
    diffs = []
    for cs, r in zip(sets, ratings, strict=True):
        i, j = np.nonzero(r[:, None] > r[None, :])
        diffs.append(cs.phi[i] - cs.phi[j])
    D = np.vstack(diffs)
    y = np.ones(len(D))
    y[1::2], D[1::2] = -1, -D[1::2]  # both classes, same objective (no intercept)
    return D, y


@pytest.mark.parametrize("loss", ["hinge", "squared_hinge"])
def test_recovers_a_known_linear_ranking(rng, loss):
    w_star, sets, ratings = _labelled(rng, 16, 80)
    oracle = OracleSVM(C=0.01, loss=loss).fit(sets, ratings)
    taus = []
    for cs in random_sets(rng, 5, 60):  # held-out sets
        taus.append(kendalltau(oracle.score(cs), cs.phi @ w_star).statistic)
    assert min(taus) > 0.9


@pytest.mark.parametrize("line_search", [True, False])
def test_hinge_same_optimum_as_linearsvc_on_pair_differences(rng, line_search):
    """SVM-rank's hinge against LinearSVC(loss="hinge") on the explicit pairs (same C).

    Both primal objectives are computed here from the weights, on the pairs. Ours certifies
    lower <= optimum <= objective_ with (objective_ - lower) <= epsilon objective_; the
    objective is 1-strongly convex, so ||w - w*||^2 <= 2 (F(w) - F*) for both solutions, which
    bounds their distance by sqrt(2 (F_ours - lower)) + sqrt(2 (F_svc - lower)).
    """
    C, eps = 0.05, 1e-9
    _, sets, ratings = _labelled(rng, 3, 25)
    oracle = OracleSVM(C=C, epsilon=eps, max_iter=5000, line_search=line_search).fit(sets,
                                                                                     ratings)
    D, y = _pair_differences(sets, ratings)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        svc = LinearSVC(C=C, loss="hinge", dual=True, fit_intercept=False, tol=1e-10,
                        max_iter=100_000).fit(D, y)

    def F(w):
        return 0.5 * w @ w + C * np.sum(np.maximum(0.0, 1.0 - y * (D @ w)))

    w = svc.coef_.ravel()
    assert oracle.n_pairs_ == len(D)
    assert oracle.converged_ and oracle.gap_ <= eps
    assert oracle.objective_ == pytest.approx(F(oracle.w_), rel=1e-12)
    lower = oracle.objective_ * (1.0 - oracle.gap_)
    assert F(w) >= lower - 1e-9 * lower  # LinearSVC cannot beat the certified lower bound
    assert oracle.objective_ == pytest.approx(F(w), rel=1e-7)
    bound = np.sqrt(2 * (oracle.objective_ - lower)) + np.sqrt(2 * max(F(w) - lower, 0.0))
    assert np.linalg.norm(oracle.w_ - w) <= bound + 1e-9
    assert np.linalg.norm(oracle.w_ - w) <= 1e-3 * np.linalg.norm(w)


def test_hinge_gap_on_a_larger_problem_is_certified(rng):
    """At the default epsilon the objective is within 0.1% of LinearSVC's well-converged one."""
    C = 1.0
    _, sets, ratings = _labelled(rng, 4, 40)
    oracle = OracleSVM(C=C).fit(sets, ratings)
    D, y = _pair_differences(sets, ratings)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        svc = LinearSVC(C=C, loss="hinge", fit_intercept=False, tol=1e-10,
                        max_iter=200_000).fit(D, y)
    w = svc.coef_.ravel()
    f_svc = 0.5 * w @ w + C * np.sum(np.maximum(0.0, 1.0 - y * (D @ w)))
    assert oracle.converged_ and oracle.gap_ <= 1e-3 and oracle.n_planes_ >= 1
    assert oracle.objective_ * (1 - oracle.gap_) <= f_svc * (1 + 1e-9)
    assert oracle.objective_ <= f_svc * (1 + 1e-3)


def test_squared_hinge_same_optimum_as_linearsvc_on_pair_differences(rng):
    C = 0.05
    _, sets, ratings = _labelled(rng, 3, 25)
    oracle = OracleSVM(C=C, loss="squared_hinge", tol=1e-9).fit(sets, ratings)
    D, y = _pair_differences(sets, ratings)
    svc = LinearSVC(C=C, fit_intercept=False, tol=1e-10, max_iter=100_000).fit(D, y)
    w = svc.coef_.ravel()
    assert oracle.n_pairs_ == len(D)
    obj = 0.5 * w @ w + C * np.sum(np.maximum(0, 1 - y * (D @ w)) ** 2)
    assert oracle.objective_ == pytest.approx(obj, rel=1e-6)
    np.testing.assert_allclose(oracle.w_, w, rtol=1e-3, atol=1e-4)


@pytest.mark.parametrize("loss", ["hinge", "squared_hinge"])
def test_deterministic_and_passes_the_contract(rng, candidate_sets, loss):
    _, sets, ratings = _labelled(rng, 4, 30)
    a = OracleSVM(loss=loss).fit(sets, ratings)
    b = OracleSVM(loss=loss).fit(sets, ratings)
    np.testing.assert_array_equal(a.w_, b.w_)
    assert (a.objective_, a.n_iter_, a.n_planes_) == (b.objective_, b.n_iter_, b.n_planes_)
    check_learner(lambda: OracleSVM(loss=loss), candidate_sets, rng)


def test_stops_at_max_iter_with_a_warning(rng):
    _, sets, ratings = _labelled(rng, 4, 30)
    with pytest.warns(ConvergenceWarning, match="max_iter=2"):
        o = OracleSVM(max_iter=2).fit(sets, ratings)
    assert not o.converged_ and o.n_iter_ == 2 and o.gap_ > o.epsilon


@pytest.mark.parametrize("bad,match", [
    ({"C": 0.0}, "C must be a positive number"), ({"C": -1.0}, "C must be a positive number"),
    ({"C": float("nan")}, "C must be"), ({"C": "1"}, "C must be"),
    ({"loss": "log"}, "loss must be one of"), ({"loss": "squared-hinge"}, "loss must be one of"),
    ({"epsilon": 0.0}, "epsilon must be"), ({"tol": -1e-3}, "tol must be"),
    ({"max_iter": 0}, "max_iter must be"), ({"line_search": "yes"}, "line_search must be"),
])
def test_bad_hyper_parameters_are_refused_at_fit(rng, bad, match):
    _, sets, ratings = _labelled(rng, 2, 10)
    with pytest.raises(ConfigError, match=match):
        OracleSVM(**bad).fit(sets, ratings)


def test_never_updated_and_needs_fit(rng):
    _, sets, ratings = _labelled(rng, 2, 10)
    with pytest.raises(NotFittedError):
        OracleSVM().score(sets[0])
    o = OracleSVM().fit(sets, ratings)
    w = o.w_.copy()
    o.update(sets[0], 0, sets[0].phi[3])
    np.testing.assert_array_equal(o.w_, w)
    with pytest.raises(ConfigError):
        OracleSVM().fit(sets, [np.ones(10), np.ones(10)])  # no pair differs
    with pytest.raises(ConfigError):
        OracleSVM().fit(sets, ratings[:1])
