"""The four experiments of MISSION.md as study presets (the base a config file and flags refine).

Each preset is a mapping of :class:`coactive.reports.study.StudyConfig` fields. ``table1`` is the
paper's Table 1 (untrained, 20 rounds, every algorithm and feature group, the simulated expert,
re-rank feedback); ``generalization`` its Fig. 4 (pre-trained vs untrained on the ``~object``,
``~env`` and ``~both`` variants); ``regret-bound`` the new study of the bound (a linear user,
alpha-informative feedback, several alpha and noise levels, hundreds of rounds, on a context
stream: each round a task drawn from all of them with 30 fresh candidates from a pool of at
least 500 per task, so that the regret does not collapse to zero once a task is learned);
``user-study`` the analogue of Table 2 (five simulated personas, ten tasks, re-rank and zero-G
feedback until satisfied).

The expert presets give the simulated expert a little perception noise (sigma 0.1 of the
task's score spread): a noiseless expert answers every seed identically, and the paper's
expert was a person, so the spread over seeds is the spread over plausible feedback.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

from coactive.errors import ConfigError
from coactive.labeling.preferences import USER_STUDY

TPP_GROUPS: tuple[str, ...] = (
    "tpp:object-object", "tpp:robot-arm", "tpp:object-trajectory", "tpp:object-environment",
)
"""TPP on one feature group each, in the paper's Table 1 row order."""

TABLE1_ALGORITHMS: tuple[str, ...] = (
    "geometric", "geometric-planner", "manual", *TPP_GROUPS, "tpp", "mmp-online")
"""The rows of the paper's Table 1, in its order (its Geometric in both readings)."""

USER_STUDY_PERSONAS: tuple[str, ...] = USER_STUDY
"""The five simulated users of the user-study preset (:data:`coactive.labeling.preferences.
USER_STUDY`, people with conflicting priorities; PERSONAS also holds the paper's single expert,
``default``)."""

PRESETS: MappingProxyType[str, MappingProxyType[str, Any]] = MappingProxyType({
    "table1": MappingProxyType({
        "study": "table1",
        "algorithms": TABLE1_ALGORITHMS,
        "user": "expert",
        "feedback": "rerank",
        "noises": (0.1,),
        "rounds": 20,
        "seeds": 10,
        "ndcg_gain": "exponential",
    }),
    "generalization": MappingProxyType({
        "study": "generalization",
        "algorithms": ("tpp-pretrained", "tpp", "mmp-online-pretrained", "mmp-online",
                       "oracle-svm", "manual"),
        "user": "expert",
        "feedback": "rerank",
        "noises": (0.1,),
        "rounds": 20,
        "seeds": 5,
        "variants": ("object", "env", "both"),
        "pretrain_on": "paper",
        "ndcg_gain": "exponential",
    }),
    "regret-bound": MappingProxyType({
        "study": "regret-bound",
        "algorithms": ("tpp", "mmp-online"),
        "user": "linear",
        "feedback": "alpha",
        "alphas": (0.1, 0.25, 0.5, 1.0),
        "noises": (0.0, 0.1, 0.3),
        "rounds": 400,
        "seeds": 5,
        "context": "stream",
        "subsample": 30,
        "min_pool": 500,
    }),
    "user-study": MappingProxyType({
        "study": "user-study",
        "algorithms": ("tpp",),
        "user": "expert",
        "personas": USER_STUDY_PERSONAS,
        "feedback": "rerank+zerog",
        "noises": (0.1,),
        "rounds": 20,
        "seeds": 3,
        "max_tasks": 10,
        "until_satisfied": True,
        "rerank_depth": 5,
    }),
})
"""Preset name -> StudyConfig fields."""


PAPER_TABLE1: MappingProxyType[str, tuple[tuple[float, float], ...]] = MappingProxyType({
    "geometric": ((0.46, 0.48), (0.45, 0.39), (0.31, 0.30), (0.40, 0.39)),
    "geometric-planner": ((0.46, 0.48), (0.45, 0.39), (0.31, 0.30), (0.40, 0.39)),
    "manual": ((0.61, 0.62), (0.77, 0.77), (0.33, 0.31), (0.57, 0.57)),
    "tpp:object-object": ((0.68, 0.68), (0.80, 0.79), (0.79, 0.73), (0.76, 0.74)),
    "tpp:robot-arm": ((0.82, 0.77), (0.78, 0.72), (0.80, 0.69), (0.80, 0.73)),
    "tpp:object-trajectory": ((0.85, 0.81), (0.88, 0.84), (0.85, 0.72), (0.86, 0.79)),
    "tpp:object-environment": ((0.70, 0.69), (0.75, 0.74), (0.81, 0.65), (0.75, 0.69)),
    "tpp": ((0.88, 0.84), (0.90, 0.85), (0.90, 0.80), (0.89, 0.83)),
    "mmp-online": ((0.47, 0.50), (0.54, 0.56), (0.33, 0.30), (0.45, 0.46)),
})
"""The paper's Table 1 (Jain et al. 2013): (nDCG@1, nDCG@3) per activity type (manipulation,
environment, human centric) and the mean, per algorithm of the ``table1`` preset (its one
Geometric row beside both of our readings of it)."""

PAPER_TABLE2: tuple[tuple[tuple[float, float], ...], ...] = (
    ((5.4, 4.1), (3.3, 3.4), (7.8, 4.9), (3.8, 0.6), (4.0, 1.4)),
    ((1.8, 1.0), (1.7, 1.3), (4.6, 1.7), (4.3, 1.2), (3.6, 1.2)),
    ((2.9, 0.8), (2.0, 2.0), (5.0, 2.9), (4.4, 0.7), (3.2, 1.2)),
    ((3.2, 2.0), (1.5, 0.9), (5.3, 1.9), (3.0, 1.2), (3.7, 1.0)),
    ((3.6, 1.0), (1.9, 2.1), (5.0, 2.3), (3.5, 1.3), (3.3, 0.6)),
)
"""The paper's Table 2 (its user study): per user, mean (sd) of # re-rank feedback, # zero-G
feedback, time in minutes, and the learned trajectories' self and cross scores (1-5)."""

PAPER_REFERENCES: MappingProxyType[str, Any] = MappingProxyType({
    "table1": PAPER_TABLE1,
    "user-study": PAPER_TABLE2,
})
"""Study name -> the paper's numbers the report prints beside that study's table."""


def paper_reference(study: str) -> Any:
    """The paper's table for a study of that name (None: the paper has none)."""
    return PAPER_REFERENCES.get(study)


def preset(name: str) -> dict[str, Any]:
    """A copy of preset ``name``'s fields; an unknown name raises :class:`ConfigError`."""
    try:
        return dict(PRESETS[name])
    except KeyError:
        raise ConfigError(f"unknown preset {name!r}; known: {', '.join(PRESETS)}") from None


__all__ = [
    "PAPER_REFERENCES", "PAPER_TABLE1", "PAPER_TABLE2", "PRESETS", "TABLE1_ALGORITHMS",
    "TPP_GROUPS", "USER_STUDY_PERSONAS", "paper_reference", "preset",
]
