"""``coactive report RUN``: the evidence of a study, as a researcher would put it in a paper.

:func:`build_report` reads ``RUN/rounds`` (and ``RUN/cells``, ``RUN/study.json``) and writes

- ``RUN/report.md`` and ``RUN/report.html`` (the same content), with PNG plots under
  ``RUN/figures/``: average regret vs T on log-log axes per algorithm and alpha, with the fitted
  slope and the bound curve; nDCG@1 and nDCG@3 per round with 95% confidence bands over
  seeds; the generalisation curves; the Table 1 analogue beside the paper's numbers; the
  user-study table;
- ``RUN/verdicts.json``: every expected behaviour as a :class:`Verdict` (claim, held, evidence),
  computed from the numbers whichever way they come out.

Statistics: a figure "over seeds" is first averaged within each seed (over the tasks and
rounds it covers), then the mean and 95% t-interval are taken across seeds; comparisons
between algorithms are paired by seed (the simulated user's randomness is the same for every
algorithm in a seed, see :mod:`coactive.reports.study`).
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from coactive.learners.metrics import GAINS
from coactive.reports.presets import paper_reference

ACTIVITY_COLUMNS: tuple[tuple[str, str], ...] = (
    ("manipulation", "Manipulation centric"),
    ("environment", "Environment centric"),
    ("human", "Human centric"),
)

@dataclass(frozen=True)
class StudyLearners:
    """What the report knows of a run's learners and user: their labels and declared
    capabilities, as ``RUN/study.json`` recorded them (so a report needs no plugin installed;
    runs older than that record are looked up in the registries). The report branches on
    these, never on a learner's or user's name."""

    order: tuple[str, ...]
    """The study's algorithms, in its order."""
    info: dict[str, dict[str, Any]]
    """name -> :meth:`coactive.learners.registry.LearnerSpec.describe`."""
    user: dict[str, Any]
    """:meth:`coactive.labeling.registry.UserSpec.describe` of the study's user."""
    focus: str | None
    """The learner every other one is compared with."""

    @classmethod
    def of(cls, study: dict[str, Any], algorithms: Sequence[str] = ()) -> StudyLearners:
        cfg = study.get("config", {})
        order = list(cfg.get("algorithms") or [])
        order += [a for a in algorithms if a not in order]
        info = dict(study.get("learners") or {})
        for a in order:
            if a not in info:
                info[a] = _registered(a)
        user = study.get("user") or _registered_user(cfg.get("user"))
        focus = cfg.get("focus") or _default_focus(order, info)
        return cls(tuple(order), info, user, focus if focus in order else None)

    def label(self, a: str) -> str:
        return str(self.info.get(a, {}).get("label") or a)

    def caps(self, a: str) -> dict[str, Any]:
        return dict(self.info.get(a, {}).get("capabilities") or {})

    def sort(self, algs: Sequence[str]) -> list[str]:
        """``algs`` in the study's order (others after, by name)."""
        rank = {a: i for i, a in enumerate(self.order)}
        return sorted(algs, key=lambda a: (rank.get(a, len(rank)), a))

    def feature_groups_of(self, focus: str, algs: Sequence[str]) -> list[str]:
        """The learners of ``focus``'s family that rank on one feature group only."""
        fam = self.info.get(focus, {}).get("family")
        return [a for a in self.sort(algs) if a != focus
                and self.info.get(a, {}).get("family") == fam
                and self.info.get(a, {}).get("features", "all") != "all"]

    def pretrained_pairs(self, algs: Sequence[str]) -> list[tuple[str, str]]:
        """(pre-trained, its untrained counterpart) for the pairs both present."""
        present = set(algs)
        return [(a, self.info[a]["untrained"]) for a in self.sort(algs)
                if self.info.get(a, {}).get("pretrained")
                and self.info[a].get("untrained") in present]

    def bounded(self, algs: Sequence[str]) -> list[str]:
        """Learners the preference perceptron's regret bound holds for (all features)."""
        return [a for a in self.sort(algs) if self.caps(a).get("regret_bound")
                and self.info[a].get("features", "all") == "all"]

    @property
    def realisable_user(self) -> bool:
        return bool((self.user.get("capabilities") or {}).get("realisable"))


def _registered(name: str) -> dict[str, Any]:
    from coactive.errors import ConfigError
    from coactive.learners.registry import spec

    try:
        return spec(name).describe()
    except ConfigError:  # a plugin that is not installed here: its name is all we have
        return {"name": name, "label": name, "capabilities": {}, "family": name,
                "features": "all", "pretrained": False, "untrained": None}


def _registered_user(name: str | None) -> dict[str, Any]:
    from coactive.errors import ConfigError
    from coactive.labeling.registry import spec

    try:
        return spec(str(name)).describe()
    except ConfigError:
        return {"name": name, "label": name, "capabilities": {}}


def _default_focus(order: Sequence[str], info: dict[str, dict[str, Any]]) -> str | None:
    """The first online, untrained learner on all features (TPP in the paper's presets)."""
    for a in order:
        d = info.get(a, {})
        if ((d.get("capabilities") or {}).get("online", True) and not d.get("pretrained")
                and d.get("features", "all") == "all"):
            return a
    return order[0] if order else None


BOUND_RATE = -0.5
"""The bound's log-log slope in T (without slack)."""


@dataclass(frozen=True)
class Verdict:
    """One expected behaviour, checked against the numbers."""

    claim: str
    """What is expected, in words (e.g. "TPP above MMP-online in mean nDCG@1")."""
    held: bool
    """Whether the numbers show it."""
    evidence: str
    """The numbers, with their 95% confidence intervals over seeds where there are several."""
    values: dict[str, float] | None = None
    """The figures the verdict was decided on, for tests and tools."""


BLOCKS = "report.blocks.json"
"""The report's content as (kind, content) blocks (headings, paragraphs, tables, figures), for
pages that gather several reports (``coactive reproduce``'s index)."""


