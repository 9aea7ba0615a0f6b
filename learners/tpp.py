"""The Trajectory Preference Perceptron (TPP), the paper's Algorithm 1.

w_O and w_E start at zero (or at given initial weights, the pre-trained variant); after the
user answers the shown trajectory y_t with ybar_t, ``w += phi(x, ybar_t) - phi(x, y_t)``, on the
learner's feature group only (``features`` names a group of
:mod:`coactive.simulation.feature_layout` or ``all``). Since the update of [w_O | w_E] on the
concatenated vector is the two updates of Algorithm 1 side by side, one vector ``w_`` holds both.

Scores are ``phi[:, group] @ w``. Before any feedback (w all zero) every score ties, and the
stable ranking is the candidate (planner) order.

Re-ranking the same candidate set round after round (the paper's interaction on one context)
is the hot path, so TPP keeps the scores of the last set it updated on and moves them with the
update instead of recomputing ``phi @ w``: when ybar is one of the candidates, ``phi @ (phi[j] -
phi[i])`` is two columns of the set's Gram matrix ``phi phi^T`` (computed once per set, for sets
of up to :data:`GRAM_MAX` candidates), so an update costs O(n) and re-ranking costs the sort.
The scores are recomputed exactly from ``w_`` every :data:`RESYNC_EVERY` updates, which keeps
the accumulated rounding far below any score difference that matters (~1e-12 relative).
"""

from __future__ import annotations

import weakref

import numpy as np

from coactive.datasets.candidates import CandidateSet
from coactive.learners.base import (
    Learner,
    LearnerCapabilities,
    check_feedback,
    resolve_initial_weights,
    stable_rank,
)
from coactive.simulation.feature_layout import group_slice

GRAM_MAX = 4096
"""Largest candidate set whose Gram matrix TPP caches (4096^2 float64 = 128 MiB)."""
RESYNC_EVERY = 256
"""Incrementally moved scores are recomputed from ``w_`` this often."""


class _ScoreCache:
    """Scores of one candidate set under the current weights, moved along with updates."""

    def __init__(self, cs: CandidateSet, sl: slice, w: np.ndarray, version: int):
        self.ref = weakref.ref(cs)
        phi = np.ascontiguousarray(cs.phi[:, sl])
        self.scores = phi @ w
        self.version = version
        self.since_sync = 0
        self.gram = phi @ phi.T if cs.n <= GRAM_MAX else None
        self.rows = {phi[i].tobytes(): i for i in range(cs.n)} if self.gram is not None else {}

    def holds(self, cs: CandidateSet, version: int) -> bool:
        return self.ref() is cs and self.version == version


