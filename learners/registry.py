"""Make a learner from its public name, the name that study results record.

Names: ``tpp`` (all features), ``tpp:<group>`` for each feature group of
:data:`coactive.simulation.feature_layout.GROUP_NAMES`, ``mmp-online``, ``oracle-svm``, ``manual``,
``geometric``, and the pre-trained variants ``tpp-pretrained``, ``tpp:<group>-pretrained`` and
``mmp-online-pretrained``. A pre-trained variant needs its prior: ``initial_weights=`` (weights
learned elsewhere) or ``history=`` (other tasks' feedback, an iterable of
``(candidate_set, shown, feedback_phi)``, replayed through :meth:`Learner.fit_feedback`); asking
for one with neither is an error rather than a silently untrained learner.
"""

from __future__ import annotations

from coactive.errors import ConfigError
from coactive.learners.base import Learner
from coactive.learners.baselines import Geometric, ManualPlanner
from coactive.learners.mmp import MMPOnline
from coactive.learners.oracle import OracleSVM
from coactive.learners.tpp import TPP
from coactive.simulation.feature_layout import GROUP_NAMES

PRETRAINED_SUFFIX = "-pretrained"

LEARNER_NAMES: tuple[str, ...] = (
    "tpp",
    *(f"tpp:{g}" for g in GROUP_NAMES),
    "mmp-online",
    "oracle-svm",
    "manual",
    "geometric",
    "tpp-pretrained",
    *(f"tpp:{g}-pretrained" for g in GROUP_NAMES),
    "mmp-online-pretrained",
)
"""Every public name :func:`make_learner` accepts."""


def make_learner(name: str, **kwargs) -> Learner:
    """The learner called ``name``, with ``kwargs`` passed to its constructor.

    For ``-pretrained`` names, ``history=`` is taken out of ``kwargs`` and used to pre-train.
    """
    if name not in LEARNER_NAMES:
        raise ConfigError(f"unknown learner {name!r}; known: {', '.join(LEARNER_NAMES)}")
    history = kwargs.pop("history", None)
    pretrained = name.endswith(PRETRAINED_SUFFIX)
    base = name.removesuffix(PRETRAINED_SUFFIX)
    if history is not None and not pretrained:
        raise ConfigError(f"history= is only for pre-trained learners, not {name!r}")
    if pretrained and history is None and kwargs.get("initial_weights") is None:
        raise ConfigError(f"{name!r} needs its prior: pass initial_weights= or history=")
    if base == "tpp" or base.startswith("tpp:"):
        features = base.partition(":")[2] or "all"
        if "features" in kwargs and kwargs["features"] != features:
            raise ConfigError(f"{name!r} fixes features={features!r}; got {kwargs['features']!r}")
        kwargs["features"] = features
        learner: Learner = TPP(**kwargs)
    elif base == "mmp-online":
        learner = MMPOnline(**kwargs)
    elif base == "oracle-svm":
        learner = OracleSVM(**kwargs)
    elif base == "manual":
        learner = ManualPlanner(**kwargs)
    else:
        learner = Geometric(**kwargs)
    if history is not None:
        learner.fit_feedback(history)
    return learner


__all__ = ["LEARNER_NAMES", "PRETRAINED_SUFFIX", "make_learner"]