@dataclass(frozen=True)
class Report:
    """What :func:`build_report` wrote."""

    markdown: Path
    """RUN/report.md."""
    html: Path
    """RUN/report.html."""
    figures: tuple[Path, ...]
    """PNG plots."""
    verdicts: tuple[Verdict, ...]
    """Every verdict, also in RUN/verdicts.json."""


# --------------------------------------------------------------------------------------------
# Statistics


def mean_ci(values: Sequence[float] | np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """(mean, half-width of the t confidence interval); half-width NaN with fewer than 2."""
    from scipy import stats

    x = np.asarray(values, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan
    m = float(x.mean())
    if x.size < 2:
        return m, math.nan
    half = float(stats.t.ppf(0.5 + level / 2, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
    return m, half


def fmt_ci(m: float, h: float, digits: int = 2) -> str:
    if not math.isfinite(m):
        return "n/a"
    return f"{m:.{digits}f}" + ("" if not math.isfinite(h) else f" ± {h:.{digits}f}")


def per_seed(df, value: str, by: Sequence[str] = ()) -> Any:
    """Mean of ``value`` within each seed (and ``by`` group): a Series indexed by by + seed."""
    return df.groupby([*by, "seed"])[value].mean()


def loglog_slope(T: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slope of log y against log T over log-spaced T (so late rounds do not
    dominate), using only y > 0; NaN with fewer than 3 usable points."""
    T = np.asarray(T, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    ok = (T >= 1) & (y > 0) & np.isfinite(y)
    T, y = T[ok], y[ok]
    if T.size < 3:
        return math.nan
    grid = np.unique(np.round(np.geomspace(T.min(), T.max(), 40)))
    idx = np.searchsorted(T, grid).clip(0, T.size - 1)
    idx = np.unique(idx)
    if idx.size < 3:
        return math.nan
    return float(np.polyfit(np.log(T[idx]), np.log(y[idx]), 1)[0])


# --------------------------------------------------------------------------------------------
# Tables


def table1(df) -> dict[str, dict[str, tuple[float, float, float, float]]]:
    """The Table 1 analogue: algorithm -> column -> (nDCG@1, ci, nDCG@3, ci).

    A cell is the mean over rounds and over the column's tasks, per seed, then over seeds;
    the ``mean`` column averages the three activity means within each seed (as the paper's
    mean column averages its three columns).
    """
    out: dict[str, dict[str, tuple[float, float, float, float]]] = {}
    for alg, g in df.groupby("algorithm", sort=False):
        row: dict[str, tuple[float, float, float, float]] = {}
        act = g.groupby(["activity", "seed"])[["ndcg1", "ndcg3"]].mean()
        for a, _ in ACTIVITY_COLUMNS:
            if a in act.index.get_level_values(0):
                s = act.loc[a]
                row[a] = (*mean_ci(s["ndcg1"]), *mean_ci(s["ndcg3"]))
        if row:
            m = act.groupby("seed").mean()
            row["mean"] = (*mean_ci(m["ndcg1"]), *mean_ci(m["ndcg3"]))
        out[str(alg)] = row
    return out


# --------------------------------------------------------------------------------------------
# Verdicts


def _paired(df, a: str, b: str, value: str) -> tuple[np.ndarray, np.ndarray]:
    """Per-seed means of ``value`` for algorithms a and b over the seeds both have."""
    sa = per_seed(df[df["algorithm"] == a], value)
    sb = per_seed(df[df["algorithm"] == b], value)
    common = sa.index.intersection(sb.index)
    return sa.loc[common].to_numpy(), sb.loc[common].to_numpy()


def _compare(df, a: str, b: str, value: str, label: str, meta: StudyLearners,
             higher_better: bool = True, claim: str | None = None) -> Verdict | None:
    xa, xb = _paired(df, a, b, value)
    if xa.size == 0:
        return None
    ma, ha = mean_ci(xa)
    mb, hb = mean_ci(xb)
    md, hd = mean_ci(xa - xb)
    held = bool(ma > mb) if higher_better else bool(ma < mb)
    sig = ""
    if math.isfinite(hd):
        lo, hi = md - hd, md + hd
        sig = "; the difference's 95% CI " + (
            "excludes 0" if (lo > 0 or hi < 0) else "includes 0")
    word = "above" if higher_better else "below"
    name_a, name_b = meta.label(a), meta.label(b)
    text = claim or f"{name_a} {word} {name_b} in {label}"
    ev = (f"{'yes' if held else 'no'}: {fmt_ci(ma, ha)} vs {fmt_ci(mb, hb)} "
          f"(95% CI over {xa.size} seeds); difference {fmt_ci(md, hd)}{sig}")
    return Verdict(text, held, ev, {"a": ma, "b": mb, "diff": md, "n_seeds": float(xa.size)})


def table1_verdicts(df, meta: StudyLearners) -> list[Verdict]:
    """The study's focus learner against every other learner in nDCG@1 and @3, and against
    each one-feature-group learner of its family ("all features together above one group")."""
    out: list[Verdict] = []
    algs = set(df["algorithm"])
    focus = meta.focus
    if focus not in algs:
        return out
    groups = meta.feature_groups_of(focus, list(algs))
    for other in meta.sort(list(algs - {focus} - set(groups))):
        for value, label in (("ndcg1", "mean nDCG@1"), ("ndcg3", "mean nDCG@3")):
            v = _compare(df, focus, other, value, label + " over the rounds", meta)
            if v:
                out.append(v)
    for g in groups:
        v = _compare(df, focus, g, "ndcg1", "mean nDCG@1 over the rounds", meta,
                     claim=f"All features together above {meta.label(g)} alone "
                           "in mean nDCG@1")
        if v:
            out.append(v)
    return out


def regret_verdicts(df, meta: StudyLearners) -> list[Verdict]:
    """The regret-bound study's checks (rows with a bound: a realisable user), for every
    learner the bound holds for."""
    out: list[Verdict] = []
    lin = df[df["bound"].notna()]
    if lin.empty:
        return out
    for alg in meta.bounded(list(set(lin["algorithm"]))):
        out.extend(_bound_verdicts(lin[lin["algorithm"] == alg], meta.label(alg)))
        zero = _zero_regret_verdict(lin[lin["algorithm"] == alg], meta.label(alg))
        if zero:
            out.append(zero)
    out.extend(slack_verdicts(lin, "avg_regret", meta, higher_better=False))
    return out


ZERO_AFTER = 50
"""Rounds after which a regret study should still find regret to measure."""
ZERO_TOL = 1e-12


def zero_regret_fractions(lin) -> Any:
    """Per (algorithm, alpha, noise): the fraction of rounds after round :data:`ZERO_AFTER`
    with zero regret (pooled over cells), their count, and the largest and final REG_T / bound.
    A regret study whose learner has zero regret almost always says nothing about the bound's
    rate: its average regret is a finite sum divided by T."""
    late = lin[lin["round"] > ZERO_AFTER]
    if late.empty:
        return None
    g = late.assign(zero=late["regret"] <= ZERO_TOL).groupby(["algorithm", "alpha", "noise"])
    out = g["zero"].agg(["mean", "size"]).rename(columns={"mean": "zero", "size": "rounds"})
    ratio = lin.assign(r=lin["avg_regret"] / lin["bound"]).groupby(
        ["algorithm", "alpha", "noise"])["r"]
    out["max_ratio"] = ratio.max()
    last = lin[lin["round"] == lin.groupby(["algorithm", "alpha", "noise", "task_id", "seed"])
               ["round"].transform("max")]
    out["final_ratio"] = last.assign(r=last["avg_regret"] / last["bound"]).groupby(
        ["algorithm", "alpha", "noise"])["r"].median()
    return out.reset_index()


def _zero_regret_verdict(tpp, name: str) -> Verdict | None:
    z = zero_regret_fractions(tpp)
    if z is None:
        return None
    small = z[z["alpha"] <= 0.5]
    if small.empty:
        return None
    held = bool((small["zero"] < 0.5).all())
    text = "; ".join(f"alpha {r.alpha:g} noise {r.noise:g}: {100 * r.zero:.0f}% of "
                     f"{int(r.rounds)}" for r in small.itertuples())
    return Verdict(
        f"The regret study has something to measure: for alpha <= 0.5, fewer than half of "
        f"{name}'s rounds after round {ZERO_AFTER} have zero regret",
        held, f"{'yes' if held else 'no'}: zero-regret rounds after round {ZERO_AFTER}: {text}",
        {"max_zero_fraction": float(small["zero"].max())})


def _bound_verdicts(tpp, name: str) -> list[Verdict]:
    out: list[Verdict] = []
    if not tpp.empty:
        ratio = tpp["avg_regret"] / tpp["bound"]
        worst = tpp.loc[ratio.idxmax()]
        held = bool((tpp["avg_regret"] <= tpp["bound"] * (1 + 1e-9) + 1e-12).all())
        n_cells = tpp.groupby(["alpha", "noise", "task_id", "seed"]).ngroups
        out.append(Verdict(
            f"{name}'s average regret below the bound at every T (every cell)", held,
            f"{'yes' if held else 'NO (a bug)'}: {len(tpp)} rounds of {n_cells} cells checked; "
            f"largest REG_T / bound {float(ratio.max()):.3f} (alpha {worst['alpha']:g}, noise "
            f"{worst['noise']:g}, T {int(worst['round'])})",
            {"max_ratio": float(ratio.max()), "rounds": float(len(tpp))}))
        noise0 = float(tpp["noise"].min())
        for alpha in sorted(tpp["alpha"].unique()):
            sub = tpp[(tpp["alpha"] == alpha) & (tpp["noise"] == noise0)]
            curve = sub.groupby("round")["avg_regret"].mean()
            slope = loglog_slope(curve.index.to_numpy(), curve.to_numpy())
            bcurve = sub.groupby("round")["bound"].mean()
            bslope = loglog_slope(bcurve.index.to_numpy(), bcurve.to_numpy())
            if not math.isfinite(slope):
                continue
            held = slope <= BOUND_RATE
            below = bool((sub["avg_regret"] <= sub["bound"] * (1 + 1e-9) + 1e-12).all())
            out.append(Verdict(
                f"{name}'s log-log slope of average regret vs T (alpha {alpha:g}, noise "
                f"{noise0:g}) at least as steep as the bound's {BOUND_RATE}",
                bool(held),
                f"{name} slope {slope:.2f}: {'at least as steep as' if held else 'shallower than'} "
                f"the bound's {BOUND_RATE} (fitted bound curve {bslope:.2f}); regret "
                f"{'below' if below else 'NOT below'} the bound at every T",
                {"slope": slope, "bound_slope": bslope, "alpha": float(alpha)}))
        # regret grows as alpha shrinks, at the final round
        fin = tpp[tpp["noise"] == noise0]
        last = fin[fin["round"] == fin.groupby(["alpha", "task_id", "seed"])["round"]
                   .transform("max")]
        by_alpha = {float(a): per_seed(g, "avg_regret") for a, g in last.groupby("alpha")}
        alphas = sorted(by_alpha)
        if len(alphas) >= 2:
            means = {a: mean_ci(by_alpha[a].to_numpy()) for a in alphas}
            pairs = list(zip(alphas[:-1], alphas[1:], strict=True))
            held = all(means[lo][0] > means[hi][0] for lo, hi in pairs)
            text = ", ".join(f"alpha {a:g}: {fmt_ci(*means[a], digits=3)}" for a in alphas)
            out.append(Verdict(
                f"Final average regret grows as alpha shrinks (noise {noise0:g})", bool(held),
                f"{'yes' if held else 'no'}: {text} (95% CI over seeds)",
                {f"alpha_{a:g}": means[a][0] for a in alphas}))
        floor = _floor_verdict(tpp, name)
        if floor:
            out.append(floor)
    return out


def _floor_verdict(tpp, name: str) -> Verdict | None:
    """With slack, REG_T at the last round should track the slack term (1/(alpha T)) sum xi_t
    across the (alpha, noise) settings: a positive rank correlation over at least 3 of them."""
    from scipy.stats import spearmanr

    keys = ["alpha", "noise", "task_id", "seed"]
    g = tpp.sort_values("round").groupby(keys)
    last = g.tail(1).set_index(keys)
    alpha = last.index.get_level_values("alpha").to_numpy()
    term = g["xi"].sum().loc[last.index].to_numpy() / (alpha * last["round"].to_numpy())
    per = last.assign(term=term).groupby(["alpha", "noise"])[["avg_regret", "term"]].mean()
    per = per[per.index.get_level_values("noise") > 0]
    if len(per) < 3 or per["term"].nunique() < 2:
        return None
    rho = float(spearmanr(per["avg_regret"], per["term"]).statistic)
    held = rho > 0
    pairs = "; ".join(f"alpha {a:g} noise {n:g}: REG_T {r['avg_regret']:.4f}, slack term "
                      f"{r['term']:.4f}" for (a, n), r in per.iterrows())
    return Verdict(
        f"With noisy feedback, {name}'s final regret tracks the slack term (1/(alpha T)) "
        "sum xi_t",
        bool(held), f"{'yes' if held else 'no'}: Spearman rho {rho:.2f} over {len(per)} "
                    f"settings ({pairs})", {"rho": rho})


def slack_verdicts(df, value: str, meta: StudyLearners,
                   higher_better: bool) -> list[Verdict]:
    """The focus learner less hurt by feedback noise than each other online learner of another
    family: the change of ``value`` at the final round from the lowest noise level to each
    higher one, averaged over alpha, per seed."""
    out: list[Verdict] = []
    noises = sorted(df["noise"].unique())
    algs = set(df["algorithm"])
    focus = meta.focus
    if len(noises) < 2 or focus not in algs:
        return out
    fam = meta.info.get(focus, {}).get("family")
    others = [a for a in meta.sort(list(algs - {focus}))
              if meta.caps(a).get("online", True) and meta.info.get(a, {}).get("family") != fam]
    last = df[df["round"] == df.groupby(["algorithm", "alpha", "noise", "task_id", "seed"])
              ["round"].transform("max")]
    stats = {alg: last[last["algorithm"] == alg].groupby(["noise", "seed"])[value].mean()
             for alg in (focus, *others)}
    what = "final average regret" if value == "avg_regret" else value
    for other in others:
        for n in noises[1:]:
            hurt = {}
            for alg in (focus, other):
                s = stats[alg]
                base, noisy = s.loc[noises[0]], s.loc[n]
                common = base.index.intersection(noisy.index)
                d = noisy.loc[common] - base.loc[common]
                hurt[alg] = (-d if higher_better else d).to_numpy()  # > 0: worse with noise
            mt, ht = mean_ci(hurt[focus])
            mm, hm = mean_ci(hurt[other])
            held = mt < mm
            out.append(Verdict(
                f"{meta.label(focus)} less hurt than {meta.label(other)} by feedback noise "
                f"{n:g} (vs {noises[0]:g})",
                bool(held),
                f"{'yes' if held else 'no'}: {what} worsens by {fmt_ci(mt, ht, 3)} for "
                f"{meta.label(focus)} and {fmt_ci(mm, hm, 3)} for {meta.label(other)} "
                "(95% CI over seeds)",
                {"focus": mt, "other": mm, "noise": float(n)}))
    return out


def generalization_verdicts(df, meta: StudyLearners) -> list[Verdict]:
    out: list[Verdict] = []
    var = df[df["task_id"].str.contains("~", regex=False)]
    if var.empty:
        return out
    var = var.assign(kind=var["task_id"].str.partition("~")[2])
    first = var[var["round"] == 1]
    pairs = meta.pretrained_pairs(list(set(first["algorithm"])))
    for pre, un in pairs:
        for kind in ("object", "env", "both"):
            sub = first[first["kind"] == kind]
            if not {pre, un} <= set(sub["algorithm"]):
                continue
            v = _compare(sub, pre, un, "ndcg3", f"nDCG@3 at round 1 on ~{kind}", meta,
                         claim=f"{meta.label(pre)} starts higher than untrained on ~{kind} "
                               "(nDCG@3 at round 1)")
            if v:
                out.append(v)
    if not pairs:
        return out
    # the focus learner's pre-trained version, else the first pre-trained learner
    pre = next((p for p, u in pairs if u == meta.focus), pairs[0][0])
    tp = first[first["algorithm"] == pre]
    kinds = set(tp["kind"])
    if {"object", "env", "both"} <= kinds:
        m = {k: mean_ci(per_seed(tp[tp["kind"] == k], "ndcg3").to_numpy()) for k in
             ("object", "env", "both")}
        held = m["both"][0] < min(m["object"][0], m["env"][0])
        out.append(Verdict(
            "Generalising to a new object and environment together is harder than to one",
            bool(held),
            f"{'yes' if held else 'no'}: {meta.label(pre)} nDCG@3 at round 1 "
            + ", ".join(f"~{k} {fmt_ci(*m[k])}" for k in m),
            {k: v[0] for k, v in m.items()}))
    return out


def user_study_table(cells) -> list[dict[str, Any]]:
    """Per persona: feedback counts, rounds to satisfaction and self/cross scores (mean, sd)."""
    rows = []
    for persona, g in cells.groupby("persona"):
        cross = [np.mean(list(json.loads(c).values())) for c in g["cross_scores"]
                 if json.loads(c)]
        rows.append({
            "persona": persona, "cells": len(g),
            "rerank": (g["n_rerank"].mean(), g["n_rerank"].std(ddof=0)),
            "zerog": (g["n_zerog"].mean(), g["n_zerog"].std(ddof=0)),
            "rounds": (g["rounds_played"].mean(), g["rounds_played"].std(ddof=0)),
            "satisfied": float(g["satisfied_round"].notna().mean()),
            "self": (g["self_score"].mean(), g["self_score"].std(ddof=0)),
            "cross": (float(np.mean(cross)) if cross else math.nan,
                      float(np.std(cross)) if cross else math.nan),
        })
    return rows


def user_study_verdicts(cells) -> list[Verdict]:
    if cells.empty or cells["persona"].nunique() < 2:
        return []
    per_cell = []
    for s, c in zip(cells["self_score"], cells["cross_scores"], strict=True):
        cross = list(json.loads(c).values())
        if cross:
            per_cell.append((s, float(np.mean(cross))))
    if not per_cell:
        return []
    arr = np.array(per_cell)
    by_seed = cells.assign(diff=[a - b for a, b in per_cell]).groupby("seed")["diff"].mean()
    md, hd = mean_ci(by_seed.to_numpy())
    held = float(arr[:, 0].mean()) > float(arr[:, 1].mean())
    return [Verdict(
        "Each user's learned trajectories score higher by their own preferences than by the "
        "other users' (self above cross)", bool(held),
        f"{'yes' if held else 'no'}: self {arr[:, 0].mean():.2f}, cross {arr[:, 1].mean():.2f} "
        f"(Likert 1-5); self - cross {fmt_ci(md, hd)} (95% CI over seeds; paper: 0.6)",
        {"self": float(arr[:, 0].mean()), "cross": float(arr[:, 1].mean())})]


def self_cross_gaps(rows: Sequence[tuple[float, float]]) -> tuple[float, float]:
    """(mean |self - cross|, mean self - cross) over users' (self, cross) score pairs."""
    d = np.array([s - c for s, c in rows], dtype=np.float64)
    return float(np.abs(d).mean()), float(d.mean())


def user_study_gap_blocks(cells) -> list[tuple[str, Any]]:
    """The user study's self - cross gaps beside the paper's (its Table 2)."""
    from coactive.reports.presets import PAPER_TABLE2

    ours = [(r["self"][0], r["cross"][0]) for r in user_study_table(cells)
            if math.isfinite(r["cross"][0])]
    if not ours:
        return []
    a, s = self_cross_gaps(ours)
    pa, ps = self_cross_gaps([(row[3][0], row[4][0]) for row in PAPER_TABLE2])
    return [("p", f"Self minus cross, per user: mean |self - cross| {a:.2f} and signed "
                  f"{s:+.2f} Likert points over our {len(ours)} users; the paper's five users "
                  f"(its Table 2): {pa:.2f} and {ps:+.2f}.")]


def persona_blocks(study: dict[str, Any], personas: Sequence[str]) -> list[tuple[str, Any]]:
    """How the study's personas judge, measured without any learner on the study's dataset:
    their descriptions, the median rank correlation of their scores over each task's
    candidates and how often their best candidates differ."""
    from coactive.datasets import Dataset
    from coactive.errors import CoactiveError
    from coactive.labeling.personas import persona_agreement
    from coactive.labeling.preferences import get_persona

    try:
        ps = [get_persona(p, (study.get("dataset"),)) for p in personas]
        ds = Dataset(study["dataset"])
        tasks = sorted(set(study.get("config", {}).get("tasks") or ds.task_ids()))
        sets = ds.candidate_sets([t for t in tasks if "~" not in t], with_trajectories=True)
        agree = persona_agreement(sets, ps)
    except (CoactiveError, KeyError, OSError):  # the dataset moved, or personas not the expert's
        return []
    names = list(agree.personas)
    corr = [[p, *[f"{v:.2f}" for v in agree.correlation[i]]] for i, p in enumerate(names)]
    diff = [[p, *[f"{v:.0%}" for v in agree.best_differ[i]]] for i, p in enumerate(names)]
    return [("h2", "The simulated users: how they differ (no learner)"),
            ("list", [f"{p.name}: {p.description or '(no description)'}" for p in ps]),
            ("p", f"Median over the dataset's {len(agree.task_ids)} tasks of the Spearman "
                  f"correlation of two users' scores over a task's candidates (median over "
                  f"pairs {agree.median_pairwise:.2f}; the target for people-like disagreement "
                  f"is at most 0.6):"),
            ("table", (["", *names], corr)),
            ("p", f"Share of tasks on which two users' best candidates differ (mean over pairs "
                  f"{agree.mean_best_differ:.0%}):"),
            ("table", (["", *names], diff))]


def compute_verdicts(df, cells, meta: StudyLearners | None = None) -> list[Verdict]:
    """Every verdict the data of a run supports."""
    meta = meta or StudyLearners.of({}, list(df["algorithm"].unique()))
    out: list[Verdict] = []
    judged = df[df["bound"].isna()]  # a user judging trajectories (not a realisable one)
    plain = judged[~judged["task_id"].str.contains("~", regex=False)]
    if not plain.empty and plain["persona"].nunique() <= 1:
        out.extend(table1_verdicts(plain, meta))
        out.extend(slack_verdicts(plain, "ndcg1", meta, higher_better=True))
    out.extend(regret_verdicts(df, meta))
    out.extend(generalization_verdicts(df, meta))
    if not cells.empty and not meta.realisable_user:
        out.extend(user_study_verdicts(cells))
    return out


# --------------------------------------------------------------------------------------------
# Figures


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


_LINE_STYLES = ("-", "--", "-.", ":")


def plot_regret(df, path: Path, meta: StudyLearners) -> Path | None:
    lin = df[df["bound"].notna()]
    if lin.empty:
        return None
    plt = _plt()
    noises = sorted(lin["noise"].unique())
    fig, axes = plt.subplots(1, len(noises), figsize=(5.2 * len(noises), 4.2), squeeze=False)
    alphas = sorted(lin["alpha"].unique())
    colors = plt.cm.viridis(np.linspace(0.0, 0.85, len(alphas)))
    algs = meta.sort(list(lin["algorithm"].unique()))
    styles = {a: _LINE_STYLES[min(i, len(_LINE_STYLES) - 1)] for i, a in enumerate(algs)}
    bounded = set(meta.bounded(algs))
    for ax, noise in zip(axes[0], noises, strict=True):
        for alg, g in lin[lin["noise"] == noise].groupby("algorithm"):
            for color, alpha in zip(colors, alphas, strict=True):
                sub = g[g["alpha"] == alpha]
                if sub.empty:
                    continue
                curve = sub.groupby("round")["avg_regret"].mean()
                slope = loglog_slope(curve.index.to_numpy(), curve.to_numpy())
                ax.plot(curve.index, curve.clip(lower=1e-6), styles[alg], color=color,
                        label=f"{meta.label(alg)} α={alpha:g} (slope {slope:.2f})")
                if alg in bounded:
                    b = sub.groupby("round")["bound"].mean()
                    ax.plot(b.index, b, ":", color=color, alpha=0.8, lw=1,
                            label=f"bound α={alpha:g}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("round T")
        ax.set_ylabel("average regret REG_T")
        ax.set_title(f"noise {noise:g}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _band(ax, g, value: str, label: str, **kw) -> None:
    s = g.groupby(["round", "seed"])[value].mean().unstack("seed")
    m = s.mean(axis=1)
    n = s.notna().sum(axis=1)
    from scipy import stats

    half = stats.t.ppf(0.975, (n - 1).clip(lower=1)) * s.std(axis=1, ddof=1) / np.sqrt(n)
    ax.plot(m.index, m, label=label, **kw)
    ok = n > 1
    if ok.any():
        ax.fill_between(m.index[ok], (m - half)[ok], (m + half)[ok], alpha=0.2,
                        color=kw.get("color"))


def plot_ndcg(df, path: Path, meta: StudyLearners) -> Path | None:
    if df.empty:
        return None
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    algs = meta.sort(list(df["algorithm"].unique()))
    colors = plt.cm.tab10(np.linspace(0, 1, 10))
    for ax, value in zip(axes, ("ndcg1", "ndcg3"), strict=True):
        for i, alg in enumerate(algs):
            _band(ax, df[df["algorithm"] == alg], value, meta.label(alg),
                  color=colors[i % 10])
        ax.set_xlabel("round")
        ax.set_ylabel(value.replace("ndcg", "nDCG@"))
        ax.set_ylim(0, 1.02)
        ax.grid(True, alpha=0.3)
        ax.set_title(f"{value.replace('ndcg', 'nDCG@')} per round (95% band over seeds)")
    axes[1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_generalization(df, path: Path, meta: StudyLearners) -> Path | None:
    var = df[df["task_id"].str.contains("~", regex=False)]
    if var.empty:
        return None
    var = var.assign(kind=var["task_id"].str.partition("~")[2])
    plt = _plt()
    titles = {"object": "Same environment, different object",
              "env": "New environment, same object", "both": "New environment, different object"}
    kinds = [k for k in titles if k in set(var["kind"])]
    fig, axes = plt.subplots(1, len(kinds), figsize=(5 * len(kinds), 4), squeeze=False)
    # one colour per learner, shared by its pre-trained version (solid) and itself (dashed)
    palette = plt.cm.tab10(np.linspace(0, 1, 10))
    algs = meta.sort(list(var["algorithm"].unique()))
    base = {a: (meta.info.get(a, {}).get("untrained") or a) for a in algs}
    roots = list(dict.fromkeys(base[a] for a in algs))
    style = {a: (palette[roots.index(base[a]) % 10],
                 "-" if meta.info.get(a, {}).get("pretrained") or base[a] == a and not any(
                     base[b] == a and b != a for b in algs) else "--") for a in algs}
    for ax, kind in zip(axes[0], kinds, strict=True):
        sub = var[var["kind"] == kind]
        for alg in meta.sort(list(sub["algorithm"].unique())):
            c, ls = style[alg]
            _band(ax, sub[sub["algorithm"] == alg], "ndcg3", meta.label(alg),
                  color=c, linestyle=ls)
        ax.set_title(titles[kind], fontsize=9)
        ax.set_xlabel("round")
        ax.set_ylabel("nDCG@3")
        ax.set_ylim(0, 1.02)
        ax.grid(True, alpha=0.3)
    axes[0][-1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------------------------
# Documents: one list of blocks, rendered to Markdown and to HTML


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _html_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>"
                   for r in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


def _render(blocks: list[tuple[str, Any]]) -> tuple[str, str]:
    md, body = [], []
    for kind, content in blocks:
        if kind == "h1":
            md.append(f"# {content}")
            body.append(f"<h1>{html.escape(content)}</h1>")
        elif kind == "h2":
            md.append(f"## {content}")
            body.append(f"<h2>{html.escape(content)}</h2>")
        elif kind == "p":
            md.append(content)
            body.append(f"<p>{html.escape(content)}</p>")
        elif kind == "list":
            md.append("\n".join(f"- {x}" for x in content))
            body.append("<ul>" + "".join(f"<li>{html.escape(x)}</li>" for x in content) + "</ul>")
        elif kind == "table":
            md.append(_md_table(*content))
            body.append(_html_table(*content))
        elif kind == "img":
            rel, alt = content
            md.append(f"![{alt}]({rel})")
            body.append(f'<figure><img src="{html.escape(rel)}" alt="{html.escape(alt)}">'
                        f"<figcaption>{html.escape(alt)}</figcaption></figure>")
    css = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
           "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;"
           "padding:3px 8px;font-size:13px}th{background:#eee}img{max-width:100%}"
           "li.held{color:#060}li.failed{color:#a00}")
    page = (f"<!doctype html><html><head><meta charset='utf-8'><title>coactive report</title>"
            f"<style>{css}</style></head><body>{''.join(body)}</body></html>\n")
    return "\n\n".join(md) + "\n", page


# (built from GAINS: "linear" is also a user's name, which the report must not branch on)
GAIN_TEXT = dict(zip(GAINS, ("linear (the rating r, as scikit-learn)",
                             "exponential (2^r - 1, as the paper's definition of nDCG)"),
                     strict=True))

PRETRAIN_TEXT = {
    "others": "pre-trained learners train on the base tasks other than the test task's own",
    "base": "pre-trained learners train on every base task",
    "paper": "pre-trained learners train, where only the object (~object) or only the "
             "environment (~env) changes, on every base task (the unchanged part seen in "
             "training), and where both change (~both) on the base tasks other than the test "
             "task's own: our reading of the paper's three settings",
}


def _training_text(cfg: dict[str, Any], meta: StudyLearners) -> str:
    """What each setting trained on, when a learner trains before round 1."""
    trains = [a for a in meta.order if meta.info.get(a, {}).get("pretrained")
              or meta.caps(a).get("fit_on_ratings")]
    if not trains:
        return ""
    how = PRETRAIN_TEXT.get(cfg.get("pretrain_on", "others"), str(cfg.get("pretrain_on")))
    return (f"Training before round 1 ({', '.join(meta.label(a) for a in trains)}): {how}; "
            f"{cfg.get('pretrain_rounds')} feedback rounds per training task for pre-trained "
            "online learners, the user's ratings of the training tasks for learners fitted on "
            "ratings.")


def _t1_cell(v: tuple[float, float, float, float] | None) -> str:
    if v is None:
        return "-"
    return f"{v[0]:.2f} ({v[2]:.2f})"


def build_report(run: str | Path) -> Report:
    """Write RUN/report.md, RUN/report.html, RUN/figures/*.png and RUN/verdicts.json."""
    from coactive.datasets.io import atomic_write_bytes, atomic_write_json
    from coactive.reports.study.tables import read_cells, read_rounds, read_study

    run = Path(run)
    study = read_study(run)
    df = read_rounds(run)
    cells = read_cells(run)
    if df.empty:
        from coactive.errors import DatasetError

        raise DatasetError(f"{run}/rounds holds no rows; run `coactive study` into it first")
    figdir = run / "figures"
    keys = ["algorithm", "persona", "alpha", "noise", "task_id", "seed"]
    figdir.mkdir(exist_ok=True)
    cfg = study["config"]
    meta = StudyLearners.of(study, list(df["algorithm"].unique()))
    gain = cfg.get("ndcg_gain", "linear")
    blocks: list[tuple[str, Any]] = [
        ("h1", f"Study {cfg.get('study')}: report"),
        ("p", f"{df.groupby(keys, dropna=False).ngroups} "
              f"cells, {len(df)} rounds; user {meta.user.get('label') or cfg.get('user')}, "
              f"feedback {cfg.get('feedback')}, {cfg.get('seeds')} seeds (base seed "
              f"{cfg.get('seed')}); nDCG gains {GAIN_TEXT.get(gain, gain)}; coactive "
              f"{study.get('coactive_version')}; dataset {study.get('dataset')}."),
    ]
    if cfg.get("context") == "stream":
        blocks.append(("p", f"Context stream: one learner per cell across the study's tasks, "
                            f"each round a task drawn from them with "
                            f"{cfg.get('subsample') or 'all'} fresh candidates of its pool "
                            f"(at least {cfg.get('min_pool', 0)} per task required)."))
    training = _training_text(cfg, meta)
    if training:
        blocks.append(("p", training))
    from coactive.reports.people import people_blocks

    blocks += people_blocks(study, df, meta.label)  # gains and pre-training from people
    verdicts = compute_verdicts(df, cells, meta)
    if verdicts:
        blocks.append(("h2", "Verdicts"))
        blocks.append(("list", [f"{'HELD' if v.held else 'NOT HELD'}: {v.claim}. {v.evidence}"
                                for v in verdicts]))
    figures: list[Path] = []

    judged = df[df["bound"].isna() & ~df["task_id"].str.contains("~", regex=False)]
    if not judged.empty and judged["persona"].nunique() <= 1:
        t1 = table1(judged)
        reference = paper_reference(str(cfg.get("study")))
        header = ["Algorithm", *[name for _, name in ACTIVITY_COLUMNS], "Mean"]
        if reference:
            header += [*[f"paper: {name}" for _, name in ACTIVITY_COLUMNS], "paper: Mean"]
        rows = []
        for alg in meta.sort(list(t1)):
            cols = [_t1_cell(t1[alg].get(a)) for a, _ in ACTIVITY_COLUMNS] + \
                   [_t1_cell(t1[alg].get("mean"))]
            if reference:
                paper = reference.get(alg)
                cols += [f"{p[0]:.2f} ({p[1]:.2f})" for p in paper] if paper else ["-"] * 4
            rows.append([meta.label(alg), *cols])
        blocks += [("h2", "Table 1 analogue: untrained, average nDCG@1 (nDCG@3) over the rounds"),
                   ("p", "Ours: mean over rounds and the column's tasks, then over seeds; the "
                         "mean column averages the three activity types. Beside it, the "
                         "paper's numbers (different simulator and expert: compare orderings, "
                         "not values)."),
                   ("table", (header, rows))]
        ci_rows = [[meta.label(alg),
                    *[fmt_ci(*t1[alg][a][:2]) if a in t1[alg] else "-"
                      for a in [c for c, _ in ACTIVITY_COLUMNS] + ["mean"]]]
                   for alg in meta.sort(list(t1))]
        blocks += [("p", "nDCG@1 with 95% confidence intervals over seeds:"),
                   ("table", (["Algorithm", *[n for _, n in ACTIVITY_COLUMNS], "Mean"], ci_rows))]
    p = plot_ndcg(df[~df["task_id"].str.contains("~", regex=False)], figdir / "ndcg_rounds.png",
                  meta)
    if p:
        figures.append(p)
        blocks += [("h2", "nDCG per round"),
                   ("img", ("figures/ndcg_rounds.png",
                            "nDCG@1 and nDCG@3 per round, mean over tasks, 95% band over seeds"))]
    p = plot_regret(df, figdir / "regret_loglog.png", meta)
    if p:
        figures.append(p)
        lines = ", ".join(f"{meta.label(a)} {ls!r}" for a, ls in zip(
            meta.sort(list(df[df["bound"].notna()]["algorithm"].unique())), _LINE_STYLES,
            strict=False))
        blocks += [("h2", "Average regret vs T (log-log)"),
                   ("p", f"Line styles: {lines}; dotted: the bound "
                         "(1/(alpha T)) sum xi_t + 2 R ||w*|| / (alpha sqrt T) from the measured "
                         "R, ||w*||, alpha and each cell's achieved slacks xi_t, averaged over "
                         "cells. Slopes are least-squares fits of log REG_T on log T."),
                   ("img", ("figures/regret_loglog.png", "Average regret vs T, with the bound"))]
        z = zero_regret_fractions(df[df["bound"].notna()])
        if z is not None:
            blocks += [("p", f"Per setting: the share of rounds after round {ZERO_AFTER} with "
                             "zero regret (pooled over cells), and REG_T / bound, its largest "
                             "value and its median at the last round."),
                       ("table", (["Algorithm", "alpha", "noise", "zero-regret rounds",
                                   "rounds", "max REG_T / bound", "final REG_T / bound"],
                                  [[meta.label(r.algorithm), f"{r.alpha:g}", f"{r.noise:g}",
                                    f"{100 * r.zero:.0f}%", str(int(r.rounds)),
                                    f"{r.max_ratio:.3f}", f"{r.final_ratio:.3f}"]
                                   for r in z.itertuples()]))]
    p = plot_generalization(df, figdir / "generalization.png", meta)
    if p:
        figures.append(p)
        blocks += [("h2", "Generalisation (paper Fig. 4)"),
                   ("img", ("figures/generalization.png",
                            "nDCG@3 per round on the ~object, ~env and ~both variants"))]
    if not cells.empty and cells["persona"].nunique() > 1:
        rows = [[str(r["persona"]), str(r["cells"]),
                 *[f"{r[k][0]:.1f} ({r[k][1]:.1f})" for k in ("rerank", "zerog", "rounds")],
                 f"{100 * r['satisfied']:.0f}%",
                 *[f"{r[k][0]:.2f} ({r[k][1]:.2f})" for k in ("self", "cross")]]
                for r in user_study_table(cells)]
        blocks += [("h2", "User-study analogue (paper Table 2)"),
                   ("p", "Per simulated user, mean (sd) over tasks and seeds: feedback of each "
                         "kind until satisfied, rounds played, share satisfied, and the final "
                         "top trajectory's 1-5 score by the user's own preferences (self) and "
                         "by the other users' (cross)."),
                   ("table", (["User", "cells", "# re-rank", "# zero-G", "rounds", "satisfied",
                               "self", "cross"], rows))]
        blocks += user_study_gap_blocks(cells)
        blocks += persona_blocks(study, sorted(str(p) for p in cells["persona"].unique()))
    if "C" in cells and cells["C"].notna().any():
        cs = cells[cells["C"].notna()].groupby(["algorithm", "C"]).size()
        how = study.get("config", {}).get("mmp_c_selection", "cell")
        params = {a: ", ".join((meta.caps(a).get("hindsight") or {"C": []}).keys())
                  for a, _ in cs.index}
        blocks += [("h2", "Hyper-parameters chosen in hindsight"),
                   ("p", "One value per learner and setting, the grid value with the best result "
                         "over all of the study's tasks and seeds (the paper's choice of "
                         "MMP-online's C in hindsight)."
                    if how == "study" else
                    "The best value for each task and seed on its own (favours such a learner "
                    "more than the paper's single choice in hindsight)."),
                   ("list", [f"{meta.label(a)}: {params[a]} = {c:g} in {n} cells"
                             for (a, c), n in cs.items()])]
        cost = hindsight_cost(run, cells)
        if cost:
            blocks += [("p", "What choosing in hindsight cost (every grid value is played "
                             "as cells of its own):"), ("list", [
                f"{meta.label(a)}: {c['grid_cells']} cells played for {c['chosen_cells']} "
                f"kept ({c['grid_cells'] / max(c['chosen_cells'], 1):.0f}x), "
                + (f"{c['grid_seconds']:.1f} s of cell time, {100 * c['share']:.0f}% of the "
                   f"study's" if c["grid_seconds"] is not None else "cell times not recorded")
                for a, c in cost.items()])]
    md, page = _render(blocks)
    atomic_write_bytes(run / "report.md", md.encode())
    atomic_write_bytes(run / "report.html", page.encode())
    atomic_write_json(run / "verdicts.json", [asdict(v) for v in verdicts])
    atomic_write_json(run / BLOCKS, blocks)
    return Report(run / "report.md", run / "report.html", tuple(figures), tuple(verdicts))


def hindsight_cost(run: Path, cells) -> dict[str, dict[str, Any]]:
    """Per learner chosen in hindsight over the whole study: the cells played for its grid
    (``RUN/mmp-grid``) against those kept, and their share of the study's cell time."""
    from coactive.reports.study.tables import MMP_GRID_DIR, read_cells

    grid_root = Path(run) / MMP_GRID_DIR
    if not grid_root.is_dir():
        return {}
    grid = [read_cells(d) for d in sorted(grid_root.iterdir()) if (d / "cells").is_dir()]
    if not grid:
        return {}
    import pandas as pd

    g = pd.concat(grid)
    kept = cells[cells["C"].notna()]
    others = cells[cells["C"].isna()]
    timed = "seconds" in g and g["seconds"].notna().all()
    total = (float(g["seconds"].sum()) + float(others["seconds"].sum())) if timed else None
    out = {}
    for alg, ga in g.groupby("algorithm"):
        sec = float(ga["seconds"].sum()) if timed else None
        out[str(alg)] = {"grid_cells": int(len(ga)),
                         "chosen_cells": int((kept["algorithm"] == alg).sum()),
                         "grid_seconds": sec,
                         "share": sec / total if timed and total else None}
    return out


def read_verdicts(run: str | Path) -> list[Verdict]:
    """RUN/verdicts.json as Verdicts."""
    return [Verdict(**v) for v in json.loads((Path(run) / "verdicts.json").read_text())]


__all__ = [
    "Report", "StudyLearners", "Verdict", "build_report", "compute_verdicts", "loglog_slope",
    "mean_ci", "read_verdicts", "table1", "user_study_table",
]
