"""How people rate: each labeller's bias and scale, a consensus that can correct for them, and
each labeller's agreement with the others and with themselves.

The model behind bias and scale (fitted over everything each person rated)::

    r[l, j] - mu = bias[l] + scale[l] * z[j] + noise

with ``mu`` the mean of all ratings, ``z[j]`` trajectory j's latent quality and, so that the
model is identified, ``z`` averaging 0 over the ratings and the scales' geometric mean 1: a
bias is in rating points *relative to the mean rating* (with everyone rating the same
trajectories, relative to the average labeller), and a scale of 1.2 spreads ratings 20% wider
than the average labeller does. It is fitted by alternating least squares, except that a
scale is the ratio of the spreads of the labeller's ratings and of the latent qualities of
what they rated (a reduced-major-axis slope): a regression slope would shrink with the
labeller's noise, or with how much they disagree with the others, and the calibration would
then inflate exactly the ratings it should trust least. A labeller with fewer than
:data:`MIN_OVERLAP` ratings of trajectories someone else also rated cannot be compared with
anyone: they keep bias 0 and scale 1, and are reported as not calibrated.

A *consensus* (:class:`Consensus`) keeps, for every trajectory, the ratings of the people who
rated it -- as given (``mean``) or with each person's bias and scale removed (``calibrated``:
``mu + (r - mu - bias) / scale``, clipped to 1..5) -- so that a gain function can be applied to
each rating before averaging (with exponential gains the consensus gain is the mean of
2^r - 1, not 2^mean(r) - 1). A trajectory rated by a single person takes that person's
(calibrated) rating. Repeats (the service's unannounced re-showings) never enter it.

:func:`labeller_quality` is ``coactive labels quality``: per labeller, counts, bias and scale,
agreement with the consensus of the others (Spearman's rho against the others' mean, over the
trajectories others rated too) and self-consistency on repeats (exact agreement, mean absolute
change, test-retest Krippendorff's alpha).
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from coactive.atomic import atomic_write_bytes
from coactive.errors import ConfigError, DatasetError
from coactive.learners.metrics import rating_gain

CONSENSUS_METHODS: tuple[str, ...] = ("mean", "calibrated")
MIN_OVERLAP = 5
"""Ratings of shared trajectories a labeller needs before their bias and scale are fitted."""
SCALE_RANGE = (0.2, 5.0)
"""A fitted scale is kept inside this range (a labeller who uses one rating only has no
scale to speak of)."""


@dataclass(frozen=True)
class LabellerEffects:
    """Each labeller's fitted bias and scale (module docstring)."""

    centre: float
    """mu: the mean of all ratings the fit saw."""
    bias: Mapping[str, float]
    """Rating points relative to the mean rating (module docstring)."""
    scale: Mapping[str, float]
    """How widely they spread their ratings, relative to the average labeller (1)."""
    overlap: Mapping[str, int]
    """How many of their ratings are of trajectories someone else rated too."""
    calibrated: Mapping[str, bool]
    """Whether their bias and scale were fitted (enough overlap) or left at 0 and 1."""
    iterations: int = 0
    """Alternating least-squares iterations the fit took."""

    def apply(self, labeller: str, ratings: np.ndarray | Sequence[float]) -> np.ndarray:
        """``ratings`` of ``labeller`` with their bias and scale removed, clipped to 1..5."""
        r = np.asarray(ratings, dtype=np.float64)
        b = float(self.bias.get(labeller, 0.0))
        s = float(self.scale.get(labeller, 1.0))
        return np.clip(self.centre + (r - self.centre - b) / s, 1.0, 5.0)

    def as_dict(self) -> dict[str, Any]:
        return {"centre": self.centre,
                "labellers": {lab: {"bias": self.bias[lab], "scale": self.scale[lab],
                                    "overlap": self.overlap[lab],
                                    "calibrated": self.calibrated[lab]}
                              for lab in sorted(self.bias)}}


