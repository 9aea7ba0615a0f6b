"""The regret bound TPP inherits from the Preference Perceptron (Shivaswamy and Joachims 2012).

With ||phi(x, y)|| <= R for every trajectory the perceptron can see, a user whose scores are
linear, s* = w* . phi, and feedback that is alpha-informative with slacks xi_t,

    REG_T <= (1 / (alpha T)) sum_{t<=T} xi_t + 2 R ||w*|| / (alpha sqrt(T)).

R bounds the norm of phi itself, not of feature differences: the proof bounds
||w_{T+1}||^2 <= 4 R^2 T through ||phi(ybar) - phi(y)|| <= 2 R, which is where the factor 2
comes from. :func:`measured_R` therefore takes the largest ||phi|| over everything the learner
could be shown or given (the candidate pool, plus any zero-G trajectories).

Only feature differences within one context enter the perceptron's updates, its rankings and
the user's regret, so translating every trajectory of a context by the same vector c_x changes
nothing the algorithm does; the bound then holds with R = max ||phi(x, y) - c_x||. Studies take
c_x = the mean of the context's candidate features (``center``), the tightest cheap choice,
instead of letting an arbitrary feature origin inflate R.
"""

from __future__ import annotations

import numpy as np

from coactive.errors import ConfigError


def regret_bound(
    T: int | None, R: float, norm_w: float, alpha: float, xi: np.ndarray
) -> np.ndarray:
    """The bound at T = 1..len(xi) (or 1..T when ``T`` is given, T <= len(xi)), shape (T,)."""
    xi = np.asarray(xi, dtype=np.float64)
    if xi.ndim != 1 or xi.size == 0:
        raise ConfigError(f"xi must be a non-empty 1-D array, got shape {xi.shape}")
    if np.any(xi < 0) or not np.all(np.isfinite(xi)):
        raise ConfigError("xi must be finite and >= 0")
    if T is None:
        T = xi.size
    if not 1 <= T <= xi.size:
        raise ConfigError(f"T must be in 1..{xi.size} (len(xi)), got {T}")
    if not 0.0 < alpha <= 1.0:
        raise ConfigError(f"alpha must be in (0, 1], got {alpha}")
    if R < 0 or norm_w < 0:
        raise ConfigError(f"R and norm_w must be >= 0, got R={R}, norm_w={norm_w}")
    t = np.arange(1, T + 1, dtype=np.float64)
    return np.cumsum(xi[:T]) / (alpha * t) + 2.0 * R * norm_w / (alpha * np.sqrt(t))


def measured_R(phi: np.ndarray, center: np.ndarray | None = None) -> float:
    """max_i ||phi_i - center|| over the rows of ``phi`` (m, d): the R of the bound, with the
    context's features translated by ``center`` (d,) (see the module; None: no translation)."""
    phi = np.asarray(phi, dtype=np.float64)
    if phi.ndim != 2 or phi.shape[0] == 0:
        raise ConfigError(f"phi must be (m, d) with m >= 1, got {phi.shape}")
    if center is not None:
        c = np.asarray(center, dtype=np.float64)
        if c.shape != (phi.shape[1],):
            raise ConfigError(f"center must be ({phi.shape[1]},), got {c.shape}")
        phi = phi - c
    return float(np.linalg.norm(phi, axis=1).max())


def average_regret(regrets: np.ndarray) -> np.ndarray:
    """REG_T = (1/T) sum_{t<=T} r_t for T = 1..len(regrets)."""
    r = np.asarray(regrets, dtype=np.float64)
    if r.ndim != 1:
        raise ConfigError(f"regrets must be 1-D, got {r.shape}")
    return np.cumsum(r) / np.arange(1, r.size + 1)


__all__ = ["average_regret", "measured_R", "regret_bound"]
