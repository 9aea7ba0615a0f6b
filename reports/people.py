"""The report's section on people: where the ground truth came from and how far to trust it.

:func:`people_blocks` reads what ``RUN/study.json`` recorded under ``people``
(:mod:`coactive.reports.study.gains`, :mod:`coactive.reports.study.pretraining`): the gains'
source and consensus, how single ratings were treated, the agreement between labellers and
each one's bias, scale and self-consistency, skipped tasks, which user answered the robot,
and the people's feedback the pre-trained learners used; and, when the user answered with the
people's own ratings, the regret in rating points.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np


def _f(x: Any, digits: int = 2, sign: bool = False) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "-"
    return f"{x:+.{digits}f}" if sign else f"{x:.{digits}f}"


def people_blocks(study: dict[str, Any], df: Any,
                  label: Callable[[str], str] = str) -> list[tuple[str, Any]]:
    """Report blocks (:func:`coactive.reports.report._render`'s) for a study that used people;
    [] for one that did not."""
    people = study.get("people") or {}
    if not people:
        return []
    blocks: list[tuple[str, Any]] = [("h2", "Ground truth and people")]
    answered = people.get("answered_by") or {}
    if people.get("gains_from"):
        agree = people.get("agreement")
        text = (f"nDCG gains from {people['gains_from']} ({people.get('consensus')} consensus "
                f"of each trajectory's raters; {people.get('gain', 'linear')} gains, the mean "
                f"of the raters' gains). Single ratings: {people.get('single_ratings')}; "
                f"{people.get('n_single', 0)} of {people.get('n_trajectories', 0)} trajectories "
                f"have one, {_f(people.get('raters_per_trajectory'), 1)} raters per trajectory "
                f"on average. Repeats (unannounced re-showings) are not counted.")
        blocks.append(("p", text))
        if agree:
            alpha = "undefined" if agree.get("alpha") is None else f"{agree['alpha']:.3f}"
            blocks.append(("p", f"Agreement between labellers: Krippendorff's alpha (ordinal) "
                                f"{alpha} over the {agree.get('trajectories')} trajectories "
                                f"rated by two or more of {agree.get('people')} people."))
        labs = people.get("labellers") or {}
        if labs:
            calibrated = any("bias" in v for v in labs.values())
            header = ["Labeller", "rated", *(["bias", "scale"] if calibrated else []),
                      "repeats", "same on repeat", "test-retest alpha"]
            rows = [[name, str(v.get("n_rated")),
                     *([_f(v.get("bias"), sign=True), _f(v.get("scale"))] if calibrated
                       else []),
                     str(v.get("repeats", 0)), _f(v.get("exact_repeat")),
                     _f(v.get("alpha_repeat"))] for name, v in sorted(labs.items())]
            note = (" Bias in rating points relative to the average labeller and scale relative "
                    "to the average labeller's spread (fitted over everything each one "
                    "rated), removed before the consensus." if calibrated else "")
            blocks += [("p", "Each labeller's ratings in this study and self-consistency on "
                             "the trajectories shown to them again." + note),
                       ("table", (header, rows))]
        if people.get("skipped_tasks"):
            blocks.append(("p", "Skipped, not all candidates rated (--skip-unrated): "
                                + ", ".join(people["skipped_tasks"]) + "."))
        if people.get("dropped_training_tasks"):
            blocks.append(("p", "Training tasks left out, not all candidates rated: "
                                + ", ".join(people["dropped_training_tasks"]) + "."))
        who = answered.get("label") or answered.get("user") or "?"
        blocks.append(("p", f"The robot's feedback came from: {who}. " + (
            "Its true scores are the same people's ratings, so regret is in rating points "
            "(candidates rated the same tie)." if answered.get("ratings") else
            "A simulated user, not the people whose ratings score the rankings.")))
    pre = people.get("pretraining")
    if pre:
        ev = pre.get("events") or {}
        kinds = sorted(k for k in ev if not k.endswith("_used"))
        used = ", ".join(f"{k} {ev[k]} ({ev.get(k + '_used', 0)} used)" for k in kinds) or "none"
        blocks.append(("p", f"Pre-trained learners replayed {pre.get('source')}'s feedback on "
                            f"their training tasks: {used}; {pre.get('records_total', 0)} "
                            f"records in all (a side-by-side 'equal' and a re-rank with nothing "
                            f"better give none)."))
    if answered.get("ratings") and df is not None and len(df):
        last = df.sort_values("round").groupby(
            ["algorithm", "persona", "task_id", "seed"], dropna=False).tail(1)
        rows = []
        for alg, g in df.groupby("algorithm"):
            fin = last.loc[last["algorithm"] == alg, "avg_regret"].to_numpy(np.float64)
            rows.append([label(alg), _f(float(g["regret"].mean())),
                         _f(float(np.mean(fin))), _f(float(np.mean(g["regret"] == 0.0)))])
        blocks += [("p", "Regret against the people's ratings (rating points): mean per round, "
                         "mean final average regret REG_T over cells, and the share of rounds "
                         "whose top trajectory was rated as highly as the best."),
                   ("table", (["Algorithm", "regret per round", "final REG_T",
                               "rounds without regret"], rows))]
    return blocks


__all__ = ["people_blocks"]
