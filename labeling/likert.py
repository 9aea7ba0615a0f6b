"""Simulated Likert labellers: s* turned into ratings 1-5, like the paper's 1300 expert labels.

Ratings are relative to the task, as a person rating a batch of videos of one task would give
them: each candidate's s* is placed within the task's range, then the labeller's own ``bias``
(rating points) and Gaussian ``noise`` (in units of the task's spread, so 0.1 is 0.4 rating
points whatever the user's scale) are
added, and the result is rounded and clipped to 1..5 -- or, with ``thresholds`` (four cut
points, as a persona fitted to a person has them), rated by which cut points it passes.

How s* is placed (``method``):

- ``robust`` (the default): affine from the task's 10th percentile of s* (rating 1, and
  everything worse) to its best (rating 5). A few catastrophic candidates -- a liquid spilled
  by a 90 degree tilt, a knife swung at the customer -- would otherwise stretch a plain
  min-max scale so far that every merely mediocre candidate rates 4 or 5; a person rating the
  batch would call those mediocre ones 2 or 3.
- ``affine``: min-max, worst 1, best 5.
- ``quantile``: by rank within the task (every rating used about equally often).

Each task gets its own generator, ``derive_seed(seed, task_id)``, so a task's ratings do not
depend on which other tasks were labelled or in what order.
"""

from __future__ import annotations

from collections.abc import Iterable
from datetime import UTC, datetime
from typing import TYPE_CHECKING

import numpy as np

from coactive.errors import ConfigError
from coactive.labeling.base import Labeller, PreferenceModel, normalised
from coactive.seeding import derive_seed, np_random

if TYPE_CHECKING:  # pragma: no cover
    import pyarrow as pa

    from coactive.datasets.candidates import CandidateSet

METHODS = ("robust", "affine", "quantile")
ROBUST_LOW_PERCENTILE = 10.0
"""The percentile of a task's s* that the ``robust`` method rates 1."""


class LikertLabeller(Labeller):
    """Rates a task's candidates 1-5 from a preference model's s*."""

    def __init__(
        self,
        user: PreferenceModel,
        bias: float = 0.0,
        noise: float = 0.1,
        seed: int | None = 0,
        *,
        method: str = "robust",
        thresholds=None,
    ) -> None:
        if not isinstance(user, PreferenceModel):
            raise ConfigError(f"user must be a PreferenceModel, got {type(user).__name__}")
        if not (np.isfinite(bias) and np.isfinite(noise) and noise >= 0):
            raise ConfigError(f"bias must be finite and noise finite and >= 0, got {bias}, {noise}")
        if method not in METHODS:
            raise ConfigError(f"method must be one of {METHODS}, got {method!r}")
        if thresholds is not None:
            t = np.asarray(thresholds, dtype=np.float64)
            if t.shape != (4,) or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
                raise ConfigError(f"thresholds must be 4 increasing cut points (1|2, 2|3, 3|4, "
                                  f"4|5), got {thresholds!r}")
            thresholds = tuple(float(x) for x in t)
        self.thresholds = thresholds
        self.user = user
        self.bias = float(bias)
        self.noise = float(noise)
        self.method = method
        _, self.seed_ = np_random(seed)

    def continuous(self, cs: CandidateSet, scores: np.ndarray | None = None) -> np.ndarray:
        """(n,) the noiseless rating in [1, 5] before bias, noise and rounding."""
        s = self.user.score(cs) if scores is None else np.asarray(scores, dtype=np.float64)
        if self.method == "affine":
            u = normalised(s)
        elif self.method == "robust":
            lo, hi = float(np.percentile(s, ROBUST_LOW_PERCENTILE)), float(s.max())
            u = np.clip((s - lo) / (hi - lo), 0.0, 1.0) if hi - lo > 1e-12 else normalised(s)
        else:
            from scipy.stats import rankdata

            u = (rankdata(s, method="average") - 1) / max(s.size - 1, 1)
        return 1.0 + 4.0 * u

    def rate(self, cs: CandidateSet, scores: np.ndarray | None = None) -> np.ndarray:
        rng, _ = np_random(derive_seed(self.seed_, "likert", cs.task_id))
        c = self.continuous(cs, scores) + self.bias
        if self.noise > 0:
            c = c + 4.0 * self.noise * rng.standard_normal(c.shape[0])
        if self.thresholds is not None:
            return (1 + np.searchsorted(self.thresholds, c, side="right")).astype(np.int8)
        return np.clip(np.rint(c), 1, 5).astype(np.int8)


def label_dataset(
    dataset,
    user: str | PreferenceModel = "expert",
    persona: str = "default",
    seed: int = 0,
    *,
    noise: float = 0.1,
    bias: float = 0.0,
    task_ids: Iterable[str] | None = None,
    write: bool = True,
    thresholds=None,
    persona_files: Iterable[str] = (),
) -> pa.Table:
    """Rate every candidate of ``dataset`` (a :class:`coactive.datasets.Dataset`) and append the
    ratings to its ``labels`` table (source ``simulated``); returns the table written.

    ``user``: a registered simulated user's name (``expert`` with ``persona``, ``linear`` with
    w* from ``seed``, or a plugin's; :mod:`coactive.labeling.registry`) or a model. A persona
    that is not built in is looked up in the dataset's ``personas/`` and in ``persona_files``;
    ``thresholds`` are the labeller's cut points (a fitted persona's), None: rounding.
    """
    import pyarrow as pa

    from coactive.datasets.schemas import schema
    from coactive.labeling.registry import spec

    if isinstance(user, str):
        s = spec(user)
        found = (s.resolve_persona(persona, [dataset.path, *persona_files])
                 if s.capabilities.personas else None)
        model = s.make(persona=found, seed=seed)
    else:
        model = user
    caps = model.capabilities
    persona_name = getattr(getattr(model, "persona", None), "name", None) \
        if caps.personas else None
    labeller = model.labeller_id
    lab = LikertLabeller(model, bias=bias, noise=noise, seed=seed, thresholds=thresholds)
    need_traj = caps.needs_trajectories
    now = datetime.now(UTC)
    rows: dict[str, list] = {
        k: []
        for k in (
            "label_id",
            "trajectory_id",
            "task_id",
            "labeller",
            "source",
            "rating",
            "created_at",
            "persona",
            "seed",
            "repeat",
        )
    }
    for cs in dataset.candidate_sets(task_ids, with_trajectories=need_traj):
        ratings = lab.rate(cs)
        for tid, r in zip(cs.trajectory_ids, ratings, strict=True):
            rows["label_id"].append(f"{labeller}/s{seed}/n{noise:g}/b{bias:g}/{tid}")
            rows["trajectory_id"].append(tid)
            rows["task_id"].append(cs.task_id)
            rows["labeller"].append(labeller)
            rows["source"].append("simulated")
            rows["rating"].append(int(r))
            rows["created_at"].append(now)
            rows["persona"].append(persona_name)
            rows["seed"].append(int(seed))
            rows["repeat"].append(False)
    table = pa.Table.from_pydict(rows, schema=schema("labels"))
    if write and table.num_rows:
        dataset.append_labels(table)
    return table


def rating_histogram(ratings: np.ndarray) -> dict[int, int]:
    """Counts of each rating 1..5."""
    r = np.asarray(ratings)
    return {k: int(np.sum(r == k)) for k in range(1, 6)}


__all__ = ["METHODS", "LikertLabeller", "label_dataset", "rating_histogram"]
