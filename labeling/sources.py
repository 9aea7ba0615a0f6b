"""Sources of judgements, and the ratings people gave, as every consumer reads them.

A *source* names who judged: ``simulated`` (the simulated users' labels), ``human`` (everyone
who rated through the labelling service, taken together) or ``human:NAME`` (one person, by
their labeller name). The same three words are accepted wherever a source is asked for (a
study's gains and pre-training, ``coactive users compare --with``, ``users fit --from``), and
teaching sessions record their user as ``human:NAME`` too.

:func:`human_ratings` is the one place that turns the ``labels`` table into people's ratings:
one rating per person and trajectory -- their first, original rating. The service re-shows a
few trajectories a person already rated, unannounced, to measure test-retest agreement
(``repeat`` rows, :func:`repeat_pairs`); those never count as a second rating anywhere.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pyarrow as pa

from coactive.errors import ConfigError, DatasetError

SOURCE_KINDS: tuple[str, ...] = ("simulated", "human")
"""The kinds of source; ``human`` also takes a person, ``human:NAME``."""

RATING_COLUMNS = ("labeller", "task_id", "trajectory_id", "rating", "created_at")


@dataclass(frozen=True)
class Source:
    """Who judged: the simulated users, every person, or one person."""

    kind: str
    """``simulated`` or ``human``."""
    labeller: str | None = None
    """One person's labeller name (``human:NAME``); None: everyone of that kind."""

    def __post_init__(self) -> None:
        if self.kind not in SOURCE_KINDS:
            raise ConfigError(f"a source is simulated, human or human:NAME, got {self.kind!r}")
        if self.labeller is not None and (self.kind != "human" or not self.labeller):
            raise ConfigError(f"only human takes a labeller name (human:NAME), got "
                              f"{self.kind}:{self.labeller}")

    @property
    def text(self) -> str:
        """How it is written: ``simulated``, ``human`` or ``human:NAME``."""
        return self.kind if self.labeller is None else f"{self.kind}:{self.labeller}"

    @property
    def human(self) -> bool:
        return self.kind == "human"

    def __str__(self) -> str:
        return self.text


def parse_source(text: str | Source, *, what: str = "source",
                 allowed: tuple[str, ...] = SOURCE_KINDS) -> Source:
    """``simulated``, ``human`` or ``human:NAME`` as a :class:`Source`; anything else raises
    :class:`ConfigError` naming ``what`` was being parsed."""
    if isinstance(text, Source):
        src = text
    else:
        if not isinstance(text, str) or not text.strip():
            raise ConfigError(f"{what} must be one of {', '.join(allowed)} (or human:NAME), "
                              f"got {text!r}")
        kind, sep, name = text.strip().partition(":")
        if sep and not name:
            raise ConfigError(f"{what} {text!r}: human:NAME needs the labeller's name")
        try:
            src = Source(kind, name if sep else None)
        except ConfigError as exc:
            raise ConfigError(f"{what}: {exc}") from None
    if src.kind not in allowed:
        raise ConfigError(f"{what} must be one of {', '.join(allowed)}"
                          f"{' (or human:NAME)' if 'human' in allowed else ''}, got {src.text!r}")
    return src


def read_labels(dataset_dir: str | os.PathLike[str]) -> pa.Table:
    """The dataset's ``labels`` table as a running (or stopped) labelling service has it: part
    files plus rows still in the service's log."""
    from coactive.labeling.service.store import read_snapshot

    return read_snapshot(Path(dataset_dir), "labels")


def read_feedback(dataset_dir: str | os.PathLike[str]) -> pa.Table:
    """The dataset's ``feedback`` table, as :func:`read_labels` reads ``labels``."""
    from coactive.labeling.service.store import read_snapshot

    return read_snapshot(Path(dataset_dir), "feedback")


def _frame(labels: pa.Table | pd.DataFrame) -> pd.DataFrame:
    df = labels.to_pandas() if isinstance(labels, pa.Table) else labels.copy()
    if "repeat" not in df:
        df["repeat"] = False
    df["repeat"] = df["repeat"].fillna(False).astype(bool)
    return df


def human_ratings(labels: pa.Table | pd.DataFrame, source: str | Source = "human",
                  *, task_ids: list[str] | None = None) -> pd.DataFrame:
    """People's ratings: one row per (labeller, trajectory), their first non-repeat rating,
    columns ``labeller, task_id, trajectory_id, rating, created_at``; ``source`` ``human`` is
    everyone, ``human:NAME`` one person (an unknown name raises :class:`DatasetError` listing
    who rated)."""
    src = parse_source(source, allowed=("human",))
    df = _frame(labels)
    df = df[(df["source"] == "human") & ~df["repeat"]]
    if src.labeller is not None:
        if not (df["labeller"] == src.labeller).any():
            who = sorted(df["labeller"].unique())
            raise DatasetError(f"nobody called {src.labeller!r} rated in this dataset; people "
                               f"who rated: {', '.join(who) if who else 'none'}")
        df = df[df["labeller"] == src.labeller]
    if task_ids is not None:
        df = df[df["task_id"].isin(list(task_ids))]
    df = df.sort_values("created_at", kind="stable")
    df = df.drop_duplicates(["labeller", "trajectory_id"], keep="first")
    out = df.loc[:, list(RATING_COLUMNS)].reset_index(drop=True)
    out["rating"] = out["rating"].astype("float64")
    return out


def labellers(labels: pa.Table | pd.DataFrame) -> list[str]:
    """The people who rated, sorted."""
    df = _frame(labels)
    return sorted(df.loc[df["source"] == "human", "labeller"].unique())


def repeat_pairs(labels: pa.Table | pd.DataFrame) -> pd.DataFrame:
    """Each repeat with the original it repeats: columns ``labeller, task_id, trajectory_id,
    original, repeat`` (ratings), one row per repeat row."""
    df = _frame(labels)
    df = df[df["source"] == "human"].sort_values("created_at", kind="stable")
    first = df[~df["repeat"]].drop_duplicates(["labeller", "trajectory_id"], keep="first")
    rep = df[df["repeat"]].drop(columns=["repeat"])
    m = rep.merge(first[["labeller", "trajectory_id", "rating"]],
                  on=["labeller", "trajectory_id"], suffixes=("_repeat", "_original"))
    out = m.rename(columns={"rating_original": "original", "rating_repeat": "repeat"})
    return out.loc[:, ["labeller", "task_id", "trajectory_id", "original", "repeat"]] \
        .reset_index(drop=True)


__all__ = ["RATING_COLUMNS", "SOURCE_KINDS", "Source", "human_ratings", "labellers",
           "parse_source", "read_feedback", "read_labels", "repeat_pairs"]
