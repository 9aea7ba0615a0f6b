"""How differently the expert personas judge, measured on candidate sets without any learner.

The user-study experiment can only show personalisation (a user's learned trajectories scoring
higher by their own preferences than by the others') if the personas disagree about which
trajectories are good. :func:`persona_agreement` measures that directly: for every task it
scores the candidates with each persona, takes the rank correlation (Spearman or Kendall)
between every pair of personas over those candidates, and records whether their best
candidates differ. Across tasks it reports the median correlation and the fraction of tasks
whose best candidates differ, per pair. The issue's target for the five user-study personas
(:data:`coactive.labeling.preferences.USER_STUDY`) is a median pairwise correlation of at most
0.6; the paper's five users differed "marginally" (a mean |self - cross| of 0.6 Likert points).

``python -m coactive.labeling.personas DATASET`` prints the table for a dataset.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from coactive.errors import ConfigError
from coactive.labeling.preferences import USER_STUDY, ExpertUser, Persona, get_persona

if TYPE_CHECKING:  # pragma: no cover
    from coactive.datasets.candidates import CandidateSet

METHODS: tuple[str, ...] = ("spearman", "kendall")
"""Rank correlations :func:`persona_agreement` can use."""


@dataclass(frozen=True, eq=False)
class PersonaAgreement:
    """Pairwise agreement of personas' scores over the candidates of each task."""

    personas: tuple[str, ...]
    """Persona names, the order of the matrices' rows and columns."""
    task_ids: tuple[str, ...]
    """The tasks measured, the order of ``per_task``'s first axis."""
    method: str
    """``spearman`` or ``kendall``."""
    per_task: np.ndarray
    """(tasks, P, P) the rank correlation of two personas' scores over the task's candidates
    (NaN where a persona scores every candidate alike)."""
    best_same: np.ndarray
    """(tasks, P, P) bool: the two personas' best candidates are the same trajectory."""

    def __post_init__(self) -> None:
        t, p = len(self.task_ids), len(self.personas)
        for name in ("per_task", "best_same"):
            a = np.asarray(getattr(self, name))
            if a.shape != (t, p, p):
                raise ConfigError(f"{name} must be ({t}, {p}, {p}), got {a.shape}")

    @property
    def correlation(self) -> np.ndarray:
        """(P, P) the median over tasks of the pairwise rank correlation (NaNs left out)."""
        with warnings.catch_warnings():  # a pair that is NaN on every task stays NaN
            warnings.simplefilter("ignore", RuntimeWarning)
            out = np.nanmedian(self.per_task, axis=0)
        np.fill_diagonal(out, 1.0)
        return out

    @property
    def best_differ(self) -> np.ndarray:
        """(P, P) the fraction of tasks on which the two personas' best candidates differ."""
        return (~np.asarray(self.best_same, dtype=bool)).mean(axis=0)

    def pairs(self) -> list[tuple[str, str, float, float]]:
        """(persona a, persona b, median correlation, best-differ rate) for each pair a < b."""
        c, b = self.correlation, self.best_differ
        p = len(self.personas)
        return [
            (self.personas[i], self.personas[j], float(c[i, j]), float(b[i, j]))
            for i in range(p)
            for j in range(i + 1, p)
        ]

    @property
    def median_pairwise(self) -> float:
        """The median over persona pairs of their median correlation (the issue's target:
        at most 0.6)."""
        vals = [r for _, _, r, _ in self.pairs() if not math.isnan(r)]
        return float(np.median(vals)) if vals else math.nan

    @property
    def mean_best_differ(self) -> float:
        """The mean over persona pairs of their best-differ rate."""
        vals = [d for _, _, _, d in self.pairs()]
        return float(np.mean(vals)) if vals else math.nan

    def to_markdown(self) -> str:
        """The two matrices as Markdown tables, with the summary line."""
        names = self.personas

        def table(m: np.ndarray, title: str) -> list[str]:
            head = f"| {title} | " + " | ".join(names) + " |"
            rule = "|---|" + "---:|" * len(names)
            rows = [
                f"| {a} | " + " | ".join(f"{v:.2f}" for v in m[i]) + " |"
                for i, a in enumerate(names)
            ]
            return [head, rule, *rows]

        lines = table(self.correlation, f"median {self.method} over tasks")
        lines += ["", *table(self.best_differ, "best candidates differ (share of tasks)"), ""]
        lines.append(
            f"Median pairwise correlation {self.median_pairwise:.2f} (target <= 0.6); best "
            f"candidates differ on {self.mean_best_differ:.0%} of tasks on average over pairs "
            f"({len(self.task_ids)} tasks)."
        )
        return "\n".join(lines)


