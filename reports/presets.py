"""The four experiments of MISSION.md as study presets (the base a config file and flags refine).

Each preset is a mapping of :class:`coactive.reports.study.StudyConfig` fields. ``table1`` is the
paper's Table 1 (untrained, 20 rounds, every algorithm and feature group, the simulated expert,
re-rank feedback); ``generalization`` its Fig. 4 (pre-trained vs untrained on the ``~object``,
``~env`` and ``~both`` variants); ``regret-bound`` the new study of the bound (a linear user,
alpha-informative feedback, several alpha and noise levels, hundreds of rounds);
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

TPP_GROUPS: tuple[str, ...] = (
    "tpp:object-object", "tpp:robot-arm", "tpp:object-trajectory", "tpp:object-environment",
)
"""TPP on one feature group each, in the paper's Table 1 row order."""

TABLE1_ALGORITHMS: tuple[str, ...] = ("geometric", "manual", *TPP_GROUPS, "tpp", "mmp-online")
"""The rows of the paper's Table 1, in its order."""

USER_STUDY_PERSONAS: tuple[str, ...] = (
    "cautious", "efficient", "smooth", "safety-first", "upright")
"""The five simulated users of the user-study preset (names of
:data:`coactive.labeling.preferences.PERSONAS`, which also holds the paper's single expert,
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
        "subsample": 0,
    }),
    "user-study": MappingProxyType({
        "study": "user-study",
        "algorithms": ("tpp",),
        "user": "expert",
        "personas": USER_STUDY_PERSONAS,
        "feedback": "rerank+zerog",
        "rounds": 20,
        "seeds": 3,
        "max_tasks": 10,
        "until_satisfied": True,
        "rerank_depth": 5,
    }),
})
"""Preset name -> StudyConfig fields."""


def preset(name: str) -> dict[str, Any]:
    """A copy of preset ``name``'s fields; an unknown name raises :class:`ConfigError`."""
    try:
        return dict(PRESETS[name])
    except KeyError:
        raise ConfigError(f"unknown preset {name!r}; known: {', '.join(PRESETS)}") from None


__all__ = ["USER_STUDY_PERSONAS", "PRESETS", "TABLE1_ALGORITHMS", "TPP_GROUPS", "preset"]
