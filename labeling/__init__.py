"""labeling stage: simulated users (hidden preference models, coactive feedback with noise,
Likert labellers), the regret bound, contract checkers, and the web service for people.

Names are imported lazily, so that ``coactive --help`` does not pay for numpy and friends.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "FeedbackSource": "coactive.labeling.base",
    "Labeller": "coactive.labeling.base",
    "PreferenceModel": "coactive.labeling.base",
    "UserCapabilities": "coactive.labeling.base",
    "UserSpec": "coactive.labeling.registry",
    "register": "coactive.labeling.registry",
    "normalised": "coactive.labeling.base",
    "spread": "coactive.labeling.base",
    "PERSONAS": "coactive.labeling.preferences",
    "ExpertUser": "coactive.labeling.preferences",
    "LinearUser": "coactive.labeling.preferences",
    "Persona": "coactive.labeling.preferences",
    "make_user": "coactive.labeling.preferences",
    "FeedbackEvent": "coactive.labeling.feedback",
    "NoiseModel": "coactive.labeling.feedback",
    "SimulatedUser": "coactive.labeling.feedback",
    "ZeroGEditor": "coactive.labeling.feedback",
    "LikertLabeller": "coactive.labeling.likert",
    "RatingsUser": "coactive.labeling.ratings_user",
    "Source": "coactive.labeling.sources",
    "parse_source": "coactive.labeling.sources",
    "human_ratings": "coactive.labeling.sources",
    "label_dataset": "coactive.labeling.likert",
    "measured_R": "coactive.labeling.bound",
    "regret_bound": "coactive.labeling.bound",
    "check_determinism": "coactive.labeling.checks",
    "check_user": "coactive.labeling.checks",
    "synthetic_candidate_set": "coactive.labeling.checks",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'labeling' has no attribute {name!r}") from None
    return getattr(importlib.import_module(module), name)