def _rank_correlation(x: np.ndarray, y: np.ndarray, method: str) -> float:
    from scipy.stats import kendalltau, spearmanr

    if np.ptp(x) == 0 or np.ptp(y) == 0:
        return math.nan
    f = spearmanr if method == "spearman" else kendalltau
    return float(f(x, y).statistic)


def persona_agreement(
    sets: Iterable[CandidateSet],
    personas: Sequence[str | Persona] = USER_STUDY,
    *,
    method: str = "spearman",
    use_fk: bool = True,
) -> PersonaAgreement:
    """Rank correlations and best-candidate differences between ``personas``' scores.

    ``sets``: candidate sets with their trajectories loaded (the expert judges motion);
    ``personas``: names of :data:`~coactive.labeling.preferences.PERSONAS` or
    :class:`~coactive.labeling.preferences.Persona` objects, at least two;
    ``method``: ``spearman`` or ``kendall``; ``use_fk``: as for
    :class:`~coactive.labeling.preferences.ExpertUser`.
    """
    if method not in METHODS:
        raise ConfigError(f"method must be one of {METHODS}, got {method!r}")
    ps = [get_persona(p) for p in personas]
    names = tuple(p.name for p in ps)
    if len(ps) < 2:
        raise ConfigError(f"persona agreement needs at least two personas, got {names}")
    if len(set(names)) != len(names):
        raise ConfigError(f"personas listed twice: {names}")
    users = [ExpertUser(p, use_fk=use_fk) for p in ps]
    task_ids, per_task, best_same = [], [], []
    for cs in sets:
        if cs.n < 2:
            raise ConfigError(f"task {cs.task_id}: rank correlation needs >= 2 candidates")
        s = np.stack([np.asarray(u.score(cs), dtype=np.float64) for u in users])
        best = s.argmax(axis=1)
        r = np.eye(len(ps))
        for i in range(len(ps)):
            for j in range(i + 1, len(ps)):
                r[i, j] = r[j, i] = _rank_correlation(s[i], s[j], method)
        task_ids.append(cs.task_id)
        per_task.append(r)
        best_same.append(best[:, None] == best[None, :])
    if not task_ids:
        raise ConfigError("persona agreement needs at least one candidate set")
    return PersonaAgreement(
        personas=names,
        task_ids=tuple(task_ids),
        method=method,
        per_task=np.array(per_task),
        best_same=np.array(best_same),
    )


def describe_personas(personas: Sequence[str | Persona] = USER_STUDY) -> str:
    """One Markdown bullet per persona: its name and its description."""
    return "\n".join(f"- **{p.name}**: {p.description}" for p in map(get_persona, personas))


def main(argv: Sequence[str] | None = None) -> None:  # pragma: no cover - an entry point
    import argparse

    from coactive.datasets import Dataset

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dataset", help="dataset directory (coactive generate)")
    ap.add_argument("--persona", default=",".join(USER_STUDY), help="comma-separated personas")
    ap.add_argument("--method", choices=METHODS, default="spearman")
    args = ap.parse_args(argv)
    names = [n.strip() for n in args.persona.split(",") if n.strip()]
    sets = Dataset(args.dataset).candidate_sets(with_trajectories=True)
    print(describe_personas(names), end="\n\n")
    print(persona_agreement(sets, names, method=args.method).to_markdown())


if __name__ == "__main__":  # pragma: no cover
    main()


__all__ = ["METHODS", "PersonaAgreement", "describe_personas", "persona_agreement"]