def fit_effects(ratings: pd.DataFrame, *, min_overlap: int = MIN_OVERLAP,
                max_iter: int = 500, tol: float = 1e-10) -> LabellerEffects:
    """Fit every labeller's bias and scale on ``ratings`` (:func:`coactive.labeling.sources.
    human_ratings`: one rating per labeller and trajectory)."""
    if ratings.empty:
        raise DatasetError("no ratings to fit labeller bias and scale on")
    who = sorted(ratings["labeller"].unique())
    what = sorted(ratings["trajectory_id"].unique())
    li = {w: i for i, w in enumerate(who)}
    ti = {t: j for j, t in enumerate(what)}
    lab = ratings["labeller"].map(li).to_numpy()
    traj = ratings["trajectory_id"].map(ti).to_numpy()
    r = ratings["rating"].to_numpy(np.float64)
    mu = float(r.mean())
    y = r - mu
    n_raters = np.bincount(traj, minlength=len(what))
    shared = n_raters[traj] >= 2
    overlap = np.bincount(lab[shared], minlength=len(who))
    fit = overlap >= min_overlap
    a = np.zeros(len(who))
    s = np.ones(len(who))
    z = np.bincount(traj, weights=y, minlength=len(what)) / np.maximum(n_raters, 1)
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 (recorded below)
        old = (a.copy(), s.copy())
        for i in np.flatnonzero(fit):
            m = (lab == i) & shared
            x, yy = z[traj[m]], y[m]
            sx = float(np.std(x))
            if sx > 1e-6:  # a reduced-major-axis slope: noise does not shrink it
                s[i] = float(np.clip(np.std(yy) / sx, *SCALE_RANGE))
            a[i] = float(np.mean(yy - s[i] * x))
        if fit.any():
            # identifying the scale: geometric-mean scale 1 (module docstring)
            d = float(np.exp(np.mean(np.log(s[fit]))))
            s = np.where(fit, s / d, 1.0)
            a = np.where(fit, a, 0.0)
        # each trajectory's latent quality, given everyone's bias and scale, centred over the
        # ratings (which identifies the biases' level: a bias does not move with a scale)
        num = np.bincount(traj, weights=s[lab] * (y - a[lab]), minlength=len(what))
        den = np.bincount(traj, weights=s[lab] ** 2, minlength=len(what))
        z = num / np.maximum(den, 1e-12)
        z -= float(np.mean(z[traj]))
        if max(np.max(np.abs(a - old[0])), np.max(np.abs(s - old[1]))) < tol:
            break
    return LabellerEffects(
        centre=mu, bias={w: float(a[i]) for w, i in li.items()},
        scale={w: float(s[i]) for w, i in li.items()},
        overlap={w: int(overlap[i]) for w, i in li.items()},
        calibrated={w: bool(fit[i]) for w, i in li.items()}, iterations=it)


@dataclass(frozen=True)
class Consensus:
    """Per trajectory, the ratings that make its consensus (module docstring)."""

    method: str
    """``mean`` (ratings as given) or ``calibrated`` (bias and scale removed)."""
    per_trajectory: Mapping[str, tuple[float, ...]]
    """trajectory id -> the (calibrated) rating of each person who rated it."""
    effects: LabellerEffects | None = None
    """The labellers' fitted bias and scale (``calibrated`` only)."""
    task_of: Mapping[str, str] = field(default_factory=dict)
    """trajectory id -> its task."""

    def raters(self, trajectory_id: str) -> int:
        return len(self.per_trajectory.get(trajectory_id, ()))

    def rating(self, trajectory_id: str) -> float:
        """The mean (calibrated) rating: what a ratings user's s* is."""
        return float(np.mean(self.per_trajectory[trajectory_id]))

    def gain(self, trajectory_id: str, kind: str = "linear") -> float:
        """The consensus gain: the mean of the raters' gains (``kind`` of
        :func:`coactive.learners.metrics.rating_gain`)."""
        return float(np.mean(rating_gain(self.per_trajectory[trajectory_id], kind)))

    def ratings(self, trajectory_ids: Sequence[str]) -> np.ndarray:
        return np.array([self.rating(t) for t in trajectory_ids], dtype=np.float64)

    def gains(self, trajectory_ids: Sequence[str], kind: str = "linear") -> np.ndarray:
        return np.array([self.gain(t, kind) for t in trajectory_ids], dtype=np.float64)


