"""labeling stage: simulated users (hidden preference models, coactive feedback with noise,
Likert labellers), the regret bound, contract checkers, and the web service for people.

Names are imported lazily, so that ``coactive --help`` does not pay for numpy and friends.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "FeedbackSource": "labeling.base",
    "Labeller": "labeling.base",
    "PreferenceModel": "labeling.base",
    "normalised": "labeling.base",
    "spread": "labeling.base",
    "PERSONAS": "labeling.preferences",
    "ExpertUser": "labeling.preferences",
    "LinearUser": "labeling.preferences",
    "Persona": "labeling.preferences",
    "make_user": "labeling.preferences",
    "FeedbackEvent": "labeling.feedback",
    "NoiseModel": "labeling.feedback",
    "SimulatedUser": "labeling.feedback",
    "ZeroGEditor": "labeling.feedback",
    "LikertLabeller": "labeling.likert",
    "label_dataset": "labeling.likert",
    "measured_R": "labeling.bound",
    "regret_bound": "labeling.bound",
    "check_determinism": "labeling.checks",
    "check_user": "labeling.checks",
    "synthetic_candidate_set": "labeling.checks",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'labeling' has no attribute {name!r}") from None
    return getattr(importlib.import_module(module), name)
