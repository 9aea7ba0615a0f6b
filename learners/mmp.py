"""MMP-online: at every round, a structural SVM on all feedback so far (paper section 5.1).

Each past feedback ybar_i is treated as the optimal trajectory of its candidate set Y_i
(maximum margin planning, Ratliff et al. 2006), and the weights solve

    min_w  1/2 ||w - w0||^2 + C sum_i xi_i
    s.t.   w.phi(ybar_i) >= w.phi(y) + Delta(ybar_i, y) - xi_i   for all y in Y_i u {ybar_i},

with Delta(ybar, y) = ||phi(ybar) - phi(y)||_2 (the paper's closeness of trajectories) and
w0 = 0, or the pre-trained ``initial_weights``. ybar_i itself is one of the labels (Delta 0),
so xi_i >= 0; a zero-G feedback ybar need not be in Y_i.

Solver: block-coordinate Frank-Wolfe on the dual (Lacoste-Julien et al., ICML 2013) with
pairwise steps (mass moves from the least to the most violated label of a block, like SMO; it
converges linearly where plain Frank-Wolfe zig-zags), one block per feedback. In this C-scaled
form a block's dual point (a convex combination of C (phi(ybar_i) - phi(y))) does not depend
on how many examples there are, so when feedback
i + 1 arrives every old block stays dual-feasible: the solver is warm-started from the previous
round's w and blocks, the new block starts at "ybar_i is right" (contributes 0), and a round runs
at most ``max_passes`` passes over the blocks, each pass costing sum_i |Y_i| x dim. A round's
cost therefore grows at most linearly in the number of past feedbacks, and less when the
duality gap falls below ``tol`` (relative) early. The duality gap bounds the primal
sub-optimality, so ``duality_gap_`` says how exact each round's solve was.

C is chosen in hindsight by the study runner (the paper does so to favour MMP-online): the
learner declares it (``capabilities.hindsight``, grid :data:`C_GRID`), and the study plays it
once per C and keeps the best (:func:`coactive.learners.base.choose_in_hindsight`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from coactive.datasets.candidates import CandidateSet
from coactive.errors import ConfigError
from coactive.learners.base import (
    Learner,
    LearnerCapabilities,
    check_feedback,
    choose_in_hindsight,
    resolve_initial_weights,
)
from coactive.simulation.feature_layout import group_slice

C_GRID: tuple[float, ...] = (0.01, 0.1, 1.0, 10.0, 100.0)
"""The grid C is chosen from in hindsight (the study's ``mmp_c_grid`` defaults to it)."""


@dataclass
class _Block:
    """One feedback example: its labels' feature differences and losses, and its dual point."""

    psi: np.ndarray
    """(m, dim) phi(ybar) - phi(y) for every label y (the last row is ybar itself: zeros)."""
    loss: np.ndarray
    """(m,) Delta(ybar, y) - w0.psi(y): the margin each label must be beaten by, net of w0."""
    alpha: np.ndarray
    """(m,) dual weights on the labels, on the simplex (the dual variables divided by C)."""
    v: np.ndarray
    """(dim,) this block's share of v = w - w0: C alpha @ psi."""
    ell: float
    """This block's share of the dual's linear term: C alpha @ loss."""


class MMPOnline(Learner):
    """Online maximum margin planning (a structural SVM retrained every round).

    Parameters
    ----------
    C:
        Slack weight of the structural SVM.
    features:
        ``all`` or one feature group name.
    initial_weights:
        w0 the solution is regularised towards (pre-trained variant); None means 0.
    max_passes:
        At most this many passes over the examples per round (bounds a round's cost).
    tol:
        Stop a round early when the duality gap is at most ``tol`` times the primal objective.

    Attributes
    ----------
    w_ : (dim,) weights after the last round.
    n_updates_ : number of feedback examples trained on.
    duality_gap_ : the duality gap after the last round (>= primal - optimum).
    primal_ : the primal objective after the last round.
    passes_ : passes the last round took.
    pretrained_ : True after :meth:`fit_feedback`.
    """

    _base_name = "mmp-online"
    capabilities = LearnerCapabilities(pretrain_from_feedback=True, hindsight={"C": C_GRID})

    def __init__(
        self,
        C: float = 1.0,
        features: str = "all",
        initial_weights=None,
        max_passes: int = 10,
        tol: float = 1e-3,
    ):
        self.C = C
        self.features = features
        self.initial_weights = initial_weights
        self.max_passes = max_passes
        self.tol = tol

    @property
    def name(self) -> str:
        stem = "mmp-online" if self.features == "all" else f"mmp-online:{self.features}"
        pre = self.initial_weights is not None or getattr(self, "pretrained_", False)
        return stem + ("-pretrained" if pre else "")

    def _w0(self) -> np.ndarray:
        sl = group_slice(self.features)
        w0 = resolve_initial_weights(self.initial_weights, sl, "MMPOnline")
        return np.zeros(sl.stop - sl.start) if w0 is None else w0

    def _validate(self) -> None:
        if not (isinstance(self.C, (int, float)) and np.isfinite(self.C) and self.C > 0):
            raise ConfigError(f"MMPOnline: C must be a positive number, got {self.C!r}")
        if not (isinstance(self.max_passes, (int, np.integer)) and self.max_passes >= 1):
            raise ConfigError(
                f"MMPOnline: max_passes must be an integer >= 1, got {self.max_passes!r}"
            )
        if not (self.tol >= 0):
            raise ConfigError(f"MMPOnline: tol must be >= 0, got {self.tol!r}")

    @property
    def weights(self) -> np.ndarray:
        """The weights in use now (a copy)."""
        return (self.w_ if hasattr(self, "w_") else self._w0()).copy()

    def score(self, cs: CandidateSet) -> np.ndarray:
        w = self.w_ if hasattr(self, "w_") else self._w0()
        return cs.phi[:, group_slice(self.features)] @ w

    def update(self, cs: CandidateSet, shown: int, feedback_phi: np.ndarray) -> MMPOnline:
        shown, fb = check_feedback(cs, shown, feedback_phi)
        if not hasattr(self, "w_"):
            self._validate()
            self.w0_ = self._w0()
            self.w_ = self.w0_.copy()
            self.blocks_: list[_Block] = []
            self.n_updates_ = 0
        sl = group_slice(self.features)
        labels = np.vstack([cs.phi[:, sl], fb[sl][None, :]])
        psi = fb[sl][None, :] - labels
        psi[-1] = 0.0  # ybar itself, exactly
        # The margin (loss) is measured on the learner's own features, the space it ranks in.
        delta = np.linalg.norm(psi, axis=1)
        alpha = np.zeros(len(psi))
        alpha[-1] = 1.0  # "ybar is right": the block starts contributing nothing
        self.blocks_.append(
            _Block(
                psi=psi,
                loss=delta - psi @ self.w0_,
                alpha=alpha,
                v=np.zeros_like(self.w0_),
                ell=0.0,
            )
        )
        self.n_updates_ += 1
        self._solve()
        return self

    def _solve(self) -> None:
        """Warm-started block-coordinate pairwise Frank-Wolfe passes (module docstring)."""
        C = float(self.C)
        v = self.w_ - self.w0_
        passes = 0
        for passes in range(1, int(self.max_passes) + 1):  # noqa: B007 (recorded below)
            gap = hinge = 0.0
            for b in self.blocks_:
                # Loss-augmented argmax: the most violated label of this example ...
                viol = b.loss - b.psi @ v
                s = int(np.argmax(viol))
                hinge += max(float(viol[s]), 0.0)
                # ... and, among labels holding dual mass, the least violated one.
                support = np.flatnonzero(b.alpha > 0.0)
                a = int(support[np.argmin(viol[support])])
                # Frank-Wolfe gap of this block: how far its dual point is from optimal.
                gap += max(C * viol[s] - (b.ell - v @ b.v), 0.0)
                gain = C * (viol[s] - viol[a])
                if s == a or gain <= 0.0:
                    continue
                d = C * (b.psi[s] - b.psi[a])
                dd = float(d @ d)
                step = b.alpha[a] if dd <= 0.0 else min(b.alpha[a], gain / dd)
                # Move dual mass `step` from label a to label s (an SMO-like pair step).
                b.alpha[a] -= step
                b.alpha[s] += step
                v = v + step * d
                b.v = b.v + step * d
                b.ell += step * C * (b.loss[s] - b.loss[a])
            # Gap and hinge are measured as the pass went (the usual BCFW estimate); the final
            # primal and duality gap below are exact.
            primal = 0.5 * float(v @ v) + C * hinge
            if gap <= self.tol * max(primal, 1e-12):
                break
        self.w_ = self.w0_ + v
        hinge = sum(max(float(np.max(b.loss - b.psi @ v)), 0.0) for b in self.blocks_)
        self.primal_ = 0.5 * float(v @ v) + C * hinge
        ell = sum(b.ell for b in self.blocks_)
        self.duality_gap_ = float(self.primal_ - (ell - 0.5 * float(v @ v)))
        self.passes_ = passes

    def slacks(self) -> np.ndarray:
        """(n_updates,) xi_i = max(0, max_y Delta - w.(phi(ybar_i) - phi(y))) at the current w."""
        if not hasattr(self, "w_"):
            return np.zeros(0)
        v = self.w_ - self.w0_
        return np.array([max(0.0, float(np.max(b.loss - b.psi @ v))) for b in self.blocks_])

    def fit_feedback(self, history) -> MMPOnline:
        super().fit_feedback(history)
        self.pretrained_ = True
        return self

    @staticmethod
    def select_C_in_hindsight(
        grid: Iterable[float] | None, run_fn: Callable[[float], float]
    ) -> tuple[float, dict[float, float]]:
        """Choose C in hindsight: ``run_fn(C)`` runs the whole study cell with that C and returns
        its figure of merit (higher is better, e.g. mean nDCG@1 over rounds); ``grid`` None means
        :data:`C_GRID`. Returns the best C (the smallest among ties) and every C's figure, for
        the record."""
        grid = C_GRID if grid is None else tuple(grid)
        bad = [c for c in grid if not (np.isfinite(float(c)) and float(c) > 0)]
        if bad:
            raise ConfigError(f"C grid values must be positive, got {bad[0]!r}")
        return choose_in_hindsight(grid, run_fn)


__all__ = ["C_GRID", "MMPOnline"]
