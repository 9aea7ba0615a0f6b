"""MMP-online: at every round, a structural SVM on all feedback so far (paper section 5.1).

Each past feedback ybar_i is treated as the optimal trajectory of its candidate set Y_i
(maximum margin planning, Ratliff et al. 2006), and the weights solve

    min_w  1/2 ||w - w0||^2 + C sum_i xi_i
    s.t.   w.phi(ybar_i) >= w.phi(y) + Delta(ybar_i, y) - xi_i   for all y in Y_i u {ybar_i},

with Delta(ybar, y) = ||phi(ybar) - phi(y)||_2 (the paper's closeness of trajectories) and
w0 = 0, or the pre-trained ``initial_weights``. ybar_i itself is one of the labels (Delta 0),
so xi_i >= 0; a zero-G feedback ybar need not be in Y_i.

Which labels: ``constraints`` (an ablation of issue 12; the default is the paper's) makes Y_i
all candidates of the set (``all``), only the trajectory that was shown (``shown``), or the
candidates shown to the user: the learner's own top ``top_k`` of the set at update time, the
re-rank list a user watches, with the shown one always among them (``top-k``).

Solvers (:mod:`coactive.learners._mmp_solver`), both on the same dual and warm-started across
rounds: ``bcfw`` (the default and the reference) is block-coordinate pairwise Frank-Wolfe
(Lacoste-Julien et al., ICML 2013; mass moves from the least to the most violated label of a
block, like SMO, which converges linearly where plain Frank-Wolfe zig-zags), one block per
feedback, every pass over all labels. ``working-set`` takes the same steps on a small working
set of labels per block in a compiled loop, with a full pass over all labels (one product)
to price labels and measure the exact duality gap. In this C-scaled form a block's dual point
(a convex combination of C (phi(ybar_i) - phi(y))) does not depend on how many examples there
are, so when feedback i + 1 arrives every old block stays dual-feasible: the new block starts
at "ybar_i is right" (contributes 0), and a round runs at most ``max_passes`` passes over all
labels (``None``: no cap), stopping early when the duality gap falls below ``tol`` times the
primal. The duality gap bounds the primal sub-optimality, so ``duality_gap_`` says how exact
each round's solve was.

C is chosen in hindsight by the study runner (the paper does so to favour MMP-online): the
learner declares it (``capabilities.hindsight``, grid :data:`C_GRID`), and the study plays it
once per C and keeps the best (:func:`coactive.learners.base.choose_in_hindsight`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from coactive.datasets.candidates import CandidateSet
from coactive.errors import ConfigError
from coactive.learners._mmp_solver import SOLVERS, Blocks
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


CONSTRAINTS: tuple[str, ...] = ("all", "top-k", "shown")
"""Which labels each feedback's margin constraints are against (module docstring)."""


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
        At most this many passes over all labels of all examples per round (bounds a round's
        cost); None: no cap, a round runs until the duality gap is at most ``tol`` of the
        primal (then ``tol`` must be > 0).
    tol:
        Stop a round early when the duality gap is at most ``tol`` times the primal objective.
    solver:
        ``bcfw`` (the reference) or ``working-set`` (module docstring).
    constraints:
        ``all`` candidates of the set, the ``top-k`` of the learner's ranking, or the ``shown``
        trajectory only: the labels each feedback's margin constraints are against.
    top_k:
        With ``constraints="top-k"``, how many of the learner's top candidates (the list the
        user watches) the constraints are against.

    Attributes
    ----------
    w_ : (dim,) weights after the last round.
    n_updates_ : number of feedback examples trained on.
    blocks_ : the examples and their dual weights (:class:`~._mmp_solver.Blocks`).
    duality_gap_ : the duality gap after the last round (>= primal - optimum).
    primal_ : the primal objective after the last round.
    passes_ : passes over all labels the last round took.
    inner_passes_ : working-set passes the last round took (0 for ``bcfw``).
    pretrained_ : True after :meth:`fit_feedback`.
    """

    _base_name = "mmp-online"
    capabilities = LearnerCapabilities(pretrain_from_feedback=True, hindsight={"C": C_GRID})

    def __init__(
        self,
        C: float = 1.0,
        features: str = "all",
        initial_weights=None,
        max_passes: int | None = 10,
        tol: float = 1e-3,
        solver: str = "bcfw",
        constraints: str = "all",
        top_k: int = 5,
    ):
        self.C = C
        self.features = features
        self.initial_weights = initial_weights
        self.max_passes = max_passes
        self.tol = tol
        self.solver = solver
        self.constraints = constraints
        self.top_k = top_k

    def default_name(self) -> str:
        stem = "mmp-online" if self.features == "all" else f"mmp-online:{self.features}"
        pre = self.initial_weights is not None or getattr(self, "pretrained_", False)
        return stem + ("-pretrained" if pre else "")

    def _w0(self) -> np.ndarray:
        sl = group_slice(self.features)
        w0 = resolve_initial_weights(self.initial_weights, sl, "MMPOnline")
        return np.zeros(sl.stop - sl.start) if w0 is None else w0

    def _validate(self) -> None:
        if not (
            isinstance(self.C, (int, float, np.integer, np.floating))
            and not isinstance(self.C, bool)
            and np.isfinite(self.C)
            and self.C > 0
        ):
            raise ConfigError(f"MMPOnline: C must be a positive number, got {self.C!r}")
        if self.max_passes is not None and not (
            isinstance(self.max_passes, (int, np.integer))
            and not isinstance(self.max_passes, bool)
            and self.max_passes >= 1
        ):
            raise ConfigError(
                f"MMPOnline: max_passes must be an integer >= 1 or None, got {self.max_passes!r}"
            )
        if not (isinstance(self.tol, (int, float, np.integer, np.floating)) and self.tol >= 0):
            raise ConfigError(f"MMPOnline: tol must be a number >= 0, got {self.tol!r}")
        if self.max_passes is None and not self.tol > 0:
            raise ConfigError(
                "MMPOnline: max_passes=None runs until the duality gap is at most tol of the "
                f"primal, so tol must be > 0, got {self.tol!r}"
            )
        if self.solver not in SOLVERS:
            raise ConfigError(
                f"MMPOnline: solver must be one of {tuple(SOLVERS)}, got {self.solver!r}"
            )
        if self.constraints not in CONSTRAINTS:
            raise ConfigError(
                f"MMPOnline: constraints must be one of {CONSTRAINTS}, got {self.constraints!r}"
            )
        if not (
            isinstance(self.top_k, (int, np.integer))
            and not isinstance(self.top_k, bool)
            and self.top_k >= 1
        ):
            raise ConfigError(f"MMPOnline: top_k must be an integer >= 1, got {self.top_k!r}")

    @property
    def weights(self) -> np.ndarray:
        """The weights in use now (a copy)."""
        return (self.w_ if hasattr(self, "w_") else self._w0()).copy()

    def score(self, cs: CandidateSet) -> np.ndarray:
        w = self.w_ if hasattr(self, "w_") else self._w0()
        return cs.phi[:, group_slice(self.features)] @ w

    def _labels(self, cs: CandidateSet, shown: int) -> np.ndarray:
        """Indices of the candidates this feedback's constraints are against (before ybar)."""
        if self.constraints == "all":
            return np.arange(cs.n)
        if self.constraints == "shown":
            return np.array([shown])
        # The list the user watched: the learner's own top k now, before it learns; the shown
        # one (normally the top) is always in it.
        top = self.rank(cs)[: int(self.top_k)]
        return top if shown in top else np.append(top, shown)

    def update(self, cs: CandidateSet, shown: int, feedback_phi: np.ndarray) -> MMPOnline:
        self._add_example(cs, shown, feedback_phi)
        self._solve()
        return self

    def _add_example(self, cs: CandidateSet, shown: int, feedback_phi: np.ndarray) -> None:
        """Add one feedback's block without solving (``update`` is this and then a solve; the
        benchmark and tests add many blocks to time or check one cold solve)."""
        shown, fb = check_feedback(cs, shown, feedback_phi)
        if not hasattr(self, "w_"):
            self._validate()
            self.w0_ = self._w0()
            self.w_ = self.w0_.copy()
            self.blocks_ = Blocks(len(self.w0_))
            self.n_updates_ = 0
        sl = group_slice(self.features)
        labels = np.vstack([cs.phi[self._labels(cs, shown), sl], fb[sl][None, :]])
        psi = fb[sl][None, :] - labels
        psi[-1] = 0.0  # ybar itself, exactly
        # The margin (loss) is measured on the learner's own features, the space it ranks in.
        delta = np.linalg.norm(psi, axis=1)
        self.blocks_.add(psi, delta - psi @ self.w0_)
        self.n_updates_ += 1

    def _solve(self) -> None:
        """One round: the chosen solver, warm-started from the previous round (module docstring)."""
        res = SOLVERS[self.solver](
            self.blocks_,
            self.w_ - self.w0_,
            float(self.C),
            float(self.tol),
            None if self.max_passes is None else int(self.max_passes),
        )
        self.w_ = self.w0_ + res.v
        self.primal_ = res.primal
        self.duality_gap_ = res.gap
        self.passes_ = res.passes
        self.inner_passes_ = res.inner_passes

    def slacks(self) -> np.ndarray:
        """(n_updates,) xi_i = max(0, max_y Delta - w.(phi(ybar_i) - phi(y))) at the current w."""
        if not hasattr(self, "w_"):
            return np.zeros(0)
        return self.blocks_.slacks(self.w_ - self.w0_)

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


__all__ = ["CONSTRAINTS", "C_GRID", "MMPOnline"]
