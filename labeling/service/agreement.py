"""Label counts and inter-rater agreement (Krippendorff's alpha for ordinal data).

Alpha comes from the ``krippendorff`` package (a small, maintained, vectorised
implementation); this module only arranges the ``labels`` table into its reliability matrix
(labellers x trajectories, NaN where a labeller did not rate) with the Likert domain 1..5,
so that the ordinal distances count the unused categories too.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pyarrow as pa

LIKERT = (1, 2, 3, 4, 5)


def reliability_matrix(
    labellers: list[str], units: list[str], ratings: list[int]
) -> tuple[np.ndarray, list[str], list[str]]:
    """(matrix, labeller order, unit order): ``matrix[i, j]`` is labeller i's rating of unit
    j, NaN when missing. A labeller rating a unit twice keeps the last rating."""
    if not (len(labellers) == len(units) == len(ratings)):
        raise ValueError(
            f"labellers, units and ratings must have equal length, got "
            f"{len(labellers)}, {len(units)}, {len(ratings)}"
        )
    who = sorted(set(labellers))
    what = sorted(set(units))
    wi = {w: i for i, w in enumerate(who)}
    ui = {u: j for j, u in enumerate(what)}
    m = np.full((len(who), len(what)), np.nan)
    for lab, unit, r in zip(labellers, units, ratings, strict=True):
        m[wi[lab], ui[unit]] = float(r)
    return m, who, what


def ordinal_alpha(labellers: list[str], units: list[str], ratings: list[int]) -> float | None:
    """Krippendorff's alpha (ordinal, domain 1..5) of these ratings; None when it is undefined
    (no unit rated by two labellers, or every pairable rating the same value)."""
    import krippendorff

    m, _, _ = reliability_matrix(labellers, units, ratings)
    pairable = np.sum(~np.isnan(m), axis=0) >= 2
    if not pairable.any():
        return None
    m = m[:, pairable]
    if len(np.unique(m[~np.isnan(m)])) < 2:
        return None  # no disagreement is possible to measure: alpha is 0/0
    value = float(
        krippendorff.alpha(reliability_data=m, level_of_measurement="ordinal", value_domain=LIKERT)
    )
    return None if math.isnan(value) else value


def table_alpha(labels: pa.Table) -> float | None:
    """:func:`ordinal_alpha` of a ``labels`` table (units are trajectories; repeats, the
    service's unannounced re-showings, are left out: they are not a second labeller)."""
    import pyarrow.compute as pc

    if "repeat" in labels.column_names:
        labels = labels.filter(pc.invert(pc.fill_null(labels.column("repeat"), False)))
    return ordinal_alpha(
        labels.column("labeller").to_pylist(),
        labels.column("trajectory_id").to_pylist(),
        labels.column("rating").to_pylist(),
    )


def _empty_counts(labeller: str, source: str) -> dict[str, Any]:
    return {"labeller": labeller, "source": source, "ratings": 0, "rerank": 0, "pairwise": 0,
            "other_feedback": 0, "rating_sum": 0}


def label_stats(labels: pa.Table, feedback: pa.Table | None = None) -> dict[str, Any]:
    """Counts per labeller and source, and alpha overall and per source, as plain JSON."""
    import pyarrow.compute as pc

    per: dict[tuple[str, str], dict[str, Any]] = {}
    for lab, src, r in zip(
        labels.column("labeller").to_pylist(),
        labels.column("source").to_pylist(),
        labels.column("rating").to_pylist(),
        strict=True,
    ):
        e = per.setdefault((lab, src), _empty_counts(lab, src))
        e["ratings"] += 1
        e["rating_sum"] += int(r)
    if feedback is not None:
        for lab, src, kind in zip(
            feedback.column("labeller").to_pylist(),
            feedback.column("source").to_pylist(),
            feedback.column("kind").to_pylist(),
            strict=True,
        ):
            e = per.setdefault((lab, src), _empty_counts(lab, src))
            e[kind if kind in ("rerank", "pairwise") else "other_feedback"] += 1
    rows = []
    for key in sorted(per):
        e = per[key]
        s = e.pop("rating_sum")
        e["mean_rating"] = round(s / e["ratings"], 4) if e["ratings"] else None
        rows.append(e)
    by_source: dict[str, Any] = {}
    for src in sorted(set(labels.column("source").to_pylist())):
        sub = labels.filter(pc.equal(labels.column("source"), src))
        by_source[src] = {"ratings": sub.num_rows, "alpha_ordinal": table_alpha(sub)}
    return {
        "labellers": rows,
        "sources": by_source,
        "ratings": labels.num_rows,
        "feedback_events": 0 if feedback is None else feedback.num_rows,
        "alpha_ordinal": table_alpha(labels),
    }


__all__ = ["LIKERT", "label_stats", "ordinal_alpha", "reliability_matrix", "table_alpha"]
