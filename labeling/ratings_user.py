"""The ratings user: a simulated user whose true scores are the ratings people gave.

With ``coactive study --user ratings --gains-from human`` (or ``human:NAME``) the user that
answers the robot re-ranks by the very ratings that are the study's ground truth, so feedback
and ground truth come from the same people and regret is defined: in rating points (Likert
units), candidates rated the same tie (a top trajectory rated as highly as the best has no
regret). The study hands the ratings to the factory (``capabilities.ratings``): the consensus
rating of every candidate, from :mod:`coactive.reports.study.gains`.

It scores rated trajectories only: zero-G edits (new trajectories nobody rated) have no score,
so a study with this user takes re-rank or alpha feedback (``capabilities.edits`` is false).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from coactive.errors import ConfigError
from coactive.labeling.base import PreferenceModel, UserCapabilities

if TYPE_CHECKING:  # pragma: no cover
    from coactive.datasets.candidates import CandidateSet
    from coactive.simulation.tasks import Task
    from coactive.simulation.trajectory import Trajectory


class RatingsUser(PreferenceModel):
    """s* = the given rating of each trajectory.

    ``ratings``: trajectory id -> rating (a consensus may be fractional); ``ratings_source``:
    whose ratings they are (``human``, ``human:NAME``), recorded in :attr:`labeller_id`.
    """

    name = "ratings"
    capabilities = UserCapabilities(ratings=True, edits=False)

    def __init__(self, ratings: Mapping[str, float] | None = None,
                 ratings_source: str | None = "human") -> None:
        if ratings is None:
            raise ConfigError("the ratings user needs ratings (trajectory id -> rating); a "
                              "study gives them with --gains-from human or human:NAME")
        values = {str(k): float(v) for k, v in dict(ratings).items()}
        bad = [k for k, v in values.items() if not np.isfinite(v)]
        if bad:
            raise ConfigError(f"ratings of {bad[:3]} are not finite")
        self.ratings = values
        self.ratings_source = ratings_source or "human"

    def __repr__(self) -> str:
        return f"RatingsUser({len(self.ratings)} rated, source={self.ratings_source!r})"

    @property
    def labeller_id(self) -> str:
        return f"ratings:{self.ratings_source}"

    def _lookup(self, ids: Sequence[str]) -> np.ndarray:
        missing = [t for t in ids if t not in self.ratings]
        if missing:
            raise ConfigError(f"the ratings user has no rating of {len(missing)} trajectories "
                              f"({', '.join(missing[:3])}{' ...' if len(missing) > 3 else ''}): "
                              f"it scores rated candidates only (no zero-G edits)")
        return np.fromiter((self.ratings[t] for t in ids), np.float64, len(ids))

    def score(self, cs: CandidateSet) -> np.ndarray:
        return self._lookup(cs.trajectory_ids)

    def score_trajectories(
        self,
        task: Task,
        trajectories: Sequence[Trajectory],
        phi: np.ndarray | None = None,
        *,
        time_weights: str | None = None,
        gamma: float = 1.0,
    ) -> np.ndarray:
        if gamma != 1.0:
            raise ConfigError("the ratings user has whole-trajectory ratings only (no myopia)")
        return self._lookup([t.trajectory_id for t in trajectories])


__all__ = ["RatingsUser"]
