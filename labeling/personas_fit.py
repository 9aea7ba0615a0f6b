"""Simulated users checked against people: ``coactive users compare`` and ``users fit``.

**Compare** (:func:`compare_users`). For every registered simulated user whose scores are
its own (not people's ratings) and each of its personas -- built in, or persona files of the
dataset -- how well its s* orders what a person rated: Kendall's tau-b and Spearman's rho
between the user's scores and the person's ratings of a task's rated candidates, per task and
as the mean over tasks with a 95% t interval over tasks; and the agreement of its noiseless
Likert ratings with theirs (Krippendorff's ordinal alpha, the user counted as one more
labeller). The persona with the highest mean tau (rho breaks ties) is the person's *closest
persona*. A user whose s* depends on a seed (the linear user) is drawn once, with seed 0.

**Fit** (:func:`fit_persona`). A persona of the simulated expert fitted to a person's ratings:

- *term weights*: the expert's non-negative scale per cost term (on top of the activity
  weights), by a regularised pairwise logistic loss -- for every two rated candidates of a task
  that the person rated differently, the better-rated one should score higher -- with
  ``scale >= 0`` and a pull towards 1 (the default persona) so that terms the ratings say
  nothing about stay where they were;
- *thresholds* (safe distance, tilt tolerance, surface height, clearance) where that is well
  posed: each is tried on a grid around its default and kept only if it changes the costs of
  the rated candidates, its term carries weight, and it lowers the training loss by more than
  1%; otherwise it stays at the default and the fit says so;
- *the Likert labeller's noise and thresholds*: an ordered-probit fit of the person's ratings
  given the fitted expert's noiseless continuous rating (cut points between 1|2 ... 4|5 and a
  Gaussian noise), with a weak prior on the default cut points (1.5, 2.5, 3.5, 4.5) so that an
  unused rating does not send a cut point away.

The person's rated tasks are split (seeded) into training and held-out tasks; everything is
fitted on the training tasks, and the held-out tasks show whether the fitted persona orders
the person's ratings better than the default persona (mean Kendall tau and Spearman rho).

Too few ratings for either raise :class:`coactive.errors.DatasetError` naming how many are
needed and how many there are; nothing is written then.
"""

from __future__ import annotations

import dataclasses
import io
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from coactive.errors import ConfigError, DatasetError

MIN_PER_TASK = 3
"""Rated candidates a task needs to count (a rank correlation of two is meaningless)."""
MIN_COMPARE_RATINGS = 10
MIN_COMPARE_TASKS = 2
MIN_FIT_RATINGS = 20
MIN_FIT_TASKS = 3
THRESHOLD_FIELDS: tuple[str, ...] = ("safe_distance", "tilt_tolerance_deg", "surface_height",
                                     "clearance")
"""The expert's persona thresholds a fit may move."""
THRESHOLD_GRID: tuple[float, ...] = (0.5, 0.75, 1.0, 1.33, 2.0)
"""Factors of the default tried for each threshold."""
THRESHOLD_TERMS = {"safe_distance": "person", "tilt_tolerance_deg": "tilt",
                   "surface_height": "height", "clearance": "clearance"}
DEFAULT_CUTS = (1.5, 2.5, 3.5, 4.5)

Progress = Callable[[str], None] | None


def _say(progress: Progress, text: str) -> None:
    if progress is not None:
        progress(text)


