"""The Trajectory Preference Perceptron (TPP), the paper's Algorithm 1.

w_O and w_E start at zero (or at given initial weights, the pre-trained variant); after the
user answers the shown trajectory y_t with ybar_t, ``w += phi(x, ybar_t) - phi(x, y_t)``, on the
learner's feature group only (``features`` names a group of :mod:`simulation.feature_layout`
or ``all``). Since the update of [w_O | w_E] on the concatenated vector is the two updates of
Algorithm 1 side by side, one vector ``w_`` holds both.

Scores are ``phi[:, group] @ w``. Before any feedback (w all zero) every score ties, and the
stable ranking is the candidate (planner) order.
"""

from __future__ import annotations

import numpy as np

from datasets.candidates import CandidateSet
from learners.base import Learner, check_feedback, resolve_initial_weights
from simulation.feature_layout import group_slice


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

    def __init__(self, features: str = "all", initial_weights=None):
        self.features = features
        self.initial_weights = initial_weights

    @property
    def name(self) -> str:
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
        w = self.w_ if hasattr(self, "w_") else self._start_weights()
        return cs.phi[:, self._slice()] @ w

    def update(self, cs: CandidateSet, shown: int, feedback_phi: np.ndarray) -> TPP:
        shown, fb = check_feedback(cs, shown, feedback_phi)
        if not hasattr(self, "w_"):
            self.w_ = self._start_weights()
            self.n_updates_ = 0
        sl = self._slice()
        # Algorithm 1: w^(t+1) = w^(t) + phi(x_t, ybar_t) - phi(x_t, y_t), on this group.
        self.w_ += fb[sl] - cs.phi[shown, sl]
        self.n_updates_ += 1
        return self

    def fit_feedback(self, history) -> TPP:
        super().fit_feedback(history)
        self.pretrained_ = True
        return self


__all__ = ["TPP"]
