import numpy as np
import pytest
from sklearn.metrics import ndcg_score

from coactive.errors import ConfigError
from coactive.learners.base import stable_rank
from coactive.learners.metrics import average_regret, ndcg_at_k, ndcg_from_scores, regret


def _case(rng, ties: bool):
    n = int(rng.integers(2, 15))
    gains = rng.integers(1, 6, n).astype(float)
    scores = rng.integers(0, 4, n).astype(float) if ties else rng.normal(size=n)
    k = int(rng.integers(1, n + 3))
    return gains, scores, k


@pytest.mark.parametrize("ties", [True, False])
def test_ndcg_from_scores_matches_sklearn(ties):
    rng = np.random.default_rng(7)
    n_tied = 0
    for _ in range(400):
        gains, scores, k = _case(rng, ties)
        n_tied += len(np.unique(scores)) < len(scores)
        ours = ndcg_from_scores(scores, gains, k)
        theirs = ndcg_score(gains[None], scores[None], k=k)
        assert ours == pytest.approx(theirs, abs=1e-12)
    assert (n_tied > 300) == ties  # the tied cases really have ties


def test_ndcg_at_k_matches_sklearn_without_ties():
    rng = np.random.default_rng(8)
    for _ in range(400):
        gains, scores, k = _case(rng, ties=False)
        ours = ndcg_at_k(stable_rank(scores), gains, k)
        assert ours == pytest.approx(ndcg_score(gains[None], scores[None], k=k), abs=1e-12)


def test_ndcg_at_k_uses_the_given_tie_break():
    gains = np.array([1.0, 5.0, 3.0])
    # All scores tie: the stable ranking is candidate order 0, 1, 2.
    r = stable_rank(np.zeros(3))
    assert r.tolist() == [0, 1, 2]
    expected = (1 + 5 / np.log2(3)) / (5 + 3 / np.log2(3))
    assert ndcg_at_k(r, gains, 2) == pytest.approx(expected)
    # sklearn (and ndcg_from_scores) average the tied gains instead.
    assert ndcg_from_scores(np.zeros(3), gains, 2) == pytest.approx(
        3 * (1 + 1 / np.log2(3)) / (5 + 3 / np.log2(3))
    )
    assert ndcg_at_k([1, 2, 0], gains, 1) == 1.0


def test_ndcg_rejects_bad_input():
    with pytest.raises(ConfigError):
        ndcg_at_k([0, 0, 1], [1, 2, 3], 2)
    with pytest.raises(ConfigError):
        ndcg_at_k([0, 1], [1, 2], 0)
    with pytest.raises(ConfigError):
        ndcg_from_scores([0.0, 1.0], [1, 2, 3], 1)


def test_regret():
    s = np.array([0.5, 2.0, -1.0])
    assert regret(s, 1) == 0.0
    assert regret(s, 2) == pytest.approx(3.0)
    assert average_regret([3.0, 1.0, 2.0]).tolist() == [3.0, 2.0, 2.0]
    with pytest.raises(ConfigError):
        regret(s, 3)
