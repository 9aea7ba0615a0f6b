"""Oracle-SVM: SVM-rank trained in batch on expert ratings of other tasks (paper section 5.1).

The objective is the ranking SVM of Joachims (2002, 2006) over the pairs of candidates of the
same task whose ratings differ, with the hinge (SVM-rank's, the default) or the squared hinge:

    min_w  1/2 ||w||^2 + C sum_{task} sum_{r_i > r_j} max(0, 1 - w.(phi_i - phi_j))      (hinge)
    min_w  1/2 ||w||^2 + C sum_{task} sum_{r_i > r_j} max(0, 1 - w.(phi_i - phi_j))^2    (squared)

These are exactly what scikit-learn's ``LinearSVC(loss="hinge" | "squared_hinge",
fit_intercept=False)`` minimises on the pairwise differences with the same C, so they agree
(tested), but the pairs are never formed: everything is computed from the n scores by sorting,
as in Joachims (2006) and Chapelle and Keerthi (2010). For each pair of rating levels (a > b)
the candidates of level b are sorted by (task, score); for a candidate i of level a a binary
search finds the level-b candidates of its own task with s_j > s_i - 1 (the active pairs) and,
the other way round, for each j the level-a candidates with s_i < s_j + 1. That is O(L^2 n log n)
for L rating levels.

Squared hinge: the loss is smooth; prefix sums of the active pairs' count, s_j and s_j^2 give the
loss and gradient, and L-BFGS (scipy) minimises it.

Hinge: not smooth, so L-BFGS does not apply. It is solved by the 1-slack cutting-plane
algorithm of Joachims (2006, "Training linear SVMs in linear time"): with P the number of pairs,
the problem is  min 1/2||w||^2 + C P xi  s.t.  xi >= b_c - w.a_c  for every subset c of the pairs,
where a_c is the mean of (phi_i - phi_j) and b_c the fraction of pairs over c. The most violated
constraint at w is the set of active pairs: its b is their count / P and its a is X^T g / P with
g_i = (active pairs in which i is the better) - (active pairs in which i is the worse), both
from the counts above. A working set of these planes (plus xi >= 0) gives a QP in as many dual
variables as planes, solved exactly each iteration (:func:`_simplex_qp`); its dual value is a
lower bound on the optimum, any w gives an upper bound, and the solver stops when the gap is at
most ``epsilon`` times the objective (with ``line_search=False`` the gap is C P times the most
violated constraint's violation, Joachims's stopping rule made relative to the objective).

With C per pair, as here (LinearSVC's scaling), Joachims's C is C P: about 42 000 for the
paper-sized problem at C = 1 (15 tasks x 80 candidates, 42 000 pairs). The iteration count of the
plain algorithm grows with that C (his bound is O(C R^2 / epsilon)); measured there, it was
still 32% from the optimum after 500 iterations and 5% after 2000. The default therefore adds
the line search of OCAS (Franc and Sonnenburg 2008, "Optimized cutting plane algorithm for
support vector machines"): the best point moves to the minimum of the true objective on the
segment towards the working-set solution, and the next plane is cut near it (there: 0.1% in
about 350 iterations). The planes, the most violated constraint and the QP are Joachims's; only
where the next plane is cut changes, and the same certificate ends both. ``line_search=False``
runs the published algorithm.

After ``fit`` the learner predicts with fixed weights; ``update`` accepts feedback and ignores
it: the oracle "predicts once and does not learn further".
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from scipy.linalg import LinAlgError, cho_factor, cho_solve, eigh
from scipy.optimize import minimize
from sklearn.exceptions import ConvergenceWarning
from threadpoolctl import threadpool_limits

from coactive.datasets.candidates import CandidateSet
from coactive.errors import ConfigError, NotFittedError
from coactive.learners.base import Learner, LearnerCapabilities, check_ratings
from coactive.simulation.feature_layout import group_slice


class _WithinTaskPairs:
    """The pairs (i better than j, same task) by rating level, and the sort keys they use."""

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

    def _keys(self, s: np.ndarray) -> tuple[np.ndarray, float]:
        smin = float(s.min())
        span = float(s.max()) - smin + 4.0
        # Sorting by key sorts by (task, score); task g's keys lie in [g span, g span + range],
        # so g span - 2 and (g + 1) span - 2 fall between blocks.
        return self.groups * span + (s - smin), span


class _PairwiseSquaredHinge(_WithinTaskPairs):
    """Loss and gradient (wrt scores) of the within-task pairwise squared hinge, by sorting."""

    def __call__(self, s: np.ndarray) -> tuple[float, np.ndarray]:
        key, span = self._keys(s)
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


class _PairwiseHinge(_WithinTaskPairs):
    """The most violated 1-slack constraint at scores s: the active pairs, by sorting."""

    def __init__(self, groups: np.ndarray, ratings: np.ndarray):
        super().__init__(groups, ratings)
        self.level = np.empty(len(self.groups), dtype=np.int64)
        for lv, idx in enumerate(self.by_level):
            self.level[idx] = lv
        # Each candidate's task block in (task, score) order: fixed by the tasks alone.
        sizes = np.bincount(self.groups)
        self._block_end = np.cumsum(sizes)[self.groups]
        self._block_start = self._block_end - sizes[self.groups]

    def most_violated(self, s: np.ndarray) -> tuple[int, np.ndarray]:
        """``(count, g)``: the number of active pairs (1 - (s_i - s_j) > 0) and, per candidate,
        g_i = (active pairs where i is the better) - (active pairs where i is the worse).

        The hinge loss at s is ``count - s @ g``; its plane in w is ``(X^T g, count)``.
        One sort of all candidates by (task, score); i's better-of pairs are the candidates of
        a lower level from the first with s_j > s_i - 1 to its block's end, its worse-of pairs
        those of a higher level from its block's start to the last with s_j < s_i + 1, counted
        with prefix sums per level. O(n log n + L n) for L rating levels.
        """
        key, _ = self._keys(s)
        order = np.argsort(key)
        ks, lev = key[order], self.level[order]
        L, n = len(self.by_level), len(s)
        # below[l, p]: candidates of a level < l among the first p in (task, score) order.
        per_level = np.zeros((L, n + 1), dtype=np.int64)
        np.cumsum(lev[None, :] == np.arange(L)[:, None], axis=1, out=per_level[:, 1:])
        below = np.zeros((L + 1, n + 1), dtype=np.int64)
        np.cumsum(per_level, axis=0, out=below[1:])
        first_above = np.searchsorted(ks, ks - 1.0, side="right")  # first s_j > s_i - 1
        end_below = np.searchsorted(ks, ks + 1.0, side="left")  # past the last s_j < s_i + 1
        start, end = self._block_start[order], self._block_end[order]
        better = below[lev, end] - below[lev, first_above]
        # Candidates of a higher level: all levels less those of a level <= l.
        higher = below[L][None, :] - below[1:]
        worse = higher[lev, end_below] - higher[lev, start]
        g = np.empty(n)
        g[order] = better - worse
        return int(better.sum()), g

    def loss(self, s: np.ndarray) -> float:
        """The sum of hinges over the pairs."""
        count, g = self.most_violated(s)
        return float(count - s @ g)


def _simplex_qp(A: np.ndarray, b: np.ndarray, C: float, lam: np.ndarray) -> np.ndarray:
    """argmin over lam >= 0, sum(lam) = 1 of  C/2 ||A^T lam||^2 - b.lam,  from a feasible lam.

    The working-set dual of the 1-slack cutting-plane problem, with the plane xi >= 0 among
    the rows (a = 0, b = 0), which makes the constraint sum <= 1 an equality. Its Hessian
    C A A^T is only semi-definite (planes can be affinely dependent; there can be more planes
    than dimensions). Written by hand because no library at hand solves it well: scipy has no
    convex-QP routine (SLSQP, its nearest, is a quasi-Newton method for general constraints; on
    the paper-sized fit it took 85 of 92 s), and HiGHS's QP solver (highspy, tried: about a
    tenth of SLSQP's time, from scratch each call) would be a new dependency. This is the
    textbook primal active-set method (Nocedal and Wright, Algorithm 16.3) on the simplex: exact
    up to rounding, and warm-started from the previous iteration's solution it needs a few
    pivots per new plane (about 9 on average there; 0.9 s of a 2 s fit). Each step
    solves the equality-constrained problem on the free variables in the differences to one
    reference variable; where that reduced Hessian is singular it follows a direction of zero
    curvature and descent to the boundary, as such methods must.
    """
    k = len(b)
    lam = lam.copy()
    free = lam > 0.0
    at_face_minimum = False
    for _ in range(20 * k + 50):
        w = C * (A.T @ lam)
        grad = A @ w - b
        F = np.flatnonzero(free)
        if at_face_minimum or len(F) == 1:
            # Optimal on this face: every free gradient equals mu (the lam-weighted mean).
            mu = float(lam @ grad)
            reduced = np.where(free, np.inf, grad - mu)
            j = int(np.argmin(reduced))
            tol = 1e-13 * (1.0 + float(np.abs(grad).max()) + abs(mu))
            if not reduced[j] < -tol:
                return lam
            free[j] = True
            F = np.flatnonzero(free)
        r = F[np.argmax(lam[F])]
        R = F[F != r]
        E = C**0.5 * (A[R] - A[r])
        G = E @ E.T
        h = grad[R] - grad[r]
        ray = False
        try:
            cf = cho_factor(G, check_finite=False)
            pivot = float(np.min(np.abs(np.diag(cf[0])))) ** 2
            if pivot <= 1e-12 * max(float(G.diagonal().max()), 1e-300):
                raise LinAlgError("nearly singular")
            y = -cho_solve(cf, h, check_finite=False)
        except LinAlgError:
            ev, V = eigh(G, check_finite=False)
            null = ev <= 1e-10 * max(float(ev.max()), 1e-300)
            z = -(V[:, null] @ (V[:, null].T @ h))
            if float(h @ z) < -1e-13 * (1.0 + float(np.abs(h).max())):
                y, ray = z, True  # zero curvature, strict descent: go to the boundary
            else:
                Vp = V[:, ~null]
                y = -(Vp @ ((Vp.T @ h) / ev[~null]))
        p = np.zeros(k)
        p[R] = y
        p[r] = -y.sum()
        if not float(grad @ p) < 0.0:
            # No descent left on this face (rounding): treat it as the face's minimum.
            if at_face_minimum:
                return lam
            at_face_minimum = True
            continue
        neg = F[p[F] < 0.0]
        steps = -lam[neg] / p[neg]
        i = int(np.argmin(steps)) if len(neg) else -1
        step = float(steps[i]) if len(neg) else np.inf
        if ray or step < 1.0:
            if not np.isfinite(step):
                return lam  # a ray with no bound ahead: impossible on the simplex (sum p = 0)
            lam += step * p
            lam[neg[i]] = 0.0
            free[neg[i]] = False
            at_face_minimum = False
        else:
            lam += p
            at_face_minimum = True
        np.maximum(lam, 0.0, out=lam)
        free &= lam > 0.0
        lam /= lam.sum()
    return lam


def _line_search(
    pairs: _PairwiseHinge, C: float, w: np.ndarray, dw: np.ndarray, s: np.ndarray,
    ds: np.ndarray, tol: float, max_eval: int = 40,
) -> float:
    """argmin over t >= 0 of  phi(t) = 1/2||w + t dw||^2 + C hinge(s + t ds)  (OCAS's step).

    phi'(t) = w.dw + t ||dw||^2 - C ds.g(t) is increasing (phi is convex), its last term a step
    function (g from :meth:`_PairwiseHinge.most_violated`). A Newton step from 0 with the
    quadratic's curvature alone lands right of the minimum, which brackets it; regula falsi
    (Illinois) on phi' then shrinks the bracket [lo, hi]. By convexity phi(lo) - min phi <=
    |phi'(lo)| (hi - lo) (and alike for hi), so it stops when the better end is within ``tol``
    of the minimum. scipy's root finders would serve too, but they stop on a bracket width,
    not on this bound, and cannot use the exact Newton start.
    """
    a1, a2 = float(w @ dw), float(dw @ dw)
    if a2 == 0.0:
        return 0.0

    def dphi(t: float) -> float:
        _, g = pairs.most_violated(s + t * ds)
        return a1 + t * a2 - C * float(ds @ g)

    lo, d_lo = 0.0, dphi(0.0)
    if d_lo >= 0.0:
        return 0.0
    hi = -d_lo / a2  # Newton on phi(0)'s piece: phi'(hi) >= 0
    d_hi = dphi(hi)
    fl, fh, side = d_lo, d_hi, 0
    for _ in range(max_eval):
        if d_hi <= 0.0:  # exactly 0 (the root itself), or rounding
            return hi
        if (hi - lo) * min(-d_lo, d_hi) <= tol:
            break
        t = hi - fh * (hi - lo) / (fh - fl)
        if not lo < t < hi:
            t = 0.5 * (lo + hi)
        d = dphi(t)
        if d == 0.0:
            return t
        # Illinois: an end kept twice in a row has its value halved, so that both ends move.
        if d < 0.0:
            lo, d_lo, fl = t, d, d
            if side == -1:
                fh *= 0.5
            side = -1
        else:
            hi, d_hi, fh = t, d, d
            if side == 1:
                fl *= 0.5
            side = 1
    return lo if -d_lo <= d_hi else hi


def _cutting_plane(
    X: np.ndarray, pairs: _PairwiseHinge, C: float, epsilon: float, max_iter: int,
    line_search: bool,
) -> tuple[np.ndarray, float, float, int, int, bool]:
    """1-slack cutting planes for the pairwise hinge; returns (w, objective, lower bound,
    iterations, planes in the working set, converged)."""
    P = pairs.n_pairs
    CP = C * P
    d = X.shape[1]

    def plane(w: np.ndarray) -> tuple[np.ndarray, float, float]:
        s = X @ w
        count, g = pairs.most_violated(s)
        return (X.T @ g) / P, count / P, 0.5 * float(w @ w) + C * float(count - s @ g)

    w_best = np.zeros(d)
    a0, b0, f_best = plane(w_best)
    # Row 0 is the plane xi >= 0 (a = 0, b = 0), never dropped; lam starts on it (w = 0).
    A = np.vstack([np.zeros(d), a0])
    b = np.array([0.0, b0])
    lam = np.array([1.0, 0.0])
    idle = np.zeros(2, dtype=np.int64)
    lower = 0.0
    converged = False
    n_iter = 0
    while n_iter < max_iter:
        n_iter += 1
        lam = _simplex_qp(A, b, CP, lam)
        w_c = CP * (A.T @ lam)
        # The working-set dual's value is a lower bound on the optimum for any feasible lam.
        lower = max(lower, CP * float(lam @ b) - 0.5 * float(w_c @ w_c))
        if line_search:
            dw = w_c - w_best
            s_best = X @ w_best
            t = _line_search(pairs, C, w_best, dw, s_best, X @ dw,
                             tol=_LINE_SEARCH_TOL * epsilon * f_best)
            w_t = w_best + t * dw
            f_t = 0.5 * float(w_t @ w_t) + C * pairs.loss(X @ w_t)
            if f_t < f_best:
                w_best, f_best = w_t, f_t
            w_cut = (1.0 - _OCAS_MU) * w_best + _OCAS_MU * w_c
        else:
            w_cut = w_c
        a_new, b_new, f_cut = plane(w_cut)
        if f_cut < f_best:
            w_best, f_best = w_cut, f_cut
        if f_best - lower <= epsilon * f_best:
            converged = True
            break
        # Drop planes unused for a while (never the xi >= 0 row): the working set stays small.
        idle = np.where(lam > 0.0, 0, idle + 1)
        keep = idle <= _PRUNE_AFTER
        keep[0] = True
        A = np.vstack([A[keep], a_new])
        b = np.append(b[keep], b_new)
        lam = np.append(lam[keep], 0.0)
        idle = np.append(idle[keep], 0)
    return w_best, f_best, lower, n_iter, len(b) - 1, converged


_OCAS_MU = 0.1
"""Where OCAS cuts the next plane: this far from the best point towards the working-set
solution (Franc and Sonnenburg's value)."""
_LINE_SEARCH_TOL = 0.01
"""The line search stops within this fraction of the target gap (epsilon times the objective)."""
_PRUNE_AFTER = 20
"""A plane whose dual weight has been zero for this many iterations leaves the working set."""

LOSSES = ("hinge", "squared_hinge")
"""The pairwise losses Oracle-SVM offers (SVM-rank's hinge first, the default)."""


class OracleSVM(Learner):
    """SVM-rank on labelled candidate sets (pairs within a task), never updated online.

    Parameters
    ----------
    C:
        Weight of the pairwise loss, per pair (LinearSVC's scaling on the pair differences).
    loss:
        ``"hinge"`` (SVM-rank as in Joachims 2006, the default; 1-slack cutting planes) or
        ``"squared_hinge"`` (L-BFGS).
    features:
        ``all`` or one feature group name.
    tol:
        Squared hinge: gradient tolerance of L-BFGS (relative to the objective's scale).
    max_iter:
        Iteration limit: L-BFGS iterations (squared hinge) or cutting-plane iterations (hinge).
    epsilon:
        Hinge: stop when the duality gap is at most ``epsilon`` times the objective (0.001, as
        ``svm_rank_learn -e``; there relative to its own normalisation).
    line_search:
        Hinge: OCAS's line search between the cutting planes (see the module docstring);
        ``False`` runs Joachims's (2006) algorithm as published, which needs far more
        iterations at large C.

    Attributes
    ----------
    w_ : (dim,) the learned weights.
    n_pairs_ : number of training pairs the loss covered.
    objective_ : the final objective value.
    n_iter_ : iterations taken (L-BFGS, or cutting-plane QPs solved).
    n_planes_ : hinge: cutting planes in the final working set (0 for the squared hinge).
    gap_ : hinge: the final duality gap relative to the objective, (objective - lower bound) /
        objective, at most ``epsilon`` when converged (nan for the squared hinge).
    converged_ : whether the solver met its tolerance within ``max_iter`` (a
        ``ConvergenceWarning`` says so when not).
    """

    _base_name = "oracle-svm"
    capabilities = LearnerCapabilities(online=False, fit_on_ratings=True)

    def __init__(
        self,
        C: float = 1.0,
        loss: str = "hinge",
        features: str = "all",
        tol: float = 1e-6,
        max_iter: int = 500,
        epsilon: float = 1e-3,
        line_search: bool = True,
    ):
        self.C = C
        self.loss = loss
        self.features = features
        self.tol = tol
        self.max_iter = max_iter
        self.epsilon = epsilon
        self.line_search = line_search

    def default_name(self) -> str:
        return "oracle-svm" if self.features == "all" else f"oracle-svm:{self.features}"

    def _check_params(self) -> None:
        if self.loss not in LOSSES:
            raise ConfigError(f"OracleSVM: loss must be one of {LOSSES}, got {self.loss!r}")
        for name, lo in (("C", 0.0), ("epsilon", 0.0), ("tol", 0.0)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)
                    and np.isfinite(v) and v > lo):
                raise ConfigError(f"OracleSVM: {name} must be a positive number, got {v!r}")
        if not (isinstance(self.max_iter, (int, np.integer)) and not isinstance(self.max_iter, bool)
                and self.max_iter >= 1):
            raise ConfigError(
                f"OracleSVM: max_iter must be a positive integer, got {self.max_iter!r}")
        if not isinstance(self.line_search, (bool, np.bool_)):
            raise ConfigError(f"OracleSVM: line_search must be True or False, "
                              f"got {self.line_search!r}")

    def fit(self, candidate_sets: Sequence[CandidateSet], ratings=None) -> OracleSVM:
        """Train on every within-task pair of candidates with different ratings."""
        self._check_params()
        candidate_sets = list(candidate_sets)
        if not candidate_sets:
            raise ConfigError("OracleSVM.fit needs at least one candidate set")
        r = check_ratings(candidate_sets, ratings)
        sl = group_slice(self.features)
        X = np.vstack([cs.phi[:, sl] for cs in candidate_sets])
        y = np.concatenate(r)
        groups = np.concatenate([np.full(cs.n, i) for i, cs in enumerate(candidate_sets)])
        pairs = (_PairwiseHinge if self.loss == "hinge" else _PairwiseSquaredHinge)(groups, y)
        if pairs.n_pairs == 0:
            raise ConfigError(
                "OracleSVM.fit: no pair of candidates within a task has different ratings"
            )
        C = float(self.C)
        # One BLAS thread: the vectors are small, and on a loaded machine a threaded BLAS inside
        # L-BFGS-B was seen to run 5-10x slower than one thread.
        with threadpool_limits(limits=1, user_api="blas"):
            if self.loss == "hinge":
                w, obj, lower, n_iter, n_planes, converged = _cutting_plane(
                    X, pairs, C, float(self.epsilon), int(self.max_iter), bool(self.line_search))
                gap = (obj - lower) / obj
            else:
                w, obj, n_iter, converged = self._fit_squared_hinge(X, pairs, C)
                n_planes, gap = 0, float("nan")
        if not converged:
            warnings.warn(
                f"OracleSVM ({self.loss}) stopped at max_iter={self.max_iter} before meeting its "
                f"tolerance" + (f" (relative gap {gap:.2g} > epsilon {self.epsilon})"
                                if self.loss == "hinge" else ""),
                ConvergenceWarning, stacklevel=2)
        self.w_ = np.asarray(w, dtype=np.float64)
        self.n_pairs_ = pairs.n_pairs
        self.objective_ = float(obj)
        self.n_iter_ = int(n_iter)
        self.n_planes_ = int(n_planes)
        self.gap_ = float(gap)
        self.converged_ = bool(converged)
        return self

    def _fit_squared_hinge(
        self, X: np.ndarray, loss_fn: _PairwiseSquaredHinge, C: float
    ) -> tuple[np.ndarray, float, int, bool]:
        def fun(w: np.ndarray) -> tuple[float, np.ndarray]:
            s = X @ w
            loss, g_s = loss_fn(s)
            return 0.5 * float(w @ w) + C * loss, w + C * (X.T @ g_s)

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
        # status 1: the iteration (or evaluation) limit; 0 and 2 are L-BFGS-B's own stops.
        return res.x, float(res.fun), int(res.nit), res.status != 1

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


__all__ = ["LOSSES", "OracleSVM"]
