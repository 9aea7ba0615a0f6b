"""Where a study's ground truth comes from: the simulated user's labels, or people's ratings.

``gains_from`` (``--gains-from``) is ``simulated`` (the study's simulated user's 1-5 labels, as
before), ``human`` (the consensus of everyone who rated through the labelling service) or
``human:NAME`` (one person's ratings). With people's ratings:

- **nDCG** is computed from them: the consensus gain of a trajectory is the mean of its
  raters' gains (with linear gains the mean rating; :func:`coactive.learners.metrics.
  rating_gain` for the gain function, applied per rating before the mean). ``consensus``
  ``calibrated`` first removes each labeller's bias and scale, fitted over everything they
  rated (:mod:`coactive.labeling.quality`). A trajectory rated by one person takes that
  person's (calibrated) rating. The service's repeats never count twice.
- **Coverage** is checked before anything runs: every candidate of every test task must be
  rated by the source (and of the training tasks, where a learner fits on the ground truth or
  the ratings user answers on them). A task that is not is refused with a message listing, per
  task, how many candidates are rated and by how many people -- or skipped with
  ``skip_unrated``, and the report lists what was skipped.
- The **ratings user** (``--user ratings``) answers with the same consensus ratings as its
  true scores, so regret is in rating points; any other user still answers the robot (the
  report says which).
- The study records its source, consensus, the agreement between labellers (Krippendorff's
  alpha over the trajectories two or more people rated, with its count), each labeller's bias,
  scale and self-consistency on repeats, and a fingerprint of the ratings used
  (:attr:`PeopleData.summary`, written to ``study.json`` under ``people``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from coactive.errors import DatasetError
from coactive.labeling.sources import Source, parse_source

SINGLE_RATINGS = ("a trajectory rated by one person takes that person's rating as its "
                  "consensus")


@dataclass(frozen=True)
class HumanTruth:
    """People's ratings as a study's ground truth (shipped with the study's context)."""

    source: str
    """``human`` or ``human:NAME``."""
    consensus: str
    """``mean`` or ``calibrated`` (:mod:`coactive.labeling.quality`)."""
    gain: str
    """The gain function applied to each rating before the mean (``linear``, ...)."""
    gains: Mapping[str, np.ndarray]
    """task id -> (n,) consensus gains of the task's candidates, in candidate order."""
    ratings: Mapping[str, float]
    """trajectory id -> consensus rating (the ratings user's s*)."""


@dataclass
class PeopleData:
    """People's ratings and feedback as one study reads them (module docstring)."""

    source: Source
    """Whose ratings are the ground truth."""
    consensus_method: str
    """``mean`` or ``calibrated``."""
    ratings: pd.DataFrame
    """One rating per person and trajectory, of the source (:func:`coactive.labeling.
    sources.human_ratings`)."""
    labels: Any
    """The whole ``labels`` table (for agreement and repeats)."""
    summary: dict[str, Any] = field(default_factory=dict)
    """What the report and ``study.json`` say about the people (module docstring)."""

    @classmethod
    def load(cls, dataset: Any, gains_from: str, consensus: str) -> PeopleData:
        from coactive.labeling.sources import human_ratings, read_labels

        src = parse_source(gains_from, what="gains_from")
        labels = read_labels(dataset.path)
        ratings = human_ratings(labels, src)
        if ratings.empty:
            raise DatasetError(f"gains from {src.text}: the dataset holds no human ratings; "
                               f"rate through `coactive label serve` first")
        return cls(source=src, consensus_method=consensus, ratings=ratings, labels=labels,
                   summary={"gains_from": src.text, "consensus": consensus})

    # -- coverage ---------------------------------------------------------------------------

    def coverage(self, candidates: Mapping[str, Sequence[str]]) -> dict[str, dict[str, int]]:
        """task id -> candidates, how many of them the source rated, and by how many people."""
        out = {}
        for task, ids in candidates.items():
            g = self.ratings[self.ratings["trajectory_id"].isin(list(ids))]
            out[task] = {"candidates": len(ids), "rated": int(g["trajectory_id"].nunique()),
                         "people": int(g["labeller"].nunique())}
        return out

    def check_coverage(self, test: Sequence[str], train_ids: Mapping[str, Sequence[str]],
                       candidates: Mapping[str, Sequence[str]], *, train_needs: bool,
                       skip: bool) -> tuple[list[str], dict[str, tuple[str, ...]]]:
        """The test tasks and training tasks left once coverage is checked (module
        docstring); refuses (:class:`DatasetError`) or skips what is not fully rated."""
        need = set(test) | ({t for ids in train_ids.values() for t in ids} if train_needs
                            else set())
        cov = self.coverage({t: candidates[t] for t in sorted(need)})
        short = {t: c for t, c in cov.items() if c["rated"] < c["candidates"]}
        self.summary["coverage"] = cov
        if short and not skip:
            lines = "; ".join(f"{t}: {c['rated']} of {c['candidates']} candidates rated, by "
                              f"{c['people']} {'person' if c['people'] == 1 else 'people'}"
                              for t, c in short.items())
            raise DatasetError(
                f"gains from {self.source.text}: {len(short)} of the study's tasks are not "
                f"fully rated ({lines}); rate them, or skip them with --skip-unrated")
        kept = [t for t in test if t not in short]
        if not kept:
            raise DatasetError(f"gains from {self.source.text}: none of the study's tasks is "
                               f"fully rated, nothing is left to run (coverage: {cov})")
        trains = {t: tuple(b for b in train_ids.get(t, ()) if not (train_needs and b in short))
                  for t in kept}
        self.summary["skipped_tasks"] = [t for t in test if t in short]
        self.summary["dropped_training_tasks"] = sorted(
            {b for ids in train_ids.values() for b in ids if train_needs and b in short})
        return kept, trains

    # -- the ground truth -------------------------------------------------------------------

    def truth(self, sets: Mapping[str, Any], tasks: Sequence[str], gain: str) -> HumanTruth:
        """The consensus of the source over ``tasks``' candidates (``sets``: task id ->
        CandidateSet), with every labeller's quality in :attr:`summary`."""
        from coactive.labeling.quality import agreement, consensus, self_consistency
        from coactive.labeling.sources import human_ratings, repeat_pairs

        everyone = human_ratings(self.labels, "human")
        effects = None
        if self.consensus_method == "calibrated":
            from coactive.labeling.quality import fit_effects

            effects = fit_effects(everyone)  # over everything each person rated
        ids = {i for t in tasks for i in sets[t].trajectory_ids}
        mine = self.ratings[self.ratings["trajectory_id"].isin(ids)]
        cons = consensus(mine, self.consensus_method, effects)
        # tasks not fully rated here were let through by the coverage check because nothing
        # needs their ground truth (training tasks of a learner that does not fit on it)
        full = [t for t in tasks if all(cons.raters(i) for i in sets[t].trajectory_ids)]
        gains = {t: cons.gains(sets[t].trajectory_ids, gain) for t in full}
        values = {i: cons.rating(i) for t in tasks for i in sets[t].trajectory_ids
                  if cons.raters(i)}
        raters = [cons.raters(i) for i in values]
        consistency = self_consistency(repeat_pairs(self.labels))
        people = {}
        for lab, g in mine.groupby("labeller"):
            c = consistency.get(str(lab), {})
            people[str(lab)] = {
                "n_rated": int(len(g)), "repeats": int(c.get("repeats", 0)),
                "exact_repeat": c.get("exact"), "alpha_repeat": c.get("alpha"),
                **({} if effects is None else {"bias": effects.bias.get(lab),
                                               "scale": effects.scale.get(lab),
                                               "calibrated": effects.calibrated.get(lab)})}
        digest = hashlib.sha1(
            pd.util.hash_pandas_object(mine.sort_values(["labeller", "trajectory_id"])
                                       [["labeller", "trajectory_id", "rating"]],
                                       index=False).to_numpy().tobytes()).hexdigest()[:16]
        self.summary.update({
            "gain": gain, "single_ratings": SINGLE_RATINGS,
            "n_trajectories": len(values), "n_single": int(sum(1 for r in raters if r == 1)),
            "raters_per_trajectory": float(np.mean(raters)) if raters else 0.0,
            "agreement": agreement(mine) if self.source.labeller is None else None,
            "labellers": people, "fingerprint": digest,
        })
        return HumanTruth(source=self.source.text, consensus=self.consensus_method, gain=gain,
                          gains=gains, ratings=values)


def gains_from_people(config: Any) -> bool:
    """Whether ``config``'s ground truth is people's ratings."""
    return parse_source(config.gains_from, what="gains_from").human


__all__ = ["SINGLE_RATINGS", "HumanTruth", "PeopleData", "gains_from_people"]
