"""The learner registry: every learner a study can name, with what the runner must know of it.

One list of names. Each entry is a :class:`LearnerSpec`: the name results record, how to build
the learner, its :class:`~coactive.learners.base.LearnerCapabilities` (declared by the
learner's class), a label for reports and where it comes from. The study runner, the report
and the CLI look learners up here and branch on capabilities only, never on a name.

Built-ins: ``tpp`` (all features) and ``tpp:<group>`` for each feature group of
:data:`coactive.simulation.feature_layout.GROUP_NAMES`, ``mmp-online``, ``oracle-svm``, ``manual``,
``geometric``. Every learner whose capabilities say it can be pre-trained from feedback also
gets ``NAME-pretrained``: the same learner, played after the same interaction on the study's
training tasks. Building a pre-trained name directly needs its prior: ``initial_weights=``
(weights learned elsewhere) or ``history=`` (other tasks' feedback, replayed through
:meth:`~coactive.learners.base.Learner.fit_feedback`); asking for one with neither is an error
rather than a silently untrained learner.

Third parties add learners without touching coactive, after Gymnasium's plugin registry:

- an installed package declares entry points in the group ``coactive.learners``
  (``name = "package.module:ClassOrFactory"``), loaded on first use; one that fails to import,
  breaks the contract or takes a built-in's name is reported by name with the reason
  (:func:`plugin_errors`, ``coactive learners list``) while every other learner still works;
- a notebook calls :func:`register` (``coactive.learners.register``).

A factory is a :class:`~coactive.learners.base.Learner` subclass or a callable returning one;
its capabilities are its ``capabilities`` attribute (a class attribute on the learner), its
report label an optional ``label`` attribute.
"""

from __future__ import annotations

import importlib.metadata
import inspect
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from coactive.errors import ConfigError, ContractError
from coactive.learners.base import Learner, LearnerCapabilities
from coactive.learners.baselines import Geometric, ManualPlanner, PlannerFirst
from coactive.learners.mmp import MMPOnline
from coactive.learners.oracle import OracleSVM
from coactive.learners.tpp import TPP, AveragedTPP
from coactive.simulation.feature_layout import GROUP_NAMES

ENTRY_POINT_GROUP = "coactive.learners"
PRETRAINED_SUFFIX = "-pretrained"
BUILT_IN = "built-in"


