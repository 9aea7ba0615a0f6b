"""Oracle-SVM: SVM-rank trained in batch on expert ratings of other tasks (paper section 5.1).

The objective is the ranking SVM of Joachims (2002) with the squared hinge, over the pairs of
candidates of the same task whose ratings differ:

    min_w  1/2 ||w||^2 + C sum_{task} sum_{r_i > r_j} max(0, 1 - w.(phi_i - phi_j))^2

This is exactly what scikit-learn's ``LinearSVC(loss="squared_hinge", fit_intercept=False)``
minimises on the pairwise differences, so the two agree (tested), but the pairs are never
formed: the loss and its gradient are computed from the n scores with sorting, as in Joachims
(2006) and Chapelle and Keerthi (2010). For each pair of rating levels (a > b) the candidates of
level b are sorted by (task, score); for a candidate i of level a a binary search finds the
level-b candidates of its own task with s_j > s_i - 1 (the active pairs), and prefix sums of
their count, s_j and s_j^2 give the loss and gradient. Each evaluation is O(L^2 n log n) for
L rating levels, plus two (n, dim) products; L-BFGS (scipy) minimises the smooth objective.

After ``fit`` the learner predicts with fixed weights; ``update`` accepts feedback and ignores
it: the oracle "predicts once and does not learn further".
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from coactive.datasets.candidates import CandidateSet
from coactive.errors import ConfigError, NotFittedError
from coactive.learners.base import Learner, LearnerCapabilities, check_ratings
from coactive.simulation.feature_layout import group_slice


class _PairwiseSquaredHinge:
    """Loss and gradient (wrt scores) of the within-task pairwise squared hinge, by sorting."""

    def __init__(self, groups: np.ndarray, ratings: np.ndarray):
        self.groups = groups.astype(np.int64)
        levels = np.unique(ratings)
        self.by_level = [np.flatnonzero(ratings == lv) for lv in levels]
        # Level pairs (hi, lo): every hi candidate should outscore every lo one of its task.
        self.pairs = [(a, b) for a in range(len(levels)) for b in range(a)]
        n_pairs = 0
        for a, b in self.pairs:
            ga, gb = self.groups[self.by_level[a]], self.groups[self.by_level[b]]
            cb = np.bincount(gb, minlength=self.groups.max() + 1)
            n_pairs += int(cb[ga].sum())
        self.n_pairs = n_pairs

    def __call__(self, s: np.ndarray) -> tuple[float, np.ndarray]:
        smin = float(s.min())
        span = float(s.max()) - smin + 4.0
        # Sorting by key sorts by (task, score); task g's keys lie in [g span, g span + range],
        # so g span - 2 and (g + 1) span - 2 fall between blocks.
        key = self.groups * span + (s - smin)
        # Per level, once: candidates sorted by key, and prefix sums of s and s^2 in that order.
        lv = []
        for idx in self.by_level:
            o = idx[np.argsort(key[idx], kind="stable")]
            so = s[o]
            lv.append(
                (
                    idx,
                    key[o],
                    np.concatenate([[0.0], np.cumsum(so)]),
                    np.concatenate([[0.0], np.cumsum(so * so)]),
                    self.groups[idx] * span,
                )
            )
        loss = 0.0
        grad = np.zeros_like(s)
        for a, b in self.pairs:
            ia, ka, d1, _, ga = lv[a]
            ib, kb, c1, c2, gb = lv[b]
            # Active pairs: s_j > s_i - 1 with j of level b, i of level a, same task.
            si, ki = s[ia], key[ia]
            lo = np.searchsorted(kb, ki - 1.0, side="right")
            hi = np.searchsorted(kb, ga + (span - 2.0), side="left")
            cnt = (hi - lo).astype(np.float64)
            s1 = c1[hi] - c1[lo]
            m = 1.0 - si
            loss += float(np.sum(cnt * m * m + 2.0 * m * s1 + (c2[hi] - c2[lo])))
            grad[ia] -= 2.0 * (cnt * m + s1)
            # The same pairs seen from j: i of level a with s_i < s_j + 1, same task.
            sj, kj = s[ib], key[ib]
            start = np.searchsorted(ka, gb - 2.0, side="left")
            stop = np.searchsorted(ka, kj + 1.0, side="left")
            grad[ib] += 2.0 * ((stop - start) * (1.0 + sj) - (d1[stop] - d1[start]))
        return loss, grad


class OracleSVM(Learner):
    """SVM-rank on labelled candidate sets (pairs within a task), never updated online.

    Parameters
    ----------
    C:
        Weight of the pairwise squared-hinge loss.
    features:
        ``all`` or one feature group name.
    tol:
        Gradient tolerance of L-BFGS (relative to the objective's scale).
    max_iter:
        L-BFGS iteration limit.

    Attributes
    ----------
    w_ : (dim,) the learned weights.
    n_pairs_ : number of training pairs the loss covered.
    objective_ : the final objective value.
    n_iter_ : L-BFGS iterations taken.
    """

    _base_name = "oracle-svm"
    capabilities = LearnerCapabilities(online=False, fit_on_ratings=True)

    def __init__(
        self, C: float = 1.0, features: str = "all", tol: float = 1e-6, max_iter: int = 500
    ):
        self.C = C
        self.features = features
        self.tol = tol
        self.max_iter = max_iter

    def default_name(self) -> str:
        return "oracle-svm" if self.features == "all" else f"oracle-svm:{self.features}"

    def fit(self, candidate_sets: Sequence[CandidateSet], ratings=None) -> OracleSVM:
        """Train on every within-task pair of candidates with different ratings."""
        if not (isinstance(self.C, (int, float)) and np.isfinite(self.C) and self.C > 0):
            raise ConfigError(f"OracleSVM: C must be a positive number, got {self.C!r}")
        candidate_sets = list(candidate_sets)
        if not candidate_sets:
            raise ConfigError("OracleSVM.fit needs at least one candidate set")
        r = check_ratings(candidate_sets, ratings)
        sl = group_slice(self.features)
        X = np.vstack([cs.phi[:, sl] for cs in candidate_sets])
        y = np.concatenate(r)
        groups = np.concatenate([np.full(cs.n, i) for i, cs in enumerate(candidate_sets)])
        loss_fn = _PairwiseSquaredHinge(groups, y)
        if loss_fn.n_pairs == 0:
            raise ConfigError(
                "OracleSVM.fit: no pair of candidates within a task has different ratings"
            )
        C = float(self.C)

        def fun(w: np.ndarray) -> tuple[float, np.ndarray]:
            s = X @ w
            loss, g_s = loss_fn(s)
            return 0.5 * float(w @ w) + C * loss, w + C * (X.T @ g_s)

        # One BLAS thread: the vectors are small, and on a loaded machine a threaded BLAS inside
        # L-BFGS-B was seen to run 5-10x slower than one thread.
        with threadpool_limits(limits=1, user_api="blas"):
            res = minimize(
                fun,
                np.zeros(X.shape[1]),
                jac=True,
                method="L-BFGS-B",
                options={
                    "maxiter": int(self.max_iter),
                    "gtol": float(self.tol),
                    "ftol": 1e-12,
                    "maxcor": 20,
                },
            )
        self.w_ = np.asarray(res.x, dtype=np.float64)
        self.n_pairs_ = loss_fn.n_pairs
        self.objective_ = float(res.fun)
        self.n_iter_ = int(res.nit)
        return self

    @property
    def weights(self) -> np.ndarray:
        if not hasattr(self, "w_"):
            raise NotFittedError(
                "OracleSVM has no weights: call fit(candidate_sets, ratings) first"
            )
        return self.w_.copy()

    def score(self, cs: CandidateSet) -> np.ndarray:
        if not hasattr(self, "w_"):
            raise NotFittedError(
                "OracleSVM must be fit on labelled candidate sets (fit(candidate_sets, ratings)) "
                "before it can score"
            )
        return cs.phi[:, group_slice(self.features)] @ self.w_

    # update: the base class's validate-and-ignore (the oracle predicts once, never learns).


__all__ = ["OracleSVM"]