def mean_ci(values: Sequence[float], level: float = 0.95) -> tuple[float, float, float]:
    """(mean, low, high): the t interval over the finite ``values`` (low = high = mean with
    fewer than two)."""
    from scipy import stats

    x = np.asarray(values, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan, math.nan
    m = float(x.mean())
    if x.size < 2:
        return m, m, m
    h = float(stats.t.ppf(0.5 + level / 2, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
    return m, m - h, m + h


def _rank_corr(scores: np.ndarray, ratings: np.ndarray) -> tuple[float, float]:
    from scipy.stats import kendalltau, spearmanr

    if np.ptp(scores) == 0 or np.ptp(ratings) == 0:
        return math.nan, math.nan
    return float(kendalltau(scores, ratings).statistic), float(spearmanr(scores,
                                                                          ratings).statistic)


# ----------------------------------------------------------------------------- the people


@dataclass(frozen=True)
class Person:
    """Whose ratings are compared or fitted: one person, or everyone's mean."""

    name: str
    """``human:NAME`` or ``human`` (the mean of everyone's ratings)."""
    ratings: pd.DataFrame
    """One row per rated trajectory: ``task_id, trajectory_id, rating`` (a mean for
    ``human``), plus ``labeller`` rows for agreement (every rater of the trajectory)."""
    raw: pd.DataFrame
    """Their ratings as given (one row per labeller and trajectory)."""


def usable_tasks(ratings: pd.DataFrame) -> list[str]:
    """Tasks with at least :data:`MIN_PER_TASK` rated candidates."""
    n = ratings.groupby("task_id")["trajectory_id"].nunique()
    return sorted(n[n >= MIN_PER_TASK].index)


def people(labels: Any, source: str) -> list[Person]:
    """The people ``source`` names: ``human:NAME`` one; ``human`` each person and, with two or
    more, their mean (``human``)."""
    from coactive.labeling.sources import human_ratings, parse_source

    src = parse_source(source, what="--with", allowed=("human",))
    raw = human_ratings(labels, src)
    if raw.empty:
        raise DatasetError("no human ratings in this dataset: rate some through "
                           "`coactive label serve` first")
    out = []
    for lab, g in raw.groupby("labeller"):
        out.append(Person(f"human:{lab}", g[["task_id", "trajectory_id", "rating"]]
                          .reset_index(drop=True), g.reset_index(drop=True)))
    if src.labeller is None and len(out) > 1:
        mean = raw.groupby(["task_id", "trajectory_id"], as_index=False)["rating"].mean()
        out.append(Person("human", mean, raw))
    return out


def check_enough(person: Person, *, ratings: int, tasks: int, what: str) -> list[str]:
    """The person's usable tasks; too few raise :class:`DatasetError` with the counts."""
    usable = usable_tasks(person.ratings)
    n = int(person.ratings["task_id"].isin(usable).sum())
    if n < ratings or len(usable) < tasks:
        raise DatasetError(
            f"{person.name} has {n} usable ratings in {len(usable)} tasks (tasks with at least "
            f"{MIN_PER_TASK} rated candidates; {len(person.ratings)} ratings in all); {what} "
            f"needs at least {ratings} ratings in {tasks} such tasks")
    return usable


# ----------------------------------------------------------------------------- compare


@dataclass(frozen=True)
class Candidate:
    """A simulated user and persona to compare with people."""

    user: str
    """The registered user's name."""
    persona: str | None
    """Its persona (None: a user without personas)."""

    @property
    def label(self) -> str:
        return self.user if self.persona is None else f"{self.user}:{self.persona}"


@dataclass(frozen=True)
class Comparison:
    """How one candidate orders one person's ratings."""

    person: str
    """``human:NAME`` or ``human``."""
    candidate: Candidate
    """The simulated user and persona."""
    tasks: int
    """Tasks the correlations are over."""
    ratings: int
    """Rated candidates in them."""
    tau: tuple[float, float, float]
    """Mean Kendall tau-b over tasks, with the 95% interval over tasks (mean, low, high)."""
    rho: tuple[float, float, float]
    """Mean Spearman rho over tasks, likewise."""
    alpha: float | None
    """Krippendorff's ordinal alpha of its Likert ratings with the person's (None:
    undefined)."""
    per_task: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    """task id -> (tau, rho)."""

    def as_dict(self) -> dict[str, Any]:
        return {"person": self.person, "user": self.candidate.user,
                "persona": self.candidate.persona, "candidate": self.candidate.label,
                "tasks": self.tasks, "n_rated": self.ratings, "tau": list(self.tau),
                "rho": list(self.rho), "alpha": self.alpha,
                "per_task": {t: list(v) for t, v in self.per_task.items()}}


@dataclass(frozen=True)
class CompareResult:
    """Every comparison, each person's closest persona, and what was left out."""

    rows: list[Comparison]
    """One per person and candidate."""
    closest: Mapping[str, Comparison]
    """person -> the comparison with the highest mean tau (rho breaks ties)."""
    skipped: Mapping[str, str] = field(default_factory=dict)
    """Candidates or people left out, with the reason."""


def candidates(search: Sequence[Any] = (), users: Sequence[str] | None = None
               ) -> list[Candidate]:
    """Every registered user whose scores are its own, with each persona it knows (built in
    and the persona files in ``search`` that are its)."""
    from coactive.labeling import registry
    from coactive.labeling.persona_files import persona_files

    out = []
    for spec in registry.specs():
        caps = spec.capabilities
        if (users is not None and spec.name not in users) or caps.ratings \
                or not caps.true_scores:
            continue
        if caps.personas:
            names = list(spec.personas())
            names += [f.name for f in persona_files(search, user=spec.name)
                      if f.name not in names]
            out.extend(Candidate(spec.name, p) for p in names)
        else:
            out.append(Candidate(spec.name, None))
    return out


def _load_sets(dataset_dir: Path, tasks: Sequence[str]):
    from coactive.datasets import Dataset
    from coactive.learners.scaling import FeatureScaler

    sets = Dataset(dataset_dir).candidate_sets(list(tasks), with_trajectories=True)
    scaler = FeatureScaler().fit(sets)  # the scaling a study on these tasks uses
    return {cs.task_id: scaler.transform(cs) for cs in sets}


def compare_users(dataset_dir: str | os.PathLike[str], with_: str = "human", *,
                  search: Sequence[Any] = (), users: Sequence[str] | None = None,
                  progress: Progress = None) -> CompareResult:
    """:func:`compare_users` of the module docstring, for ``with_`` (``human`` or
    ``human:NAME``); ``search`` adds persona files (the dataset's own are always searched)."""
    from coactive.labeling import registry
    from coactive.labeling.likert import LikertLabeller
    from coactive.labeling.service.agreement import ordinal_alpha
    from coactive.labeling.sources import parse_source, read_labels

    dataset_dir = Path(dataset_dir)
    src = parse_source(with_, what="--with", allowed=("human",))
    ppl = people(read_labels(dataset_dir), src.text)
    skipped: dict[str, str] = {}
    usable: dict[str, list[str]] = {}
    for p in ppl:
        try:
            usable[p.name] = check_enough(p, ratings=MIN_COMPARE_RATINGS,
                                          tasks=MIN_COMPARE_TASKS, what="compare")
        except DatasetError as exc:
            if src.labeller is not None:
                raise
            skipped[p.name] = str(exc)
    if not usable:
        raise DatasetError("nobody rated enough to compare: " + "; ".join(skipped.values()))
    tasks = sorted({t for ts in usable.values() for t in ts})
    _say(progress, f"loading {len(tasks)} tasks")
    sets = _load_sets(dataset_dir, tasks)
    search = [dataset_dir, *search]
    rows: list[Comparison] = []
    cands = candidates(search, users)
    for k, cand in enumerate(cands, 1):
        _say(progress, f"[{k}/{len(cands)}] scoring with {cand.label}")
        spec = registry.spec(cand.user)
        try:
            model = spec.make(persona=spec.resolve_persona(cand.persona, search), seed=0)
            scores = {t: np.asarray(model.score(sets[t]), dtype=np.float64) for t in tasks}
            likert = {t: LikertLabeller(model, noise=0.0).rate(sets[t], scores[t])
                      for t in tasks}
        except Exception as exc:  # a plugin's user that cannot score must not stop the rest
            skipped[cand.label] = f"could not score: {type(exc).__name__}: {exc}"
            continue
        for p in ppl:
            if p.name not in usable:
                continue
            rows.append(_compare_one(p, cand, sets, scores, likert, usable[p.name],
                                     ordinal_alpha))
    closest = {}
    for name in usable:
        mine = [r for r in rows if r.person == name and math.isfinite(r.tau[0])]
        if mine:
            closest[name] = max(mine, key=lambda r: (r.tau[0], np.nan_to_num(r.rho[0])))
    return CompareResult(rows=rows, closest=closest, skipped=skipped)


def _compare_one(p: Person, cand: Candidate, sets, scores, likert, tasks, ordinal_alpha
                 ) -> Comparison:
    per_task: dict[str, tuple[float, float]] = {}
    n = 0
    for t in tasks:
        g = p.ratings[p.ratings["task_id"] == t]
        idx = {tid: i for i, tid in enumerate(sets[t].trajectory_ids)}
        g = g[g["trajectory_id"].isin(list(idx))]
        if len(g) < MIN_PER_TASK:
            continue
        at = np.array([idx[x] for x in g["trajectory_id"]])
        per_task[t] = _rank_corr(scores[t][at], g["rating"].to_numpy(np.float64))
        n += len(g)
    taus = [v[0] for v in per_task.values()]
    rhos = [v[1] for v in per_task.values()]
    # alpha: the candidate's Likert ratings as one more labeller beside the person's raters
    raw = p.raw[p.raw["task_id"].isin(list(per_task))]
    sim_units, sim_vals = [], []
    for t in per_task:
        ids = set(raw.loc[raw["task_id"] == t, "trajectory_id"])
        for i, tid in enumerate(sets[t].trajectory_ids):
            if tid in ids:
                sim_units.append(tid)
                sim_vals.append(int(likert[t][i]))
    me = "\x00simulated"  # not a possible labeller name
    alpha = ordinal_alpha([*raw["labeller"].astype(str), *([me] * len(sim_units))],
                          [*raw["trajectory_id"].astype(str), *sim_units],
                          [*(int(round(v)) for v in raw["rating"]), *sim_vals])
    return Comparison(person=p.name, candidate=cand, tasks=len(per_task), ratings=n,
                      tau=mean_ci(taus), rho=mean_ci(rhos), alpha=alpha, per_task=per_task)


def plot_compare(result: CompareResult, path: str | os.PathLike[str]) -> Path:
    """One panel per person: each candidate's mean Kendall tau with its 95% interval, the
    closest in a darker colour (a PNG at ``path``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from coactive.atomic import atomic_write_bytes

    names = list(result.closest)
    fig, axes = plt.subplots(1, max(1, len(names)), figsize=(4.2 * max(1, len(names)), 0.5 +
                             0.28 * max(1, len({r.candidate for r in result.rows}))),
                             squeeze=False)
    for ax, name in zip(axes[0], names, strict=False):
        mine = sorted([r for r in result.rows if r.person == name], key=lambda r: r.tau[0])
        y = np.arange(len(mine))
        m = np.array([r.tau[0] for r in mine])
        lo = m - np.array([r.tau[1] for r in mine])
        hi = np.array([r.tau[2] for r in mine]) - m
        best = result.closest[name].candidate
        colors = ["#224488" if r.candidate == best else "#99aacc" for r in mine]
        ax.barh(y, m, xerr=[lo, hi], color=colors, ecolor="#555555", capsize=2)
        ax.set_yticks(y, [r.candidate.label for r in mine], fontsize=8)
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlim(-1, 1)
        ax.set_title(f"{name}: closest {best.label}", fontsize=9)
        ax.set_xlabel("Kendall tau with their ratings (mean over tasks, 95% CI)", fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(Path(path), buf.getvalue())
    return Path(path)


# ----------------------------------------------------------------------------- fit


@dataclass(frozen=True)
class FitResult:
    """A fitted persona and how well it predicts the person."""

    persona_file: Any
    """The :class:`coactive.labeling.persona_files.PersonaFile` (not yet written)."""
    train_tasks: tuple[str, ...]
    """Tasks it was fitted on."""
    held_out_tasks: tuple[str, ...]
    """Tasks it was checked on."""
    held_out: Mapping[str, Mapping[str, float]]
    """``fitted`` and ``default`` -> mean ``tau`` and ``rho`` over the held-out tasks."""
    thresholds: Mapping[str, str]
    """Per threshold: ``fitted`` (moved), ``kept`` (tried, no better) or why not posed."""


def _weighted_costs(expert, cs) -> np.ndarray:
    from coactive.labeling.preferences import ACTIVITY_WEIGHTS, TERMS

    costs = expert.costs(cs.task, cs.trajectories)
    return costs * np.array([ACTIVITY_WEIGHTS[cs.task.activity][t] for t in TERMS])[None, :]


def _pairs(X: Mapping[str, np.ndarray], rated: Mapping[str, tuple[np.ndarray, np.ndarray]]
           ) -> np.ndarray:
    """(n_pairs, terms): X[worse] - X[better] for every two rated candidates of a task rated
    differently (then s(better) - s(worse) = scale . row)."""
    rows = []
    for t, (idx, r) in rated.items():
        x = X[t][idx]
        hi, lo = np.nonzero(r[:, None] > r[None, :])
        if hi.size:
            rows.append(x[lo] - x[hi])
    return np.vstack(rows) if rows else np.zeros((0, X[next(iter(X))].shape[1]))


def _fit_scale(D: np.ndarray, prior: np.ndarray, lam: float = 0.05
               ) -> tuple[np.ndarray, float]:
    """Non-negative scale minimising the mean pairwise logistic loss + lam/2 ||scale -
    prior||^2 (with rows of D normalised by the typical cost size)."""
    from scipy.optimize import minimize

    if D.shape[0] == 0:
        return prior.copy(), 0.0

    def f(w):
        m = D @ w
        loss = np.logaddexp(0.0, -m)
        sig = np.exp(-np.logaddexp(0.0, m))  # sigmoid(-m)
        g = -(D * sig[:, None]).mean(axis=0) + lam * (w - prior)
        return float(loss.mean() + 0.5 * lam * np.sum((w - prior) ** 2)), g

    res = minimize(f, prior.copy(), jac=True, method="L-BFGS-B",
                   bounds=[(0.0, None)] * D.shape[1])
    return np.maximum(res.x, 0.0), float(res.fun)


def _ordered_probit(c: np.ndarray, r: np.ndarray) -> tuple[tuple[float, ...], float]:
    """Cut points and noise sd (rating points) of ratings ``r`` given continuous ``c``."""
    from scipy.optimize import minimize
    from scipy.stats import norm

    r = np.clip(np.rint(r).astype(int), 1, 5)
    prior = np.array(DEFAULT_CUTS)

    def unpack(x):
        cuts = x[0] + np.concatenate([[0.0], np.cumsum(np.exp(x[1:4]))])
        return cuts, float(np.exp(x[4]))

    def nll(x):
        cuts, sd = unpack(x)
        lo = np.concatenate([[-np.inf], cuts])[r - 1]
        hi = np.concatenate([cuts, [np.inf]])[r - 1]
        p = norm.cdf((hi - c) / sd) - norm.cdf((lo - c) / sd)
        return float(-np.sum(np.log(np.maximum(p, 1e-12))) + 0.5 * np.sum((cuts - prior) ** 2))

    x0 = np.array([1.5, 0.0, 0.0, 0.0, math.log(0.4)])
    res = minimize(nll, x0, method="Nelder-Mead", options={"maxiter": 4000, "xatol": 1e-6,
                                                           "fatol": 1e-8})
    cuts, sd = unpack(res.x)
    return tuple(float(v) for v in cuts), sd


def fit_persona(dataset_dir: str | os.PathLike[str], source: str, name: str, *,
                held_out: float = 0.3, seed: int = 0, progress: Progress = None) -> FitResult:
    """Fit a persona of the simulated expert to ``source``'s ratings (module docstring);
    nothing is written (:func:`coactive.labeling.persona_files.save_persona` does that)."""
    from coactive import __version__
    from coactive.labeling.persona_files import LikertProfile, PersonaFile, check_name
    from coactive.labeling.preferences import PERSONAS, TERMS, ExpertUser, Persona
    from coactive.labeling.sources import parse_source, read_labels
    from coactive.seeding import np_random

    check_name(name)
    if name in PERSONAS:
        raise ConfigError(f"{name!r} is a built-in persona; choose another --name")
    if not 0.0 <= held_out < 1.0:
        raise ConfigError(f"--held-out must be in [0, 1), got {held_out}")
    dataset_dir = Path(dataset_dir)
    src = parse_source(source, what="--from", allowed=("human",))
    ppl = people(read_labels(dataset_dir), src.text)
    # human:NAME: that person; human: everyone's mean (one person alone: them)
    person = ppl[0] if len(ppl) == 1 else next(p for p in ppl if p.name == src.text)
    tasks = check_enough(person, ratings=MIN_FIT_RATINGS, tasks=MIN_FIT_TASKS, what="fit")
    rng, _ = np_random(seed)
    order = list(rng.permutation(tasks))
    n_held = 0 if held_out == 0 else max(1, round(held_out * len(tasks)))
    n_held = min(n_held, len(tasks) - 2)
    held, train = sorted(order[:n_held]), sorted(order[n_held:])
    _say(progress, f"{person.name}: {len(person.ratings)} ratings; fitting on {len(train)} "
                   f"tasks, checking on {len(held)}")
    sets = _load_sets(dataset_dir, tasks)
    rated: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for t in tasks:
        g = person.ratings[person.ratings["task_id"] == t]
        idx = {tid: i for i, tid in enumerate(sets[t].trajectory_ids)}
        g = g[g["trajectory_id"].isin(list(idx))]
        rated[t] = (np.array([idx[x] for x in g["trajectory_id"]], dtype=np.int64),
                    g["rating"].to_numpy(np.float64))
    base = Persona(name)
    prior = np.ones(len(TERMS))

    def costs_for(p: Persona) -> dict[str, np.ndarray]:
        expert = ExpertUser(p)
        return {t: _weighted_costs(expert, sets[t]) for t in train}

    X = costs_for(base)
    scale, loss = _fit_scale(_pairs(X, {t: rated[t] for t in train}), prior)
    notes: dict[str, str] = {}
    persona = dataclasses.replace(base, scale=dict(zip(TERMS, scale.tolist(), strict=True)))
    for k, fname in enumerate(THRESHOLD_FIELDS, 1):
        _say(progress, f"[{k}/{len(THRESHOLD_FIELDS)}] threshold {fname}")
        term = TERMS.index(THRESHOLD_TERMS[fname])
        default = getattr(base, fname)
        best = (loss, getattr(persona, fname), scale, X)
        moved_costs = False
        for factor in THRESHOLD_GRID:
            v = default * factor
            if v == getattr(persona, fname):
                continue
            trial = dataclasses.replace(persona, **{fname: v})
            Xt = costs_for(trial)
            if any(np.max(np.abs(Xt[t] - X[t])) > 1e-9 for t in train):
                moved_costs = True
            s_t, l_t = _fit_scale(_pairs(Xt, {t: rated[t] for t in train}), prior)
            if l_t < best[0] * 0.99 and s_t[term] > 0.05:
                best = (l_t, v, s_t, Xt)
        if not moved_costs:
            notes[fname] = "not posed: it changes no rated candidate's cost"
        elif best[1] == getattr(persona, fname):
            notes[fname] = "kept: no value on the grid fits better"
        else:
            loss, value, scale, X = best
            persona = dataclasses.replace(persona, **{fname: value})
            notes[fname] = f"fitted: {value:.3g} (default {default:.3g})"
    persona = dataclasses.replace(persona, scale=dict(zip(TERMS, [round(float(v), 6)
                                                                   for v in scale],
                                                          strict=True)))
    _say(progress, "Likert noise and thresholds")
    from coactive.labeling.likert import LikertLabeller

    fitted = ExpertUser(persona)
    lab = LikertLabeller(fitted, noise=0.0)
    c = np.concatenate([lab.continuous(sets[t])[rated[t][0]] for t in train])
    r = np.concatenate([rated[t][1] for t in train])
    cuts, sd = _ordered_probit(c, r)
    likert = LikertProfile(noise=sd / 4.0, bias=0.0, thresholds=cuts)

    def held_scores(model) -> dict[str, float]:
        per = [_rank_corr(np.asarray(model.score(sets[t]))[rated[t][0]], rated[t][1])
               for t in held]
        return {"tau": mean_ci([v[0] for v in per])[0], "rho": mean_ci([v[1] for v in per])[0]}

    scores = ({"fitted": held_scores(fitted), "default": held_scores(ExpertUser("default"))}
              if held else {})
    fit_info = {"source": person.name, "n_rated": int(len(person.ratings)),
                "train_tasks": train, "held_out_tasks": held, "held_out": scores,
                "thresholds": notes, "seed": int(seed), "loss": loss,
                "created_at": datetime.now(UTC).isoformat(timespec="seconds"),
                "coactive_version": __version__}
    pf = PersonaFile(persona=persona, user="expert", likert=likert, fit=fit_info)
    return FitResult(persona_file=pf, train_tasks=tuple(train), held_out_tasks=tuple(held),
                     held_out=scores, thresholds=notes)


__all__ = ["MIN_COMPARE_RATINGS", "MIN_COMPARE_TASKS", "MIN_FIT_RATINGS", "MIN_FIT_TASKS",
           "MIN_PER_TASK", "Candidate", "CompareResult", "Comparison", "FitResult", "Person",
           "candidates", "check_enough", "compare_users", "fit_persona", "mean_ci", "people",
           "plot_compare", "usable_tasks"]
