"""Preference judgements from the ``feedback`` table: what each event says beats what.

One :class:`Judgement` per event that compares two trajectories:

- a **re-rank** (``kind`` rerank): the picked trajectory beats the top one shown. The paper's
  MMP-online also treats the pick as better than every candidate of the ranked set; that is
  the learner's reading of a re-rank (its update sees the whole set), not the judgement's. A
  re-rank with nothing better (the pick is the top itself) says nothing and gives no
  judgement.
- a **side-by-side** (``kind`` pairwise): ``better`` -- the shown trajectory beats the other;
  ``worse`` -- the other beats it; ``equal`` -- neither (a judgement with preference 0.5, which
  exports keep and training skips).
- simulated **zero-G** and **alpha** events: the feedback beats the trajectory shown.

:func:`training_records` turns judgements into the records learners pre-train on
(:data:`coactive.learners.base.FeedbackRecord`: candidate set, index shown, phi of the
feedback): a re-rank's record is its task's whole candidate set with the top shown, so TPP
moves by phi(pick) - phi(top) and MMP-online takes the pick as the best of the set; a
side-by-side's record is the pair alone, so every learner learns only that the winner beats the
loser. ``equal`` and nothing-better give no record.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from coactive.labeling.sources import Source, parse_source


@dataclass(frozen=True)
class Judgement:
    """One comparison of two trajectories, as an event stated it."""

    event_id: str
    """The feedback event's id."""
    task_id: str
    """The task both trajectories belong to."""
    kind: str
    """``rerank``, ``pairwise``, ``zerog`` or ``alpha``."""
    source: str
    """``human`` or ``simulated``."""
    labeller: str
    """Who judged (a person's name, or a simulated labeller id)."""
    first: str
    """The trajectory the preference is about (the winner, or the left one when equal)."""
    second: str
    """The trajectory it is compared with."""
    preference: float
    """Probability that ``first`` is preferred to ``second``: 1.0, or 0.5 for ``equal`` (the
    convention of imitation's preference datasets)."""
    created_at: str
    """When, ISO 8601 UTC."""

    @property
    def decisive(self) -> bool:
        """Whether it says which one is better (not ``equal``)."""
        return self.preference != 0.5

    @property
    def source_text(self) -> str:
        """``human:NAME`` for a person, ``simulated`` otherwise."""
        return f"human:{self.labeller}" if self.source == "human" else self.source


def judgements(feedback: pa.Table, source: str | Source | None = None) -> list[Judgement]:
    """The judgements of a ``feedback`` table, in event order (``created_at``, then id);
    ``source`` (``simulated``, ``human``, ``human:NAME``) keeps only that source's."""
    src = None if source is None else parse_source(source)
    cols = {c: feedback.column(c).to_pylist() for c in (
        "event_id", "task_id", "labeller", "source", "kind", "shown_id", "feedback_id",
        "other_id", "preference", "created_at")}
    order = sorted(range(feedback.num_rows), key=lambda i: (cols["created_at"][i],
                                                            cols["event_id"][i]))
    out = []
    for i in order:
        row = {c: v[i] for c, v in cols.items()}
        if src is not None and (row["source"] != src.kind or (
                src.labeller is not None and row["labeller"] != src.labeller)):
            continue
        j = _judgement(row)
        if j is not None:
            out.append(j)
    return out


def _judgement(row: Mapping) -> Judgement | None:
    kind = row["kind"]
    shown, fb, other = row["shown_id"], row["feedback_id"], row["other_id"]
    when = row["created_at"]
    when = when.isoformat() if hasattr(when, "isoformat") else str(when)
    base = dict(event_id=row["event_id"], task_id=row["task_id"], kind=kind,
                source=row["source"], labeller=row["labeller"], created_at=when)
    if kind == "pairwise":
        if other is None:
            return None
        if row["preference"] == "equal":
            return Judgement(first=shown, second=other, preference=0.5, **base)
        loser = other if fb == shown else shown
        return Judgement(first=fb, second=loser, preference=1.0, **base)
    if fb is None or fb == shown:  # nothing better than the top: no comparison
        return None
    return Judgement(first=fb, second=shown, preference=1.0, **base)


def count_events(feedback: pa.Table, source: str | Source | None = None) -> dict[str, int]:
    """How many events of each kind ``source`` made, and how many of them give a training
    record (``<kind>_used``) -- for a report's "how many events of which kind"."""
    src = None if source is None else parse_source(source)
    out: dict[str, int] = {}
    for row in feedback.to_pylist():
        if src is not None and (row["source"] != src.kind or (
                src.labeller is not None and row["labeller"] != src.labeller)):
            continue
        k = row["kind"]
        out[k] = out.get(k, 0) + 1
        j = _judgement(row)
        if j is not None and j.decisive:
            out[f"{k}_used"] = out.get(f"{k}_used", 0) + 1
    return out


def training_records(items: Iterable[Judgement], sets: Mapping[str, object],
                     *, kinds: Sequence[str] | None = None) -> dict[str, list]:
    """task id -> the pre-training records (:data:`coactive.learners.base.FeedbackRecord`) of
    the decisive judgements, in order (module docstring). ``sets``: task id -> its
    :class:`coactive.datasets.candidates.CandidateSet` (scaled as the learners see it);
    judgements of other tasks, or of trajectories not among the candidates, are left out."""
    from coactive.datasets.candidates import CandidateSet

    def subset(cs, idx: np.ndarray):
        trajs = None if cs.trajectories is None else tuple(cs.trajectories[i] for i in idx)
        return CandidateSet(task=cs.task, trajectory_ids=tuple(cs.trajectory_ids[i] for i in idx),
                            phi=cs.phi[idx], trajectories=trajs)

    out: dict[str, list] = {}
    index: dict[str, dict[str, int]] = {}
    for j in items:
        if not j.decisive or (kinds is not None and j.kind not in kinds):
            continue
        cs = sets.get(j.task_id)
        if cs is None:
            continue
        idx = index.setdefault(j.task_id, {t: i for i, t in enumerate(cs.trajectory_ids)})
        win, lose = idx.get(j.first), idx.get(j.second)
        if win is None or lose is None:
            continue
        if j.kind == "pairwise":  # the pair alone: the winner beats the loser, nothing else
            pair = subset(cs, np.array([lose, win]))
            rec = (pair, 0, np.array(pair.phi[1]))
        else:  # the whole ranked set with the top shown (MMP-online: best of the set)
            rec = (cs, lose, np.array(cs.phi[win]))
        out.setdefault(j.task_id, []).append(rec)
    return out


def judgement_dict(j: Judgement) -> dict:
    """A judgement as plain JSON."""
    return {"event_id": j.event_id, "task_id": j.task_id, "kind": j.kind, "source": j.source,
            "labeller": j.labeller, "first": j.first, "second": j.second,
            "preference": j.preference, "created_at": j.created_at}


def from_dict(d: Mapping) -> Judgement:
    return Judgement(**{k: d[k] for k in ("event_id", "task_id", "kind", "source", "labeller",
                                          "first", "second", "preference", "created_at")})


__all__ = ["Judgement", "count_events", "from_dict", "judgement_dict", "judgements",
           "training_records"]