class TPP(Learner):
    """Trajectory Preference Perceptron.

    Parameters
    ----------
    features:
        ``all`` or one feature group name (``object-object``, ``robot-arm``,
        ``object-trajectory``, ``object-environment``).
    initial_weights:
        Starting weights (pre-trained variant), the group's dimension or the full 219; None
        starts from zero as in Algorithm 1.

    Attributes
    ----------
    w_ : (dim,) the current weights, after the first update.
    n_updates_ : how many updates were taken.
    pretrained_ : True after :meth:`fit_feedback`.
    """

    _base_name = "tpp"
    capabilities = LearnerCapabilities(pretrain_from_feedback=True, regret_bound=True)

    def __init__(self, features: str = "all", initial_weights=None):
        self.features = features
        self.initial_weights = initial_weights

    def default_name(self) -> str:
        stem = "tpp" if self.features == "all" else f"tpp:{self.features}"
        pre = self.initial_weights is not None or getattr(self, "pretrained_", False)
        return stem + ("-pretrained" if pre else "")

    def _slice(self) -> slice:
        return group_slice(self.features)

    def _start_weights(self) -> np.ndarray:
        sl = self._slice()
        w0 = resolve_initial_weights(self.initial_weights, sl, "TPP")
        return np.zeros(sl.stop - sl.start) if w0 is None else w0

    @property
    def weights(self) -> np.ndarray:
        """The weights in use now (a copy): ``w_`` after an update, else the starting ones."""
        return (self.w_ if hasattr(self, "w_") else self._start_weights()).copy()

    def score(self, cs: CandidateSet) -> np.ndarray:
        cache = getattr(self, "_cache", None)
        if cache is not None and cache.holds(cs, getattr(self, "n_updates_", 0)):
            return cache.scores.copy()
        w = self.w_ if hasattr(self, "w_") else self._start_weights()
        return cs.phi[:, self._slice()] @ w

    def rank(self, cs: CandidateSet) -> np.ndarray:
        cache = getattr(self, "_cache", None)
        if cache is not None and cache.holds(cs, getattr(self, "n_updates_", 0)):
            return stable_rank(cache.scores)  # no defensive copy: stable_rank only reads
        return stable_rank(self.score(cs))

    def update(self, cs: CandidateSet, shown: int, feedback_phi: np.ndarray) -> TPP:
        shown, fb = check_feedback(cs, shown, feedback_phi)
        if not hasattr(self, "w_"):
            self.w_ = self._start_weights()
            self.n_updates_ = 0
        sl = self._slice()
        cache = getattr(self, "_cache", None)
        if cache is None or not cache.holds(cs, self.n_updates_):
            cache = self._cache = _ScoreCache(cs, sl, self.w_, self.n_updates_)
        # Algorithm 1: w^(t+1) = w^(t) + phi(x_t, ybar_t) - phi(x_t, y_t), on this group.
        d = fb[sl] - cs.phi[shown, sl]
        self.w_ += d
        self.n_updates_ += 1
        # The set's scores move by phi @ d (module docstring).
        j = cache.rows.get(np.ascontiguousarray(fb[sl]).tobytes())
        cache.since_sync += 1
        if cache.since_sync >= RESYNC_EVERY:
            cache.scores = cs.phi[:, sl] @ self.w_
            cache.since_sync = 0
        elif j is not None and cache.gram is not None:
            cache.scores += cache.gram[j] - cache.gram[shown]  # rows: G is symmetric
        else:
            cache.scores += cs.phi[:, sl] @ d
        cache.version = self.n_updates_
        return self

    def __getstate__(self) -> dict:
        # The score cache is derived state (and holds a weak reference): never pickled.
        state = dict(self.__dict__)
        state.pop("_cache", None)
        return state

    def fit_feedback(self, history) -> TPP:
        super().fit_feedback(history)
        self.pretrained_ = True
        return self


class AveragedTPP(TPP):
    """TPP that ranks with the average of its weights over the updates so far (the averaged
    perceptron, Freund and Schapire 1999): the same updates as :class:`TPP`, a steadier ranking
    when feedback is noisy.

    Attributes
    ----------
    w_ : (dim,) the perceptron's current weights, as in TPP.
    w_sum_ : (dim,) the sum of the weights after each update (their mean ranks).
    """

    _base_name = "tpp-averaged"
    # the preference perceptron's regret bound is for the last weights' own choices
    capabilities = LearnerCapabilities(pretrain_from_feedback=True)

    def default_name(self) -> str:
        stem = "tpp-averaged" if self.features == "all" else f"tpp-averaged:{self.features}"
        pre = self.initial_weights is not None or getattr(self, "pretrained_", False)
        return stem + ("-pretrained" if pre else "")

    def _ranking_weights(self) -> np.ndarray:
        if not hasattr(self, "w_sum_"):
            return self._start_weights()
        return self.w_sum_ / self.n_updates_

    def score(self, cs: CandidateSet) -> np.ndarray:
        return cs.phi[:, self._slice()] @ self._ranking_weights()

    def rank(self, cs: CandidateSet) -> np.ndarray:
        return stable_rank(self.score(cs))

    def update(self, cs: CandidateSet, shown: int, feedback_phi: np.ndarray) -> AveragedTPP:
        super().update(cs, shown, feedback_phi)
        self.w_sum_ = (self.w_sum_ if hasattr(self, "w_sum_") else 0.0) + self.w_
        return self


__all__ = ["TPP", "AveragedTPP"]
