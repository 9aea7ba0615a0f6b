"""Hyper-parameters chosen in hindsight over a whole study (the paper's choice of MMP-online's
C, "chosen in hindsight" to favour it).

With study-level selection each grid value of a learner's declared hyper-parameter is played
as cells of their own, written to ``RUN/mmp-grid/C=<value>``; once every cell is done,
:func:`select_in_hindsight` picks one value per learner and setting (user, persona, alpha,
noise, feedback) -- the grid value whose cells have the best mean result over the study's
tasks and seeds (:func:`coactive.reports.study.rounds.hindsight_value`; ties: the smaller
value, :func:`coactive.learners.base.choose_in_hindsight`) -- and copies its rows into the
study's tables.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from coactive.learners.base import choose_in_hindsight
from coactive.reports.study.config import StudyConfig
from coactive.reports.study.rounds import hindsight_value
from coactive.reports.study.tables import (
    KEY_COLUMNS,
    grid_dir,
    read_cells,
    read_rounds,
    read_trace,
    write_selected,
)

SETTING = ("algorithm", "user", "persona", "alpha", "noise", "feedback")
"""What one choice is made for."""


def grid_values(config: StudyConfig) -> tuple[float, ...]:
    """Every grid value any of the study's learners is played with in hindsight."""
    out: list[float] = []
    for a in config.algorithms:
        hind = config.hindsight(a)
        if hind is not None:
            out.extend(v for v in hind[1] if v not in out)
    return tuple(out)


def select_in_hindsight(run: str | Path, config: StudyConfig,
                        realisable: bool) -> dict[str, float]:
    """Choose each hindsight learner's value over the whole study and copy the chosen value's
    rows into the study's tables (one part, rewritten atomically each time, so a resumed study
    re-decides on all its cells). Returns ``{setting: value}``."""
    run = Path(run)
    if config.mmp_c_selection != "study":
        return {}
    per_c: dict[float, tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]] = {}
    values = []
    for c in grid_values(config):
        d = grid_dir(run, c)
        if not (d / "cells").is_dir():
            continue
        cells, rounds, trace = read_cells(d), read_rounds(d), read_trace(d)
        per_c[c] = (cells, rounds, trace)
        for _, grp in rounds.groupby(list(KEY_COLUMNS), dropna=False, sort=False):
            rows = grp.sort_values("round").to_dict("records")
            values.append({**{k: rows[0][k] for k in SETTING}, "C": c,
                           "value": hindsight_value(realisable, rows)})
    if not values:
        return {}
    values_df = pd.DataFrame(values)
    chosen: dict[str, float] = {}
    sel: dict[str, list[pd.DataFrame]] = {"cells": [], "rounds": [], "trace": []}
    for keys, grp in values_df.groupby(list(SETTING), dropna=False, sort=True):
        means = grp.groupby("C")["value"].mean()
        best_c, _ = choose_in_hindsight(means.index, lambda c, m=means: float(m[c]))
        chosen["|".join(str(k) for k in keys)] = best_c
        cells, rounds, trace = per_c[best_c]
        for name, df in (("cells", cells), ("rounds", rounds), ("trace", trace)):
            mask = np.ones(len(df), dtype=bool)
            for col, v in zip(SETTING, keys, strict=True):
                if col in df.columns:
                    mask &= (df[col].isna() if pd.isna(v) else df[col] == v).to_numpy()
            sel[name].append(df[mask])
    write_selected(run, pd.concat(sel["rounds"]), pd.concat(sel["trace"]),
                   pd.concat(sel["cells"]))
    return chosen


__all__ = ["SETTING", "grid_values", "select_in_hindsight"]
