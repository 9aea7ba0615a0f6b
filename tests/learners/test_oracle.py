import numpy as np
import pytest
from scipy.stats import kendalltau
from sklearn.svm import LinearSVC

from coactive.errors import ConfigError, NotFittedError
from coactive.learners import OracleSVM
from coactive.learners.oracle import _PairwiseSquaredHinge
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


def _labelled(rng, n_sets, n_candidates):
    w_star = rng.normal(size=PHI_DIM)
    sets = random_sets(rng, n_sets, n_candidates)
    return w_star, sets, [likert(cs.phi @ w_star) for cs in sets]


def test_recovers_a_known_linear_ranking(rng):
    w_star, sets, ratings = _labelled(rng, 16, 80)
    oracle = OracleSVM(C=0.01).fit(sets, ratings)
    taus = []
    for cs in random_sets(rng, 5, 60):  # held-out sets
        taus.append(kendalltau(oracle.score(cs), cs.phi @ w_star).statistic)
    assert min(taus) > 0.9


def test_same_optimum_as_linearsvc_on_pair_differences(rng):
    C = 0.05
    _, sets, ratings = _labelled(rng, 3, 25)
    oracle = OracleSVM(C=C, tol=1e-9).fit(sets, ratings)
    diffs = []
    for cs, r in zip(sets, ratings, strict=True):
        i, j = np.nonzero(r[:, None] > r[None, :])
        diffs.append(cs.phi[i] - cs.phi[j])
    D = np.vstack(diffs)
    y = np.ones(len(D))
    y[1::2], D[1::2] = -1, -D[1::2]  # both classes, same objective (no intercept)
    svc = LinearSVC(C=C, fit_intercept=False, tol=1e-10, max_iter=100_000).fit(D, y)
    w = svc.coef_.ravel()
    assert oracle.n_pairs_ == len(D)
    obj = 0.5 * w @ w + C * np.sum(np.maximum(0, 1 - y * (D @ w)) ** 2)
    assert oracle.objective_ == pytest.approx(obj, rel=1e-6)
    np.testing.assert_allclose(oracle.w_, w, rtol=1e-3, atol=1e-4)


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
