"""The interfaces every labeller implements, simulated or human.

- :class:`PreferenceModel`: a hidden scoring function s*(x, y) over a task's candidates. Only
  simulated users hold one; learners never see it (they see phi and the feedback).
- :class:`FeedbackSource`: anything that answers a ranked list with a
  :class:`~coactive.labeling.feedback.FeedbackEvent` (a simulated user here, the web service for
  people).
- :class:`Labeller`: anything that rates a task's candidates 1-5 (a simulated Likert labeller,
  or a person through the web service).

Also the one normalisation every noise knob uses: scores relative to their spread over the
task's candidates (:func:`spread`, :func:`normalised`), so that "noise 0.1" means a tenth of the
distance between the task's worst and best candidate, whatever the user's units.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from coactive.errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from coactive.datasets.candidates import CandidateSet
    from coactive.labeling.feedback import FeedbackEvent
    from coactive.simulation.tasks import Task
    from coactive.simulation.trajectory import Trajectory


@dataclass(frozen=True)
class UserCapabilities:
    """What a study runner needs to know about a simulated user's preference model, declared by
    the model's class (the runner never tests a user's name; :mod:`coactive.labeling.registry`)."""

    realisable: bool = False
    """s* = w* . phi over the learners' own features: TPP's model is realisable and the regret
    bound can be evaluated exactly. The model then exposes ``norm_w_`` (||w*||)."""
    true_scores: bool = True
    """It gives s* for every candidate, so regret is defined."""
    myopia: bool = False
    """:meth:`PreferenceModel.score_trajectories` accepts ``gamma`` < 1 (per-step scores)."""
    personas: bool = False
    """It is built with a named persona (``--persona``)."""
    seeded: bool = False
    """Its s* depends on the seed it is built with: one user per seed (a linear user's w*)."""
    needs_trajectories: bool = False
    """It judges the candidates' geometry (``CandidateSet.trajectories``), not phi."""
    noise: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    """:class:`~coactive.labeling.feedback.NoiseModel` settings its choices always have on top
    of the study's noise level (for example ``beta`` for a Bradley-Terry chooser)."""
    ratings: bool = False
    """Its s* are a study's ground-truth ratings (people's, ``--gains-from human``), handed to
    its factory as ``ratings=`` (trajectory id -> rating) and ``ratings_source=`` (the source's
    name): feedback and ground truth then come from the same people, and regret is in rating
    points."""
    edits: bool = True
    """It can score trajectories that are not candidates (zero-G edits)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "noise", MappingProxyType(
            {str(k): float(v) for k, v in dict(self.noise).items()}))

    def as_dict(self) -> dict[str, object]:
        return {"realisable": self.realisable, "true_scores": self.true_scores,
                "myopia": self.myopia, "personas": self.personas, "seeded": self.seeded,
                "needs_trajectories": self.needs_trajectories, "noise": dict(self.noise),
                "ratings": self.ratings, "edits": self.edits}


class PreferenceModel(ABC):
    """A user's hidden score s*(x, y): higher is better."""

    name: str = "model"
    """Short name used in labeller ids (``expert``, ``linear``)."""

    capabilities: ClassVar[UserCapabilities] = UserCapabilities()
    """What the study runner needs to know about this user (:class:`UserCapabilities`)."""

    @property
    def supports_myopia(self) -> bool:
        """Whether :meth:`score_trajectories` accepts ``gamma`` < 1 (``capabilities.myopia``)."""
        return self.capabilities.myopia

    @abstractmethod
    def score(self, cs: CandidateSet) -> np.ndarray:
        """(n,) s* of the set's candidates, in the set's order."""

    @abstractmethod
    def score_trajectories(
        self,
        task: Task,
        trajectories: Sequence[Trajectory],
        phi: np.ndarray | None = None,
        *,
        time_weights: str | None = None,
        gamma: float = 1.0,
    ) -> np.ndarray:
        """(m,) s* of trajectories that need not be candidates (a zero-G edit).

        ``phi`` (m, 219) is passed for models that score features; ``gamma`` < 1 asks for the
        myopic score (later waypoints weigh more) where :attr:`supports_myopia` is true.
        """

    def score_myopic(self, cs: CandidateSet, gamma: float) -> np.ndarray:
        """(n,) the score a myopic user perceives: each time step's contribution discounted
        by ``gamma ** (N - 1 - t)``. Only for models with :attr:`supports_myopia`."""
        if gamma == 1.0:
            return self.score(cs)
        if not self.supports_myopia:
            raise ConfigError(
                f"myopia (gamma={gamma}) needs a preference model with per-time-step scores; "
                f"{type(self).__name__} scores whole trajectories only"
            )
        if cs.trajectories is None:
            raise ConfigError(f"task {cs.task_id}: myopic scoring needs the trajectories loaded")
        return self.score_trajectories(cs.task, cs.trajectories, cs.phi, gamma=gamma)

    @property
    def labeller_id(self) -> str:
        """The ``labeller`` column value for labels this model's users produce."""
        return f"sim:{self.name}"


class FeedbackSource(ABC):
    """Answers a ranked list of a task's candidates with one feedback event."""

    @abstractmethod
    def feedback(
        self, cs: CandidateSet, ranking: np.ndarray, rng: np.random.Generator
    ) -> FeedbackEvent:
        """``ranking``: candidate indices, best first (the learner's order)."""


class Labeller(ABC):
    """Rates a task's candidates on a 1-5 Likert scale."""

    @abstractmethod
    def rate(self, cs: CandidateSet) -> np.ndarray:
        """(n,) int8 ratings in 1..5, in the set's order."""


def spread(scores: np.ndarray) -> float:
    """max - min of a task's candidate scores; 1.0 when they are all equal (nothing to tell
    apart, so any noise scale will do). The unit of every noise knob."""
    s = np.asarray(scores, dtype=np.float64)
    if s.ndim != 1 or s.size == 0:
        raise ConfigError(f"scores must be a non-empty 1-D array, got shape {s.shape}")
    r = float(s.max() - s.min())
    return r if r > 1e-12 * max(1.0, float(np.abs(s).max())) else 1.0


def normalised(scores: np.ndarray) -> np.ndarray:
    """Scores mapped affinely to [0, 1] over the task's candidates (worst 0, best 1)."""
    s = np.asarray(scores, dtype=np.float64)
    return (s - s.min()) / spread(s)


__all__ = [
    "FeedbackSource", "Labeller", "PreferenceModel", "UserCapabilities", "normalised", "spread",
]
