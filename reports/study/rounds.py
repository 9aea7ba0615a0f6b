"""One study cell: a learner playing the rounds of :class:`~coactive.reports.study.env.
CoactiveEnv` against the cell's simulated user, and the rows it produces.

Before round 1 a learner that trains on the study's training tasks does so: a pre-trained
learner plays the same interaction on them first (``pretrain_rounds`` per task), or replays
people's feedback on them (``pretrain_from`` human, :mod:`~coactive.reports.study.
pretraining`); a learner
fitted on ratings (Oracle-SVM) is fitted on the user's 1-5 ratings of them. A learner that does
not learn online ranks by a fixed per-candidate score, computed once per task. What each
learner does is decided by its declared capabilities (:mod:`coactive.learners.registry`).

A cell whose learner chooses a hyper-parameter in hindsight is played once per grid value:
with study-level selection each value is a cell of its own (``Cell.c``, chosen later over the
whole study by :mod:`coactive.reports.study.hindsight`); with per-cell selection the best value
for this cell is kept here (:func:`coactive.learners.base.choose_in_hindsight`).
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from coactive.labeling.bound import regret_bound
from coactive.learners.base import Learner, choose_in_hindsight, stable_rank
from coactive.reports.study.context import StudyContext
from coactive.reports.study.env import CoactiveEnv
from coactive.reports.study.grid import Cell


@dataclass(frozen=True)
class CellResult:
    """What one cell produced."""

    rounds: list[dict[str, Any]]
    """Rows of the ``rounds`` table."""
    trace: list[dict[str, Any]]
    """Rows of ``RUN/trace``."""
    summary: dict[str, Any]
    """The cell's ``RUN/cells`` row."""


def hindsight_value(realisable: bool, rounds: Sequence[Mapping[str, Any]]) -> float:
    """What "best in hindsight" maximises: minus the final average regret for a realisable
    user (the regret study), else the mean of nDCG@1 and nDCG@3 over the rounds."""
    if realisable:
        return -float(rounds[-1]["avg_regret"])
    return float(np.mean([(r["ndcg1"] + r["ndcg3"]) / 2 for r in rounds]))


def make_cell_learner(ctx: StudyContext, cell: Cell, value: float | None) -> Learner:
    spec = ctx.learners[cell.algorithm]
    hind = ctx.config.hindsight(cell.algorithm, spec)
    kw = {} if value is None or hind is None else {hind[0]: value}
    return spec.make(**kw)


def _train(learner: Learner, env: CoactiveEnv, cell: Cell, ctx: StudyContext) -> None:
    """What the learner does on the training tasks before round 1 (module docstring)."""
    spec = ctx.learners[cell.algorithm]
    train = [ctx.sets[t] for t in env.train_ids]
    if spec.capabilities.fit_on_ratings:
        learner.fit(train, [ctx.task_gains(cell, env.preference, cs.task_id) for cs in train])
    elif spec.pretrained and ctx.pretraining is not None:
        # people's feedback on the training tasks, replayed (reports.study.pretraining)
        for t in env.train_ids:
            for rcs, shown, fb_phi in ctx.pretraining.get(t, ()):
                learner.update(rcs, shown, fb_phi)
    elif spec.pretrained:
        for tcs in train:
            for _ in range(ctx.config.pretrain_rounds):
                ranking = np.asarray(learner.rank(tcs), dtype=np.int64)
                ev = env.answer_training(tcs, ranking)
                if ev.has_feedback:
                    learner.update(tcs, int(ev.shown_index), np.asarray(ev.feedback_phi))