def consensus(ratings: pd.DataFrame, method: str = "mean",
              effects: LabellerEffects | None = None) -> Consensus:
    """The consensus of ``ratings`` (one rating per labeller and trajectory). ``calibrated``
    fits the labellers' effects on ``ratings`` unless ``effects`` are given."""
    if method not in CONSENSUS_METHODS:
        raise ConfigError(f"consensus must be one of {CONSENSUS_METHODS}, got {method!r}")
    df = ratings
    if method == "calibrated":
        effects = effects if effects is not None else fit_effects(ratings)
        df = ratings.copy()
        for lab, idx in df.groupby("labeller").groups.items():
            df.loc[idx, "rating"] = effects.apply(str(lab), df.loc[idx, "rating"].to_numpy())
    else:
        effects = None
    per = {str(t): tuple(float(x) for x in g["rating"].to_numpy())
           for t, g in df.groupby("trajectory_id", sort=True)}
    task_of = dict(zip(df["trajectory_id"].astype(str), df["task_id"].astype(str), strict=True))
    return Consensus(method=method, per_trajectory=per, effects=effects, task_of=task_of)


# ---------------------------------------------------------------------------- per labeller


def _alpha(units: list[str], raters: list[str], values: list[float]) -> float | None:
    from coactive.labeling.service.agreement import ordinal_alpha

    return ordinal_alpha(raters, units, [int(round(v)) for v in values])


def agreement(ratings: pd.DataFrame) -> dict[str, Any]:
    """Krippendorff's ordinal alpha over the trajectories two or more people rated, with how
    many there are (``alpha`` None when undefined)."""
    n = ratings.groupby("trajectory_id")["labeller"].nunique()
    pairable = int((n >= 2).sum())
    alpha = _alpha(ratings["trajectory_id"].astype(str).tolist(),
                   ratings["labeller"].astype(str).tolist(),
                   ratings["rating"].tolist()) if pairable else None
    return {"alpha": alpha, "trajectories": pairable, "people": int(ratings["labeller"].nunique())}


def self_consistency(pairs: pd.DataFrame) -> dict[str, dict[str, Any]]:
    """Per labeller, test-retest agreement on repeats (:func:`coactive.labeling.sources.
    repeat_pairs`): count, exact agreement share, mean absolute change, ordinal alpha."""
    out: dict[str, dict[str, Any]] = {}
    for lab, g in pairs.groupby("labeller"):
        o, r = g["original"].to_numpy(np.float64), g["repeat"].to_numpy(np.float64)
        units = [f"{t}#{k}" for k, t in enumerate(g["trajectory_id"])]
        alpha = _alpha(units * 2, ["first"] * len(g) + ["again"] * len(g),
                       [*o.tolist(), *r.tolist()]) if len(g) >= 2 else None
        out[str(lab)] = {"repeats": len(g), "exact": float(np.mean(o == r)),
                         "mean_abs_change": float(np.mean(np.abs(o - r))), "alpha": alpha}
    return out