@dataclass(frozen=True)
class LearnerSpec:
    """One registered learner name."""

    name: str
    """The public name (the ``algorithm`` column)."""
    factory: Callable[..., Learner]
    """Builds the learner: a Learner subclass or a callable returning one."""
    capabilities: LearnerCapabilities
    """What the runner needs to know (declared by the learner)."""
    kwargs: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    """Constructor arguments this name fixes (``features="robot-arm"`` for ``tpp:robot-arm``)."""
    label: str = ""
    """How reports and plots call it."""
    description: str = ""
    """One line for ``coactive learners list``."""
    source: str = BUILT_IN
    """``built-in``, ``entry point of <distribution>``, or ``registered in-process``."""
    pretrained: bool = False
    """This name is pre-trained on the training tasks' feedback before its first round."""
    untrained: str | None = None
    """For a pre-trained name, the untrained learner it is compared with."""
    family: str = ""
    """Names sharing a family differ only in the features they use (``tpp`` and
    ``tpp:robot-arm``): reports compare a family's all-features learner with each group."""
    features: str = "all"
    """The feature group it ranks on (``all`` or a group of the feature layout)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "kwargs", MappingProxyType(dict(self.kwargs)))
        if not self.label:
            object.__setattr__(self, "label", self.name)
        if not self.family:
            object.__setattr__(self, "family", self.name)

    @property
    def built_in(self) -> bool:
        return self.source == BUILT_IN

    def make(self, **kwargs: Any) -> Learner:
        """The learner, with ``kwargs`` on top of the ones this name fixes. For a pre-trained
        name ``history=`` is taken out of ``kwargs`` and replayed."""
        history = kwargs.pop("history", None)
        if history is not None and not self.pretrained:
            raise ConfigError(f"history= is only for pre-trained learners, not {self.name!r}")
        for k, v in self.kwargs.items():
            if k in kwargs and kwargs[k] != v:
                raise ConfigError(f"{self.name!r} fixes {k}={v!r}; got {kwargs[k]!r}")
        learner = self.factory(**{**self.kwargs, **kwargs})
        if not isinstance(learner, Learner):
            raise ContractError(f"learner {self.name!r}: its factory returned "
                                f"{type(learner).__name__}, not a coactive.learners.Learner")
        # the name results record is the registry's (a variant like mmp-online-exact is an
        # MMPOnline whose own default name does not say which variant it is)
        learner.__dict__["_registered_name"] = self.name
        if history is not None:
            learner.fit_feedback(history)
        return learner

    def describe(self) -> dict[str, Any]:
        """Plain JSON: name, label, source and capabilities (for ``study.json`` and the CLI)."""
        return {"name": self.name, "label": self.label, "source": self.source,
                "description": self.description, "pretrained": self.pretrained,
                "untrained": self.untrained, "family": self.family, "features": self.features,
                "capabilities": self.capabilities.as_dict()}


_SPECS: dict[str, LearnerSpec] = {}
_PLUGIN_ERRORS: dict[str, str] = {}
_plugins_loaded = False


def _capabilities_of(factory: Any) -> LearnerCapabilities:
    caps = getattr(factory, "capabilities", None)
    if isinstance(caps, LearnerCapabilities):
        return caps
    if caps is not None:
        raise ContractError(f"{getattr(factory, '__name__', factory)!r}.capabilities must be a "
                            f"LearnerCapabilities, got {type(caps).__name__}")
    return type(factory()).capabilities  # a plain factory: ask what it builds


def _add(spec: LearnerSpec) -> None:
    old = _SPECS.get(spec.name)
    if old is not None:
        raise ConfigError(f"learner name {spec.name!r} is taken ({old.source}); "
                          f"choose another name")
    _SPECS[spec.name] = spec


def register(
    name: str,
    factory: Callable[..., Learner],
    *,
    kwargs: Mapping[str, Any] | None = None,
    label: str | None = None,
    description: str = "",
    capabilities: LearnerCapabilities | None = None,
    family: str | None = None,
    features: str = "all",
    source: str = "registered in-process",
) -> LearnerSpec:
    """Register a learner under ``name`` (and ``name-pretrained`` if it can be pre-trained from
    feedback); returns its spec. A name that is taken raises :class:`ConfigError`."""
    if not isinstance(name, str) or not name.strip() or name != name.strip() or "," in name:
        raise ConfigError(f"a learner name must be a non-empty string without commas or "
                          f"surrounding spaces, got {name!r}")
    if name.endswith(PRETRAINED_SUFFIX):
        raise ConfigError(f"{name!r}: names ending in {PRETRAINED_SUFFIX!r} are made by the "
                          f"registry for learners that can be pre-trained from feedback")
    if not callable(factory):
        raise ConfigError(f"learner {name!r}: factory must be a Learner class or a callable")
    if inspect.isclass(factory) and not issubclass(factory, Learner):
        raise ContractError(f"learner {name!r}: {factory.__name__} is not a subclass of "
                            f"coactive.learners.Learner")
    caps = capabilities if capabilities is not None else _capabilities_of(factory)
    label = label or getattr(factory, "label", None) or name
    spec = LearnerSpec(name=name, factory=factory, capabilities=caps, kwargs=kwargs or {},
                       label=label, description=description, source=source,
                       family=family or name, features=features)
    _add(spec)
    if caps.pretrain_from_feedback:
        _add(LearnerSpec(name=name + PRETRAINED_SUFFIX, factory=factory, capabilities=caps,
                         kwargs=kwargs or {}, label=f"{label} pre-trained",
                         description=f"{name}, pre-trained on the training tasks' feedback",
                         source=source, pretrained=True, untrained=name,
                         family=(family or name) + PRETRAINED_SUFFIX, features=features))
    return spec


def unregister(name: str) -> None:
    """Remove an in-process registration (and its pre-trained companion); built-ins stay."""
    spec = _SPECS.get(name)
    if spec is None:
        raise ConfigError(f"no learner {name!r} is registered")
    if spec.built_in:
        raise ConfigError(f"{name!r} is a built-in learner and cannot be removed")
    for n in (name, name + PRETRAINED_SUFFIX):
        _SPECS.pop(n, None)


def load_plugins(entry_points: Iterable[Any] | None = None) -> dict[str, str]:
    """Register the learners of installed packages (entry point group ``coactive.learners``);
    returns ``{name: reason}`` for those that could not be registered. Called once, lazily."""
    global _plugins_loaded
    _plugins_loaded = True
    eps = (importlib.metadata.entry_points(group=ENTRY_POINT_GROUP) if entry_points is None
           else entry_points)
    for ep in eps:
        dist = getattr(getattr(ep, "dist", None), "name", None) or "an installed package"
        try:
            factory = ep.load()
            register(ep.name, factory, source=f"entry point of {dist}",
                     description=(inspect.getdoc(factory) or "").split("\n")[0])
        except Exception as exc:  # a broken plugin must not break the others
            _PLUGIN_ERRORS[ep.name] = f"{type(exc).__name__}: {exc} (entry point {ep.value!r} " \
                                      f"of {dist})"
    return dict(_PLUGIN_ERRORS)


def _ensure_plugins() -> None:
    if not _plugins_loaded:
        load_plugins()


def plugin_errors() -> dict[str, str]:
    """Plugins that could not be registered, with the reason."""
    _ensure_plugins()
    return dict(_PLUGIN_ERRORS)


def spec(name: str) -> LearnerSpec:
    """The spec of learner ``name``; an unknown name raises :class:`ConfigError` listing the
    known ones (and why a plugin of that name is missing, if it failed to load)."""
    _ensure_plugins()
    try:
        return _SPECS[name]
    except KeyError:
        why = f" (the plugin of that name failed to load: {_PLUGIN_ERRORS[name]})" \
            if name in _PLUGIN_ERRORS else ""
        raise ConfigError(f"unknown learner {name!r}{why}; known: {', '.join(_SPECS)}") from None


def specs() -> tuple[LearnerSpec, ...]:
    """Every registered learner, built-ins first, in registration order."""
    _ensure_plugins()
    return tuple(_SPECS.values())


def names() -> tuple[str, ...]:
    """Every registered name."""
    return tuple(s.name for s in specs())


def make_learner(name: str, **kwargs: Any) -> Learner:
    """The learner called ``name``, with ``kwargs`` passed to its constructor. A pre-trained
    name needs ``initial_weights=`` or ``history=`` (module docstring)."""
    s = spec(name)
    if s.pretrained and kwargs.get("history") is None and kwargs.get("initial_weights") is None:
        raise ConfigError(f"{name!r} needs its prior: pass initial_weights= or history=")
    return s.make(**kwargs)


def _register_built_ins() -> None:
    b = dict(source=BUILT_IN)
    register("tpp", TPP, label="TPP", kwargs={"features": "all"}, family="tpp",
             description="Trajectory Preference Perceptron, the paper's Algorithm 1", **b)
    group_labels = {"object-object": "obj-obj interaction", "robot-arm": "robot arm config",
                    "object-trajectory": "object trajectory",
                    "object-environment": "object environment"}
    for g in GROUP_NAMES:
        register(f"tpp:{g}", TPP, label=f"TPP, {group_labels.get(g, g)}", kwargs={"features": g},
                 family="tpp", features=g, description=f"TPP on the {g} features only", **b)
    register("tpp-averaged", AveragedTPP, label="TPP averaged",
             description="TPP ranking with the mean of its weights over the updates", **b)
    register("mmp-online", MMPOnline, label="MMP-online",
             description="a structural SVM (maximum margin planning) retrained every round", **b)
    # Ablations of MMP-online (issue 12): how it is solved, and what each feedback beats.
    register("mmp-online-exact", MMPOnline, label="MMP-online (solved exactly)",
             kwargs={"solver": "working-set", "max_passes": None, "tol": 1e-4},
             family="mmp-online-exact",
             description="MMP-online solved each round to a duality gap of 1e-4 of the primal, "
                         "no pass cap", **b)
    register("mmp-online-list", MMPOnline, label="MMP-online (vs the list shown)",
             kwargs={"constraints": "top-k", "top_k": 5}, family="mmp-online-list",
             description="MMP-online whose feedback beats only the 5 candidates shown", **b)
    register("mmp-online-shown", MMPOnline, label="MMP-online (vs the shown one)",
             kwargs={"constraints": "shown"}, family="mmp-online-shown",
             description="MMP-online whose feedback beats only the trajectory shown", **b)
    register("oracle-svm", OracleSVM, label="Oracle-SVM",
             description="SVM-rank fitted once on the user's ratings of the training tasks", **b)
    register("manual", ManualPlanner, label="Manual",
             description="hand-coded preferences (upright, sensible height, away from people)",
             **b)
    register("geometric", Geometric, label="Geometric (shortest path)",
             description="preference-blind: the shortest joint-space path", **b)
    register("geometric-planner", PlannerFirst, label="Geometric (planner's first)",
             description="preference-blind: the planner's own order, its first plan on top",
             **b)


_register_built_ins()

LEARNER_NAMES: tuple[str, ...] = tuple(_SPECS)
"""The built-in names (plugins add to :func:`names`)."""


__all__ = [
    "ENTRY_POINT_GROUP",
    "LEARNER_NAMES",
    "PRETRAINED_SUFFIX",
    "LearnerSpec",
    "load_plugins",
    "make_learner",
    "names",
    "plugin_errors",
    "register",
    "spec",
    "specs",
    "unregister",
]