def play(cell: Cell, ctx: StudyContext, value: float | None) -> CellResult:
    """Play the rounds of ``cell`` with the learner's hindsight hyper-parameter at ``value``."""
    t0 = time.perf_counter()
    cfg = ctx.config
    spec = ctx.learners[cell.algorithm]
    env = CoactiveEnv.for_cell(ctx, cell)
    obs, _ = env.reset(seed=cell.seed)
    learner = make_cell_learner(ctx, cell, value)
    _train(learner, env, cell, ctx)
    # A learner that never learns ranks by a fixed per-candidate score: score each task once
    # (Manual's geometric costs are the expensive part of a cell otherwise).
    static: dict[str, np.ndarray] = {}
    rounds: list[dict[str, Any]] = []
    trace: list[dict[str, Any]] = []
    while obs is not None:
        cs = obs.candidates
        if not spec.capabilities.online:
            if obs.task_id not in static:
                static[obs.task_id] = np.asarray(learner.score(ctx.sets[obs.task_id]),
                                                 dtype=np.float64)
            ranking = np.asarray(stable_rank(static[obs.task_id][obs.indices]), dtype=np.int64)
        else:
            ranking = np.asarray(learner.rank(cs), dtype=np.int64)
        nxt, _, _, _, info = env.step(ranking)
        ev = info["feedback"]
        if ev.has_feedback:
            learner.update(cs, int(ev.shown_index), np.asarray(ev.feedback_phi, dtype=np.float64))
        t = info["round"]
        rounds.append({
            "study": cfg.study, "algorithm": cell.algorithm, "user": cell.user,
            "persona": cell.persona, "alpha": cell.alpha, "noise": cell.noise,
            "feedback": cell.feedback, "task_id": cell.task_id, "activity": cs.task.activity,
            "seed": cell.seed, "round": t, "context_task": info["task_id"],
            "regret": info["regret"],
            "avg_regret": float(np.mean(env.regrets_)),
            "ndcg1": info["ndcg1"], "ndcg3": info["ndcg3"],
            "alpha_achieved": info["alpha_achieved"], "xi": info["xi"], "bound": None,
        })
        trace.append({
            "algorithm": cell.algorithm, "persona": cell.persona, "alpha": cell.alpha,
            "noise": cell.noise, "task_id": cell.task_id, "seed": cell.seed, "round": t,
            "context_task": info["task_id"], "top_trajectory_id": info["top_id"],
            "feedback_kind": str(ev.kind),
            "feedback_id": ev.feedback_id, "satisfied": bool(ev.satisfied),
        })
        obs = nxt
    realisable = ctx.user.capabilities.realisable
    if realisable:
        bound = np.asarray(regret_bound(None, env.R_, env.norm_w, cell.alpha,
                                        np.asarray(env.xis_)), dtype=np.float64)
        for row, b in zip(rounds, bound, strict=True):
            row["bound"] = float(b)
    # the final top trajectory of the cell's (first) task, by the learner after every round
    task = ctx.cell_tasks(cell)[0]
    cs_full = ctx.sets[task]
    final_rank = (stable_rank(static[task]) if task in static
                  else np.asarray(learner.rank(cs_full), dtype=np.int64))
    final_top = int(final_rank[0])
    ratings_full = env.ratings(task)
    counts = env.counts_
    summary = {
        "algorithm": cell.algorithm, "user": cell.user, "persona": cell.persona,
        "alpha": cell.alpha, "noise": cell.noise, "feedback": cell.feedback,
        "task_id": cell.task_id, "seed": cell.seed,
        "activity": cs_full.task.activity if len(ctx.cell_tasks(cell)) == 1 else "mixed",
        "cell": cell.key, "C": value, "rounds_played": len(env.regrets_),
        "satisfied_round": env.satisfied_round_, "n_rerank": counts.get("rerank", 0),
        "n_zerog": counts.get("zerog", 0), "n_alpha": counts.get("alpha", 0),
        "final_top_id": cs_full.trajectory_ids[final_top],
        "self_score": float(ratings_full[final_top]),
        "cross_scores": json.dumps({
            str(p): float(ctx.gains[(p, task)][final_top])
            for p in ctx.persona_names if p != cell.persona and (p, task) in ctx.gains
        }),
        "R": env.R_, "norm_w": env.norm_w, "seconds": time.perf_counter() - t0,
    }
    return CellResult(rounds, trace, summary)


def run_cell(cell: Cell, ctx: StudyContext) -> CellResult:
    """Play one cell. A cell with ``c`` set plays its learner with that hyper-parameter value
    (study-level selection happens once every cell is done); with per-cell selection a learner
    choosing a value in hindsight is played once per grid value and the best is kept."""
    hind = ctx.config.hindsight(cell.algorithm, ctx.learners[cell.algorithm])
    if hind is None or cell.c is not None:
        return play(cell, ctx, cell.c)
    realisable = ctx.user.capabilities.realisable
    played: dict[float, CellResult] = {}

    def run(value: float) -> float:
        played[value] = play(cell, ctx, value)
        return hindsight_value(realisable, played[value].rounds)

    best, _ = choose_in_hindsight(hind[1], run)
    return played[best]


def run_batch(cells: Sequence[Cell], ctx: StudyContext) -> list[CellResult]:
    """Play several cells in order (one Ray task)."""
    return [run_cell(c, ctx) for c in cells]


__all__ = ["CellResult", "hindsight_value", "play", "run_batch", "run_cell"]