@dataclass(frozen=True)
class LabellerQuality:
    """One labeller's row of ``coactive labels quality``."""

    labeller: str
    """The labeller's name."""
    ratings: int
    """Ratings (repeats not counted)."""
    repeats: int
    """Repeats they answered."""
    bias: float
    """Rating points relative to the average labeller (:class:`LabellerEffects`)."""
    scale: float
    """Spread relative to the average labeller."""
    calibrated: bool
    """Whether bias and scale were fitted (enough overlap with others)."""
    shared: int
    """Ratings of trajectories someone else rated too."""
    rho_consensus: float | None
    """Spearman's rho of their ratings against the mean of the others' (None: too few)."""
    mae_consensus: float | None
    """Mean absolute difference from the others' mean rating."""
    exact_repeat: float | None
    """Share of repeats given the same rating again."""
    change_repeat: float | None
    """Mean absolute change on repeats."""
    alpha_repeat: float | None
    """Test-retest ordinal alpha over their repeats (None: undefined)."""


def labeller_quality(labels: Any) -> tuple[list[LabellerQuality], dict[str, Any]]:
    """Per labeller quality of a ``labels`` table (module docstring), and a summary (the
    agreement between labellers, the effects' centre)."""
    from scipy.stats import spearmanr

    from coactive.labeling.sources import human_ratings, repeat_pairs

    ratings = human_ratings(labels, "human")
    if ratings.empty:
        raise DatasetError("no human ratings in this dataset: nothing to assess")
    effects = fit_effects(ratings)
    consistency = self_consistency(repeat_pairs(labels))
    by_traj = ratings.groupby("trajectory_id")["rating"]
    total, count = by_traj.transform("sum"), by_traj.transform("count")
    others = (total - ratings["rating"]) / (count - 1).replace(0, np.nan)
    rows = []
    for lab, g in ratings.groupby("labeller"):
        o = others.loc[g.index]
        ok = o.notna()
        rho = mae = None
        if ok.sum() >= 3:
            x, y = g.loc[ok, "rating"].to_numpy(), o[ok].to_numpy()
            if np.ptp(x) > 0 and np.ptp(y) > 0:
                rho = float(spearmanr(x, y).statistic)
            mae = float(np.mean(np.abs(x - y)))
        c = consistency.get(str(lab), {})
        rows.append(LabellerQuality(
            labeller=str(lab), ratings=len(g), repeats=int(c.get("repeats", 0)),
            bias=effects.bias[lab], scale=effects.scale[lab],
            calibrated=effects.calibrated[lab], shared=effects.overlap[lab],
            rho_consensus=rho, mae_consensus=mae, exact_repeat=c.get("exact"),
            change_repeat=c.get("mean_abs_change"), alpha_repeat=c.get("alpha")))
    summary = {"agreement": agreement(ratings), "centre": effects.centre,
               "ratings": len(ratings), "repeats": int(sum(r.repeats for r in rows))}
    return rows, summary


def plot_quality(rows: Sequence[LabellerQuality], path: str | Path) -> Path:
    """Bias, scale and self-consistency per labeller, as bars (a PNG at ``path``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    names = [r.labeller for r in rows]
    x = np.arange(len(rows))
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    axes[0].bar(x, [r.bias for r in rows], color="#4477aa")
    axes[0].axhline(0, color="k", lw=0.8)
    axes[0].set_title("bias (rating points vs the mean rating)")
    axes[1].bar(x, [r.scale for r in rows], color="#66aa55")
    axes[1].axhline(1, color="k", lw=0.8)
    axes[1].set_title("scale (1 = average labeller)")
    axes[2].bar(x, [np.nan if r.exact_repeat is None else r.exact_repeat for r in rows],
                color="#cc6677")
    axes[2].set_ylim(0, 1)
    axes[2].set_title("same rating on repeats (share)")
    for ax in axes:
        ax.set_xticks(x, names, rotation=30, ha="right")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path


def fmt(x: float | None, digits: int = 2) -> str:
    """A number for a table ('-' for None or NaN)."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{x:.{digits}f}"


__all__ = ["CONSENSUS_METHODS", "MIN_OVERLAP", "Consensus", "LabellerEffects",
           "LabellerQuality", "agreement", "consensus", "fit_effects", "fmt", "labeller_quality",
           "plot_quality", "self_consistency"]
