"""The one interface every learner implements: score, rank, update (and optional batch fit).

Learners follow scikit-learn's estimator conventions (``STYLE.md``): ``__init__`` only stores
hyper-parameters, unchanged; validation happens when data arrives; learned state lives in
attributes ending in ``_`` (so :func:`is_fitted` and :meth:`Learner.clone` can tell it from
hyper-parameters). :class:`Learner` derives from :class:`sklearn.base.BaseEstimator`, which gives
``get_params`` / ``set_params`` / ``repr`` and makes :func:`sklearn.base.clone` work.

The interaction (paper section 3): the robot ranks a task's candidates with :meth:`Learner.rank`
and shows the top one, index ``shown``; the user answers with an improved trajectory whose
features are ``feedback_phi`` (a re-ranked candidate or a zero-G edit, which need not be in the
candidate set); :meth:`Learner.update` takes that step. A learner never learns who gave the
feedback, nor the user's scores.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import ClassVar

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.base import clone as sk_clone

from coactive.datasets.candidates import CandidateSet
from coactive.errors import ConfigError
from coactive.simulation.feature_layout import PHI_DIM

FeedbackRecord = tuple[CandidateSet, int, np.ndarray]
"""One past interaction: (the candidate set ranked, index shown, phi of the feedback (219,))."""


def stable_rank(scores: np.ndarray) -> np.ndarray:
    """Indices best first: descending score, ties broken by candidate index (ascending).

    With all scores equal this is the candidate (planner) order.
    """
    s = np.asarray(scores, dtype=np.float64)
    # argsort of -s with a stable sort keeps equal scores in index order.
    return np.argsort(-s, kind="stable")


def learned_attributes(obj: object) -> list[str]:
    """Names of learned attributes (end in ``_``, not dunder), the scikit-learn convention."""
    return sorted(k for k in vars(obj) if k.endswith("_") and not k.startswith("__"))


def is_fitted(obj: object) -> bool:
    """Whether ``obj`` holds any learned state."""
    return bool(learned_attributes(obj))


def check_feedback(
    cs: CandidateSet, shown: int, feedback_phi: np.ndarray
) -> tuple[int, np.ndarray]:
    """Validate one update's inputs; returns ``(shown, feedback_phi as float64 (219,))``."""
    if not isinstance(shown, (int, np.integer)) or isinstance(shown, bool):
        raise ConfigError(f"shown must be an integer candidate index, got {shown!r}")
    shown = int(shown)
    if not 0 <= shown < cs.n:
        raise ConfigError(f"shown must be in [0, {cs.n}) for task {cs.task_id}, got {shown}")
    fb = np.asarray(feedback_phi, dtype=np.float64)
    if fb.shape != (PHI_DIM,):
        raise ConfigError(f"feedback_phi must be ({PHI_DIM},), got {fb.shape}")
    if not np.all(np.isfinite(fb)):
        raise ConfigError("feedback_phi holds NaN or inf")
    return shown, fb


def check_ratings(candidate_sets: Sequence[CandidateSet], ratings) -> list[np.ndarray]:
    """Validate ratings aligned with ``candidate_sets``: one (n_i,) finite array per set."""
    if ratings is None:
        raise ConfigError("ratings are required: one (n_i,) array per candidate set")
    ratings = list(ratings)
    if len(ratings) != len(candidate_sets):
        raise ConfigError(
            f"need one ratings array per candidate set: {len(candidate_sets)} sets, "
            f"{len(ratings)} arrays"
        )
    out = []
    for cs, r in zip(candidate_sets, ratings, strict=True):
        r = np.asarray(r, dtype=np.float64)
        if r.shape != (cs.n,):
            raise ConfigError(f"ratings of task {cs.task_id} must be ({cs.n},), got {r.shape}")
        if not np.all(np.isfinite(r)):
            raise ConfigError(f"ratings of task {cs.task_id} hold NaN or inf")
        out.append(r)
    return out


@dataclass(frozen=True)
class LearnerCapabilities:
    """What a study runner needs to know about a learner, declared by the learner itself
    (scikit-learn's tags, not names: the runner never tests a learner's name).

    Each learner class sets ``capabilities = LearnerCapabilities(...)``; a plugin's factory may
    carry the attribute too (:mod:`coactive.learners.registry`).
    """

    online: bool = True
    """It learns from each round's feedback. False: it ranks by a fixed per-candidate score,
    which the runner computes once per task (Manual, Geometric, Oracle-SVM)."""
    needs_trajectories: bool = False
    """It scores the candidates' geometry (``CandidateSet.trajectories``), not only phi."""
    pretrain_from_feedback: bool = False
    """It can be pre-trained by replaying other tasks' feedback (:meth:`Learner.fit_feedback`):
    the registry then also offers ``NAME-pretrained``, played after the same interaction on the
    study's training tasks."""
    fit_on_ratings: bool = False
    """It must be fitted on the user's 1-5 ratings of the training tasks (:meth:`Learner.fit`)
    before it can rank (Oracle-SVM)."""
    hindsight: Mapping[str, tuple[float, ...]] = field(
        default_factory=lambda: MappingProxyType({}))
    """Hyper-parameters chosen in hindsight, each with its default grid: the study plays the
    learner once per grid value and keeps the best (MMP-online's C, as the paper does)."""
    regret_bound: bool = False
    """The preference perceptron's regret bound holds for it (reports draw it and check it)."""

    def __post_init__(self) -> None:
        grids = {}
        for param, grid in dict(self.hindsight).items():
            values = tuple(float(v) for v in grid)
            if not values or not all(np.isfinite(values)):
                raise ConfigError(f"hindsight grid of {param!r} must be finite numbers, "
                                  f"got {grid!r}")
            grids[str(param)] = values
        object.__setattr__(self, "hindsight", MappingProxyType(grids))
        if self.fit_on_ratings and self.online:
            raise ConfigError("a learner fitted on ratings that also learns online is not "
                              "supported: declare online=False")

    def as_dict(self) -> dict[str, object]:
        """Plain JSON (for ``study.json`` and ``coactive learners list --json``)."""
        return {"online": self.online, "needs_trajectories": self.needs_trajectories,
                "pretrain_from_feedback": self.pretrain_from_feedback,
                "fit_on_ratings": self.fit_on_ratings,
                "hindsight": {k: list(v) for k, v in self.hindsight.items()},
                "regret_bound": self.regret_bound}


