"""Evaluation metrics: nDCG@k over a task's ranked candidates, and regret.

nDCG uses gains and the discount 1/log2(rank + 1). The gains come from the Likert ratings
(1-5) by :func:`gain_values`: ``linear`` (the gain is the rating, scikit-learn's convention) or
``exponential`` (2^r - 1, the definition in Manning, Raghavan and Schuetze's *Introduction to
Information Retrieval* (2008), which the paper cites). With linear gains the functions below
agree with :func:`sklearn.metrics.ndcg_score`:

- :func:`ndcg_from_scores` takes scores, and like scikit-learn averages the gains of candidates
  whose scores tie across the positions they share (the expected DCG under random tie-breaking);
  it matches ``ndcg_score(gains[None], scores[None], k=k)`` exactly.
- :func:`ndcg_at_k` takes a ranking (indices best first), as a learner's :meth:`rank` returns
  it, with ties already broken (by candidate index); it is what a robot executing the list
  actually achieves.

How a rating becomes a gain is :func:`rating_gain` (``linear``: the rating itself, the default;
``exponential``: 2^r - 1). A consensus of several people's ratings averages their *gains*
(:mod:`coactive.reports.study.gains`), so the gain function is applied per rating first.

Regret is measured with the user's true scores over the candidate set the robot ranked (paper
section 3): ``max(s*) - s*(chosen)``.
"""

from __future__ import annotations

import numpy as np

from coactive.errors import ConfigError

GAINS: tuple[str, ...] = ("linear", "exponential")
"""How a rating r becomes an nDCG gain: r, or 2^r - 1."""
GAIN_KINDS = GAINS


def gain_values(ratings, gain: str = "linear") -> np.ndarray:
    """The nDCG gains of ratings: ``linear`` r, ``exponential`` 2^r - 1 (module docstring).
    Works elementwise, so a consensus can average the gains of each rater's rating."""
    r = np.asarray(ratings, dtype=np.float64)
    if gain == "linear":
        return r.copy()
    if gain == "exponential":
        return np.exp2(r) - 1.0
    raise ConfigError(f"the nDCG gain must be one of {GAINS}, got {gain!r}")


rating_gain = gain_values


def _check_k(k: int, n: int) -> int:
    if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 1:
        raise ConfigError(f"k must be a positive integer, got {k!r}")
    return min(int(k), n)


def _gains(gains, n: int | None = None) -> np.ndarray:
    g = np.asarray(gains, dtype=np.float64)
    if g.ndim != 1 or g.size == 0 or (n is not None and g.size != n):
        raise ConfigError(
            f"gains must be a non-empty 1-d array of length {n or 'n'}, got {g.shape}"
        )
    if not np.all(np.isfinite(g)) or np.any(g < 0):
        raise ConfigError("gains must be finite and non-negative (Likert ratings 1-5)")
    return g


def _discounts(k: int) -> np.ndarray:
    return 1.0 / np.log2(np.arange(k) + 2.0)


def _ideal_dcg(g: np.ndarray, k: int) -> float:
    return float(np.sort(g)[::-1][:k] @ _discounts(k))


def ndcg_at_k(ranking, gains, k: int) -> float:
    """nDCG@k of a ranking (indices best first, a permutation of the candidates).

    0 when every gain is 0 (as scikit-learn does).
    """
    g = _gains(gains)
    r = np.asarray(ranking)
    if (
        r.shape != g.shape
        or not np.issubdtype(r.dtype, np.integer)
        or not np.array_equal(np.sort(r), np.arange(g.size))
    ):
        raise ConfigError(f"ranking must be a permutation of range({g.size}), got {r!r}")
    k = _check_k(k, g.size)
    ideal = _ideal_dcg(g, k)
    if ideal == 0.0:
        return 0.0
    return float(g[r[:k]] @ _discounts(k)) / ideal


def ndcg_from_scores(scores, gains, k: int) -> float:
    """nDCG@k of ranking by ``scores`` (descending), averaging gains over tied scores.

    Equal to ``sklearn.metrics.ndcg_score(gains[None], scores[None], k=k)``.
    """
    g = _gains(gains)
    s = np.asarray(scores, dtype=np.float64)
    if s.shape != g.shape or not np.all(np.isfinite(s)):
        raise ConfigError(f"scores must be finite and shaped like gains {g.shape}, got {s.shape}")
    k = _check_k(k, g.size)
    ideal = _ideal_dcg(g, k)
    if ideal == 0.0:
        return 0.0
    # Groups of tied scores, best first; each group's mean gain fills the positions it spans.
    uniq, inv, counts = np.unique(-s, return_inverse=True, return_counts=True)
    mean_gain = np.bincount(inv, weights=g) / counts
    ends = np.cumsum(counts)
    cum_disc = np.concatenate([[0.0], np.cumsum(_discounts(g.size))])
    starts = ends - counts
    # Only positions < k count: clip each group's span at k.
    span = cum_disc[np.minimum(ends, k)] - cum_disc[np.minimum(starts, k)]
    return float(mean_gain @ span) / ideal


def regret(true_scores, chosen_index: int) -> float:
    """max(s*) - s*(chosen): what the chosen candidate lost against the best of the set."""
    s = np.asarray(true_scores, dtype=np.float64)
    if s.ndim != 1 or s.size == 0 or not np.all(np.isfinite(s)):
        raise ConfigError(f"true_scores must be a non-empty finite 1-d array, got shape {s.shape}")
    if not isinstance(chosen_index, (int, np.integer)) or not 0 <= int(chosen_index) < s.size:
        raise ConfigError(f"chosen_index must be in [0, {s.size}), got {chosen_index!r}")
    return float(s.max() - s[int(chosen_index)])


def average_regret(regrets) -> np.ndarray:
    """REG_T = (1/T) sum_{t<=T} regret_t for every T (the paper's average regret curve)."""
    r = np.asarray(regrets, dtype=np.float64)
    if r.ndim != 1:
        raise ConfigError(f"regrets must be 1-d, got {r.shape}")
    return np.cumsum(r) / np.arange(1, r.size + 1)


__all__ = ["GAINS", "GAIN_KINDS", "average_regret", "gain_values", "ndcg_at_k",
           "ndcg_from_scores", "rating_gain", "regret"]
