"""The solvers of MMP-online's per-round structural SVM, and the examples they share.

Both solve the same problem (:mod:`coactive.learners.mmp`) on the same dual: per feedback
example i a block of labels y with psi_iy = phi(ybar_i) - phi(y) and loss l_iy = Delta - w0.psi,
dual weights alpha_i on the simplex, v = w - w0 = C sum_i alpha_i @ psi_i, and

    primal  P(v) = 1/2 ||v||^2 + C sum_i max(0, max_y (l_iy - psi_iy . v))
    dual    D(alpha) = C sum_i alpha_i . l_i - 1/2 ||v||^2,

whose gap P - D = sum_i C (max_y viol_iy - alpha_i . viol_i), viol = l - psi . v, bounds how far
the primal is from its optimum. Each block's last label is ybar itself (psi 0, loss 0), so the
hinge's max(0, .) is the max over the block's labels.

- :func:`solve_bcfw`, the reference (and the default): block-coordinate pairwise Frank-Wolfe
  (Lacoste-Julien et al., ICML 2013), every pass visiting every block and all its labels.
- :func:`solve_working_set`: the same pairwise steps, but restricted to a small working set of
  labels per block (the labels holding dual mass plus, at each full pass, each block's most
  violated label) and run in a compiled loop (:mod:`._mmp_kernels`). One full pass over all
  labels (a single matrix-vector product over every block at once) prices the labels and gives
  the exact duality gap; between two full passes, cheap passes over the working sets only.
  It stops on the exact gap, so it is exact in the reference's sense: the returned gap bounds
  the primal's distance to the optimum. On the benchmark's 400-feedback problem a full pass
  reads 57 MB while a working-set pass reads about 2.5 labels per block; see
  ``reports/benchmarks/bench_learners.py`` for the measured speed and for the routes that
  did not pay (gap sampling, several steps per block visit, a numpy-only loop).

:class:`Blocks` holds the examples once for both: every label's psi in one growing array (so
a full pass is one product), with each block's slice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_MAX_INNER = 1000
"""At most this many working-set passes between two full passes (they usually stop far
earlier, when the working set's gap is a tenth of the gap measured at the full pass)."""
_INNER_FRACTION = 0.1
"""Working-set passes stop when their gap is this fraction of the last full pass's gap."""


@dataclass
class BlockView:
    """One feedback example's slice of :class:`Blocks` (views: writing them writes the store)."""

    psi: np.ndarray
    """(m, dim) phi(ybar) - phi(y) for every label y (the last row is ybar itself: zeros)."""
    loss: np.ndarray
    """(m,) Delta(ybar, y) - w0.psi(y): the margin each label must be beaten by, net of w0."""
    alpha: np.ndarray
    """(m,) dual weights on the labels, on the simplex (the dual variables divided by C)."""
    v: np.ndarray
    """(dim,) this block's share of v = w - w0, C alpha @ psi (kept by the reference solver)."""
    ell: float
    """This block's share of the dual's linear term, C alpha @ loss (reference solver)."""


class Blocks:
    """The feedback examples of one learner: labels of all blocks stacked, with offsets.

    Rows grow by doubling, so adding a block is amortised O(its labels). ``v_blocks`` and
    ``ell`` are the reference solver's per-block shares of v and of the dual's linear term
    (the working-set solver does not need them: its gap comes from the violations).
    """

    def __init__(self, dim: int):
        self.dim = dim
        self._psi = np.zeros((0, dim))
        self._loss = np.zeros(0)
        self._alpha = np.zeros(0)
        self._vb = np.zeros((0, dim))
        self._ell = np.zeros(0)
        self.offsets = [0]
        """Block i's labels are rows offsets[i]:offsets[i+1]."""

    @property
    def n_blocks(self) -> int:
        return len(self.offsets) - 1

    @property
    def n_rows(self) -> int:
        return self.offsets[-1]

    def __len__(self) -> int:
        return self.n_blocks

    @staticmethod
    def _grow(a: np.ndarray, need: int) -> np.ndarray:
        if need <= len(a):
            return a
        out = np.zeros((max(need, 2 * len(a)), *a.shape[1:]))
        out[: len(a)] = a
        return out

    def add(self, psi: np.ndarray, loss: np.ndarray) -> None:
        """Append one block; its dual point starts at "ybar is right" (its last label)."""
        r0, m, n = self.n_rows, len(psi), self.n_blocks
        self._psi = self._grow(self._psi, r0 + m)
        self._loss = self._grow(self._loss, r0 + m)
        self._alpha = self._grow(self._alpha, r0 + m)
        self._vb = self._grow(self._vb, n + 1)
        self._ell = self._grow(self._ell, n + 1)
        self._psi[r0 : r0 + m] = psi
        self._loss[r0 : r0 + m] = loss
        self._alpha[r0 : r0 + m] = 0.0
        self._alpha[r0 + m - 1] = 1.0
        self._vb[n] = 0.0
        self._ell[n] = 0.0
        self.offsets.append(r0 + m)

    # Views of the rows in use (all blocks at once).
    @property
    def psi(self) -> np.ndarray:
        return self._psi[: self.n_rows]

    @property
    def loss(self) -> np.ndarray:
        return self._loss[: self.n_rows]

    @property
    def alpha(self) -> np.ndarray:
        return self._alpha[: self.n_rows]

    @property
    def v_blocks(self) -> np.ndarray:
        return self._vb[: self.n_blocks]

    @property
    def ell(self) -> np.ndarray:
        return self._ell[: self.n_blocks]

    def block(self, i: int) -> BlockView:
        o0, o1 = self.offsets[i], self.offsets[i + 1]
        return BlockView(
            self._psi[o0:o1], self._loss[o0:o1], self._alpha[o0:o1], self._vb[i], self._ell[i]
        )

    def __iter__(self):
        return (self.block(i) for i in range(self.n_blocks))

    def violations(self, v: np.ndarray) -> np.ndarray:
        """(n_rows,) l - psi . v for every label of every block (one product)."""
        return self.loss - self.psi @ v

    def objectives(self, v: np.ndarray, C: float) -> tuple[float, float, np.ndarray]:
        """The exact primal at v, the duality gap at (alpha, v), and the violations."""
        viol = self.violations(v)
        starts = np.asarray(self.offsets[:-1])
        worst = np.maximum.reduceat(viol, starts)
        held = np.add.reduceat(self.alpha * viol, starts)
        vv = 0.5 * float(v @ v)
        primal = vv + C * float(np.maximum(worst, 0.0).sum())
        return primal, C * float((worst - held).sum()), viol

    def slacks(self, v: np.ndarray) -> np.ndarray:
        """(n_blocks,) xi_i = max(0, max_y viol_iy) at v."""
        if self.n_blocks == 0:
            return np.zeros(0)
        worst = np.maximum.reduceat(self.violations(v), np.asarray(self.offsets[:-1]))
        return np.maximum(worst, 0.0)


@dataclass(frozen=True)
class SolveResult:
    """What one round's solve reports."""

    v: np.ndarray
    """(dim,) w - w0 after the solve."""
    primal: float
    """The exact primal objective at v."""
    gap: float
    """The exact duality gap (>= primal - optimum)."""
    passes: int
    """Passes over all labels of all blocks (the reference: every pass; working set: the
    pricing passes, each followed by working-set passes)."""
    inner_passes: int = 0
    """Working-set passes (0 for the reference)."""


def solve_bcfw(
    blocks: Blocks, v: np.ndarray, C: float, tol: float, max_passes: int | None
) -> SolveResult:
    """Warm-started block-coordinate pairwise Frank-Wolfe passes over all labels (the reference).

    With a pass cap, it stops when the gap estimated during a pass is at most ``tol`` times the
    primal estimated alike (the usual BCFW estimate), or at the cap. Without a cap
    (``max_passes=None``) the estimate only proposes stopping: the exact gap must confirm it,
    so that the returned gap is at most ``tol`` times the primal.
    """
    passes = 0
    n_passes = max_passes if max_passes is not None else np.iinfo(np.int64).max
    psi_all, loss_all, alpha_all = blocks.psi, blocks.loss, blocks.alpha
    vb, ellb = blocks.v_blocks, blocks.ell
    spans = list(zip(blocks.offsets[:-1], blocks.offsets[1:], strict=True))
    while passes < n_passes:
        passes += 1
        gap = hinge = 0.0
        moved = False
        for i, (o0, o1) in enumerate(spans):
            psi, loss, alpha = psi_all[o0:o1], loss_all[o0:o1], alpha_all[o0:o1]
            # Loss-augmented argmax: the most violated label of this example ...
            viol = loss - psi @ v
            s = int(np.argmax(viol))
            hinge += max(float(viol[s]), 0.0)
            # ... and, among labels holding dual mass, the least violated one.
            support = np.flatnonzero(alpha > 0.0)
            a = int(support[np.argmin(viol[support])])
            # Frank-Wolfe gap of this block: how far its dual point is from optimal.
            gap += max(C * viol[s] - (ellb[i] - v @ vb[i]), 0.0)
            gain = C * (viol[s] - viol[a])
            if s == a or gain <= 0.0:
                continue
            d = C * (psi[s] - psi[a])
            dd = float(d @ d)
            step = alpha[a] if dd <= 0.0 else min(alpha[a], gain / dd)
            # Move dual mass `step` from label a to label s (an SMO-like pair step).
            alpha[a] -= step
            alpha[s] += step
            moved = True
            v = v + step * d
            vb[i] = vb[i] + step * d
            ellb[i] += step * C * (loss[s] - loss[a])
        # Gap and hinge are measured as the pass went (the usual BCFW estimate); the final
        # primal and duality gap below are exact.
        primal = 0.5 * float(v @ v) + C * hinge
        if gap <= tol * max(primal, 1e-12):
            if max_passes is not None:
                break
            primal, exact, _ = _reference_objectives(blocks, v, C)
            if exact <= tol * max(primal, 1e-12):
                break
        if max_passes is None and not moved:
            break  # nothing moved: more passes would repeat this one (rounding has the last word)
    primal, gap, _ = _reference_objectives(blocks, v, C)
    return SolveResult(v=v, primal=primal, gap=gap, passes=passes)


def _reference_objectives(blocks: Blocks, v: np.ndarray, C: float) -> tuple[float, float, None]:
    """The exact primal and gap as the reference has always computed them (per block, with its
    own shares of the dual's linear term), so that its results stay what they were."""
    hinge = sum(
        max(float(np.max(blocks.loss[o0:o1] - blocks.psi[o0:o1] @ v)), 0.0)
        for o0, o1 in zip(blocks.offsets[:-1], blocks.offsets[1:], strict=True)
    )
    primal = 0.5 * float(v @ v) + C * hinge
    ell = sum(float(e) for e in blocks.ell)
    return primal, float(primal - (ell - 0.5 * float(v @ v))), None


def solve_working_set(
    blocks: Blocks, v: np.ndarray, C: float, tol: float, max_passes: int | None
) -> SolveResult:
    """Warm-started pairwise Frank-Wolfe on working sets of labels (module docstring).

    Each round: a full pass (all labels, one product) gives the exact primal and gap; stop when
    the gap is at most ``tol`` times the primal, or after ``max_passes`` rounds. Otherwise each
    block's working set becomes its labels holding dual mass plus its most violated label, and
    compiled working-set passes run until their gap is a tenth of the full pass's (or half the
    tolerance). The warm start is the dual weights: v is recomputed from them at every full
    pass (the ``v`` passed in is not used), so that the rounding of many small steps does not
    build up in it.
    """
    from coactive.learners._mmp_kernels import working_set_pass

    alpha = blocks.alpha
    starts = np.asarray(blocks.offsets[:-1], dtype=np.int64)
    rows = np.asarray(blocks.offsets, dtype=np.int64)
    n_passes = max_passes if max_passes is not None else np.iinfo(np.int64).max
    passes = inner = 0
    dual = -np.inf
    while True:
        support = np.flatnonzero(alpha > 0.0)
        v = C * (alpha[support] @ blocks.psi[support])
        primal, gap, viol = blocks.objectives(v, C)
        if gap <= tol * max(primal, 1e-12) or passes >= n_passes:
            break
        # Pairwise steps with an exact line search only ever raise the dual: when a round did
        # not, rounding has the last word and more rounds would not help (nor loop forever).
        if primal - gap <= dual:
            break
        dual = primal - gap
        passes += 1
        # Working sets: the support plus each block's most violated label.
        in_ws = alpha > 0.0
        worst = np.maximum.reduceat(viol, starts)
        in_ws[_first_argmax(viol, worst, starts, rows)] = True
        W = np.flatnonzero(in_ws).astype(np.int64)
        woff = np.searchsorted(W, rows).astype(np.int64)
        target = max(_INNER_FRACTION * gap, 0.5 * tol * primal)
        for _ in range(_MAX_INNER):
            ws_gap, steps = working_set_pass(blocks.psi, blocks.loss, alpha, W, woff, v, C)
            inner += 1
            if ws_gap <= target or steps == 0:
                break
    return SolveResult(v=v, primal=primal, gap=gap, passes=passes, inner_passes=inner)


def _first_argmax(
    viol: np.ndarray, worst: np.ndarray, starts: np.ndarray, rows: np.ndarray
) -> np.ndarray:
    """Row index of each block's most violated label (the first among ties)."""
    n = len(viol)
    block_of = np.repeat(np.arange(len(starts)), np.diff(rows))
    hit = np.where(viol == worst[block_of], np.arange(n), n)
    return np.minimum.reduceat(hit, starts)


SOLVERS = {"bcfw": solve_bcfw, "working-set": solve_working_set}
"""The solvers by their ``MMPOnline(solver=...)`` name."""

__all__ = ["SOLVERS", "BlockView", "Blocks", "SolveResult", "solve_bcfw", "solve_working_set"]
