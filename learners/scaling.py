"""Per-dimension feature scaling, fitted once on the whole (unlabelled) candidate pool.

phi mixes units (metres, radians, counts, binary indicators); a perceptron's update and an
SVM's margin both depend on them. :class:`FeatureScaler` divides every dimension by its
standard deviation over all candidates of all tasks (no labels or feedback are used, so it is
fair to every learner), with dimensions whose spread is at most ``min_std`` left at scale 1
(constant indicators stay as they are rather than being blown up). It does not centre:
learners score differences of phi within a set, which a constant shift does not change.

The study runner fits one scaler on the pool and applies it to every learner equally, to the
candidate sets (:meth:`FeatureScaler.transform`) and to feedback phi that is not one of the
candidates (a zero-G edit: :meth:`FeatureScaler.transform_phi`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from coactive.datasets.candidates import CandidateSet
from coactive.errors import ConfigError, NotFittedError
from coactive.simulation.feature_layout import PHI_DIM


class FeatureScaler:
    """phi / scale_, with scale_ the per-dimension std over the candidate pool (floored to 1).

    Parameters
    ----------
    min_std:
        Dimensions whose std is at most this keep scale 1.

    Attributes
    ----------
    scale_ : (219,) the divisor of each dimension.
    n_samples_seen_ : candidates the scale was computed from.
    """

    def __init__(self, min_std: float = 1e-6):
        self.min_std = min_std

    def fit(self, candidate_sets: Sequence[CandidateSet]) -> FeatureScaler:
        sets = list(candidate_sets)
        if not sets:
            raise ConfigError("FeatureScaler.fit needs at least one candidate set")
        if not self.min_std >= 0:
            raise ConfigError(f"min_std must be >= 0, got {self.min_std!r}")
        X = np.vstack([cs.phi for cs in sets])
        std = X.std(axis=0)
        self.scale_ = np.where(std > self.min_std, std, 1.0)
        self.n_samples_seen_ = int(X.shape[0])
        return self

    def _scale(self) -> np.ndarray:
        if not hasattr(self, "scale_"):
            raise NotFittedError("FeatureScaler must be fit on the candidate pool before transform")
        return self.scale_

    def transform_phi(self, phi: np.ndarray) -> np.ndarray:
        """Scale a (219,) or (n, 219) feature array (a new array)."""
        p = np.asarray(phi, dtype=np.float64)
        if p.shape[-1:] != (PHI_DIM,) or p.ndim > 2:
            raise ConfigError(f"phi must be ({PHI_DIM},) or (n, {PHI_DIM}), got {p.shape}")
        return p / self._scale()

    def transform(self, cs: CandidateSet) -> CandidateSet:
        """The same candidate set (task, ids, trajectories) with scaled phi."""
        return replace(cs, phi=self.transform_phi(cs.phi))

    def fit_transform(self, candidate_sets: Sequence[CandidateSet]) -> list[CandidateSet]:
        sets = list(candidate_sets)
        self.fit(sets)
        return [self.transform(cs) for cs in sets]


__all__ = ["FeatureScaler"]
