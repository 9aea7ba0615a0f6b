"""Compiled inner loop of MMP-online's working-set solver (numba; see :mod:`._mmp_solver`).

Kept apart so that importing :mod:`coactive.learners` never imports numba: only a learner
built with ``solver="working-set"`` loads this module, on its first solve. The functions are
compiled once per machine and cached next to this file (``cache=True``), so a fresh process
(a Ray worker) loads them from disk instead of compiling again.

No ``fastmath``: sums are taken in a fixed order, so a solve is deterministic on one machine.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True)
def _dot(P: np.ndarray, r: int, v: np.ndarray) -> float:
    """P[r] @ v with four accumulators (a strict left-to-right sum is latency-bound)."""
    d = P.shape[1]
    x0 = 0.0
    x1 = 0.0
    x2 = 0.0
    x3 = 0.0
    j = 0
    while j + 4 <= d:
        x0 += P[r, j] * v[j]
        x1 += P[r, j + 1] * v[j + 1]
        x2 += P[r, j + 2] * v[j + 2]
        x3 += P[r, j + 3] * v[j + 3]
        j += 4
    while j < d:
        x0 += P[r, j] * v[j]
        j += 1
    return (x0 + x1) + (x2 + x3)


@nb.njit(cache=True, nogil=True)
def working_set_pass(
    P: np.ndarray,
    L: np.ndarray,
    A: np.ndarray,
    W: np.ndarray,
    woff: np.ndarray,
    v: np.ndarray,
    C: float,
) -> tuple[float, int]:
    """One pass of pairwise Frank-Wolfe steps over every block, each restricted to its
    working set: block b's labels are the rows ``W[woff[b]:woff[b+1]]`` of P (psi) and L
    (loss), and every row holding dual mass (A > 0) must be among them.

    Per block: the violations ``L - P @ v`` of its working rows, then one pairwise step from
    the least violated label holding mass to the most violated one, with the exact line
    search of the dual (as in the reference solver). ``A`` and ``v`` are updated in place.
    Returns the working-set duality gap measured as the pass went (each block's before its
    step: the usual block-coordinate estimate) and the number of steps taken.
    """
    d = P.shape[1]
    n_blocks = len(woff) - 1
    kmax = 0
    for b in range(n_blocks):
        kmax = max(kmax, woff[b + 1] - woff[b])
    x = np.empty(kmax)
    gap = 0.0
    steps = 0
    for b in range(n_blocks):
        w0 = woff[b]
        k = woff[b + 1] - w0
        si = 0
        ai = -1
        amin = np.inf
        av = 0.0
        for i in range(k):
            r = W[w0 + i]
            x[i] = L[r] - _dot(P, r, v)
            if x[i] > x[si]:
                si = i
            if A[r] > 0.0:
                av += A[r] * x[i]
                if x[i] < amin:
                    amin = x[i]
                    ai = i
        g = C * (x[si] - av)
        if g > 0.0:
            gap += g
        gain = C * (x[si] - amin)
        if ai < 0 or si == ai or gain <= 0.0:
            continue
        s = W[w0 + si]
        a = W[w0 + ai]
        dd = 0.0
        for j in range(d):
            t = C * (P[s, j] - P[a, j])
            dd += t * t
        step = A[a] if dd <= 0.0 else min(A[a], gain / dd)
        # Move dual mass `step` from label a to label s.
        A[a] -= step
        A[s] += step
        cs = step * C
        for j in range(d):
            v[j] += cs * (P[s, j] - P[a, j])
        steps += 1
    return gap, steps


__all__ = ["working_set_pass"]