def choose_in_hindsight(
    grid: Iterable[float], run_fn: Callable[[float], float]
) -> tuple[float, dict[float, float]]:
    """Choose a hyper-parameter in hindsight: ``run_fn(value)`` plays the learner with that
    value and returns its figure of merit (higher is better). Returns the best value (the
    smallest among ties) and every value's figure, for the record."""
    results: dict[float, float] = {}
    for v in grid:
        v = float(v)
        if not np.isfinite(v):
            raise ConfigError(f"hindsight grid values must be finite, got {v!r}")
        results[v] = float(run_fn(v))
    if not results:
        raise ConfigError("the hindsight grid is empty")
    best = max(results.values())
    return min(v for v, r in results.items() if r == best), results


class Learner(BaseEstimator, ABC):
    """Ranks a task's candidate trajectories and (for the online learners) learns from feedback."""

    #: Public name stem (see :mod:`coactive.learners.registry`); subclasses refine :attr:`name`.
    _base_name: str = "learner"

    capabilities: ClassVar[LearnerCapabilities] = LearnerCapabilities()
    """What the study runner needs to know about this learner (see :class:`LearnerCapabilities`)."""

    @property
    def name(self) -> str:
        """The public name used in study results (e.g. ``tpp:robot-arm``, ``mmp-online``): the
        registry name it was built under, else the one its hyper-parameters give."""
        return self.__dict__.get("_registered_name") or self.default_name()

    def default_name(self) -> str:
        """The name this learner's class and hyper-parameters give (subclasses refine it)."""
        return self._base_name

    def fit(self, candidate_sets: Sequence[CandidateSet], ratings=None) -> Learner:
        """Batch training on labelled candidate sets. The default does nothing and records nothing.

        Only :class:`coactive.learners.oracle.OracleSVM` learns from ratings; the online learners
        are pre-trained from feedback with :meth:`fit_feedback` instead.
        """
        return self

    @abstractmethod
    def score(self, cs: CandidateSet) -> np.ndarray:
        """(n,) scores of the candidates, higher is better."""

    def rank(self, cs: CandidateSet) -> np.ndarray:
        """(n,) int indices best first; stable: ties are broken by candidate index."""
        return stable_rank(self.score(cs))

    def update(self, cs: CandidateSet, shown: int, feedback_phi: np.ndarray) -> Learner:
        """One online step after the user answered ``shown`` with a trajectory of features
        ``feedback_phi``. The default (learners that never learn) validates and ignores it."""
        check_feedback(cs, shown, feedback_phi)
        return self

    def fit_feedback(self, history: Iterable[FeedbackRecord]) -> Learner:
        """Pre-train from other tasks' feedback: forget any state, then replay ``history``
        through :meth:`update` in order. Online learners mark themselves ``pretrained_``."""
        for k in learned_attributes(self):
            delattr(self, k)
        for cs, shown, fb in history:
            self.update(cs, shown, fb)
        return self

    def clone(self) -> Learner:
        """An unfitted copy with the same hyper-parameters (scikit-learn's ``clone``)."""
        return sk_clone(self)


def resolve_initial_weights(initial_weights, sl: slice, name: str) -> np.ndarray | None:
    """Initial weights for a learner on feature slice ``sl``: a copy as (dim,) float64.

    Accepts the group's own dimension, or the full 219 (then sliced), so weights learned by
    a learner on all features can seed one on a group.
    """
    if initial_weights is None:
        return None
    w = np.array(initial_weights, dtype=np.float64)  # a copy: never alias the parameter
    dim = sl.stop - sl.start
    if w.shape == (PHI_DIM,) and dim != PHI_DIM:
        w = w[sl].copy()
    if w.shape != (dim,):
        raise ConfigError(
            f"{name}: initial_weights must be ({dim},) or ({PHI_DIM},), got {w.shape}"
        )
    if not np.all(np.isfinite(w)):
        raise ConfigError(f"{name}: initial_weights hold NaN or inf")
    return w


__all__ = [
    "FeedbackRecord",
    "Learner",
    "LearnerCapabilities",
    "choose_in_hindsight",
    "check_feedback",
    "check_ratings",
    "is_fitted",
    "learned_attributes",
    "resolve_initial_weights",
    "stable_rank",
]
