"""The simulated-user registry: every user a study can name, with what the runner must know.

A simulated user is a hidden preference model s* (:class:`~coactive.labeling.base.
PreferenceModel`); the study wraps it in a :class:`~coactive.labeling.feedback.SimulatedUser`
that gives re-rank, zero-G or alpha-informative feedback with the study's noise. Each entry is a
:class:`UserSpec`: the name results record (the ``user`` column), how to build the model for a
persona and a seed, its :class:`~coactive.labeling.base.UserCapabilities` (declared by the
model's class), a label and where it comes from. The study runner, the report and the CLI branch
on capabilities only, never on a user's name.

Built-ins: ``expert`` (the simulated expert, judging geometry and attributes with a persona:
a built-in one or one fitted to a person, found in the dataset), ``linear`` (s* = w* . phi with
w* drawn from the cell's seed, for the regret bound) and ``ratings`` (s* = the ratings people
gave, :mod:`coactive.labeling.ratings_user`).

Third parties add users as they add learners (:mod:`coactive.learners.registry`): entry points
in the group ``coactive.users`` (``name = "package.module:ClassOrFactory"``), or
:func:`register` in-process (``coactive.users.register``). A factory is a PreferenceModel
subclass or a callable returning one; it is called with the keyword arguments it accepts of
``persona`` (a persona name or None) and ``seed`` (an int: the seed of the model's own
randomness, such as a linear user's w*; a study derives it from the cell's seed).
"""

from __future__ import annotations

import importlib.metadata
import inspect
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from coactive.errors import ConfigError, ContractError
from coactive.labeling.base import PreferenceModel, UserCapabilities
from coactive.labeling.preferences import PERSONAS, ExpertUser, LinearUser, get_persona
from coactive.labeling.ratings_user import RatingsUser

ENTRY_POINT_GROUP = "coactive.users"
BUILT_IN = "built-in"


@dataclass(frozen=True)
class UserSpec:
    """One registered simulated user."""

    name: str
    """The public name (the ``user`` column, ``--user``)."""
    factory: Callable[..., PreferenceModel]
    """Builds the preference model (called with ``persona`` and/or ``seed`` if it takes them)."""
    capabilities: UserCapabilities
    """What the runner needs to know (declared by the model's class)."""
    label: str = ""
    """How reports call it."""
    description: str = ""
    """One line for ``coactive users list``."""
    source: str = BUILT_IN
    """``built-in``, ``entry point of <distribution>``, or ``registered in-process``."""
    persona_names: Callable[[], tuple[str, ...]] | None = None
    """The personas it knows (for users that take one)."""
    find_persona: Callable[[str, Sequence[Any]], Any] | None = None
    """Turns a persona name into what the factory takes, looking in a search list (dataset
    directories and persona files, :mod:`coactive.labeling.persona_files`) besides the
    built-in ones; None: the name is passed as it is."""

    def __post_init__(self) -> None:
        if not self.label:
            object.__setattr__(self, "label", self.name)

    @property
    def built_in(self) -> bool:
        return self.source == BUILT_IN

    def personas(self) -> tuple[str, ...]:
        """Known persona names ((), for a user without personas)."""
        if not self.capabilities.personas:
            return ()
        return tuple(self.persona_names()) if self.persona_names else ()

    def resolve_persona(self, persona: str | None, search: Sequence[Any] = ()) -> Any:
        """What :meth:`make` should be given for ``persona``: the persona itself where the user
        can look names up in ``search`` (dataset personas, persona files), else the name."""
        if persona is None or self.find_persona is None or not isinstance(persona, str):
            return persona
        return self.find_persona(persona, tuple(search))

    def make(self, *, persona: Any = None, seed: int = 0,
             ratings: Mapping[str, float] | None = None,
             ratings_source: str | None = None) -> PreferenceModel:
        """The preference model for ``persona`` (users with personas; None: their default; a
        name, or what :meth:`resolve_persona` gave) and ``seed`` (the model's own seed).
        ``ratings`` (trajectory id -> rating) and ``ratings_source`` are offered to users
        whose s* are people's ratings (``capabilities.ratings``)."""
        if persona is not None and not self.capabilities.personas:
            raise ConfigError(f"user {self.name!r} takes no persona, got {persona!r}")
        if self.capabilities.ratings and ratings is None:
            raise ConfigError(f"user {self.name!r} answers with people's ratings: a study "
                              f"gives them with --gains-from human or human:NAME")
        offered: dict[str, Any] = {"persona": persona, "seed": int(seed)}
        if self.capabilities.ratings:
            offered.update(ratings=ratings, ratings_source=ratings_source)
        try:
            params = inspect.signature(self.factory).parameters
        except (TypeError, ValueError):  # a builtin without a signature: offer everything
            params = {}
        takes_all = any(p.kind is p.VAR_KEYWORD for p in params.values())
        kw = {k: v for k, v in offered.items()
              if takes_all or k in params} if params else offered
        if "persona" in kw and kw["persona"] is None:
            del kw["persona"]
        model = self.factory(**kw)
        if not isinstance(model, PreferenceModel):
            raise ContractError(f"user {self.name!r}: its factory returned {type(model).__name__}, "
                                f"not a coactive.labeling.base.PreferenceModel")
        if self.capabilities.realisable and not hasattr(model, "norm_w_"):
            raise ContractError(f"user {self.name!r} declares realisable=True but its model has "
                                f"no norm_w_ (||w*||, which the regret bound needs)")
        return model

    def describe(self) -> dict[str, Any]:
        """Plain JSON: name, label, source and capabilities."""
        return {"name": self.name, "label": self.label, "source": self.source,
                "description": self.description, "personas": list(self.personas()),
                "capabilities": self.capabilities.as_dict()}


_SPECS: dict[str, UserSpec] = {}
_PLUGIN_ERRORS: dict[str, str] = {}
_plugins_loaded = False


def _capabilities_of(factory: Any) -> UserCapabilities:
    caps = getattr(factory, "capabilities", None)
    if isinstance(caps, UserCapabilities):
        return caps
    if caps is not None:
        raise ContractError(f"{getattr(factory, '__name__', factory)!r}.capabilities must be a "
                            f"UserCapabilities, got {type(caps).__name__}")
    return UserCapabilities()


def register(
    name: str,
    factory: Callable[..., PreferenceModel],
    *,
    label: str | None = None,
    description: str = "",
    capabilities: UserCapabilities | None = None,
    persona_names: Callable[[], tuple[str, ...]] | None = None,
    find_persona: Callable[[str, Sequence[Any]], Any] | None = None,
    source: str = "registered in-process",
) -> UserSpec:
    """Register a simulated user under ``name``; returns its spec. A name that is taken raises
    :class:`ConfigError`."""
    if not isinstance(name, str) or not name.strip() or name != name.strip() or "," in name:
        raise ConfigError(f"a user name must be a non-empty string without commas or "
                          f"surrounding spaces, got {name!r}")
    if not callable(factory):
        raise ConfigError(f"user {name!r}: factory must be a PreferenceModel class or a callable")
    if inspect.isclass(factory) and not issubclass(factory, PreferenceModel):
        raise ContractError(f"user {name!r}: {factory.__name__} is not a subclass of "
                            f"coactive.labeling.base.PreferenceModel")
    old = _SPECS.get(name)
    if old is not None:
        raise ConfigError(f"user name {name!r} is taken ({old.source}); choose another name")
    caps = capabilities if capabilities is not None else _capabilities_of(factory)
    spec_ = UserSpec(name=name, factory=factory, capabilities=caps,
                     label=label or getattr(factory, "label", None) or name,
                     description=description, source=source, persona_names=persona_names,
                     find_persona=find_persona)
    _SPECS[name] = spec_
    return spec_


def unregister(name: str) -> None:
    """Remove an in-process registration; built-ins stay."""
    s = _SPECS.get(name)
    if s is None:
        raise ConfigError(f"no user {name!r} is registered")
    if s.built_in:
        raise ConfigError(f"{name!r} is a built-in user and cannot be removed")
    del _SPECS[name]


def load_plugins(entry_points: Iterable[Any] | None = None) -> dict[str, str]:
    """Register the users of installed packages (entry point group ``coactive.users``); returns
    ``{name: reason}`` for those that could not be registered. Called once, lazily."""
    global _plugins_loaded
    _plugins_loaded = True
    eps = (importlib.metadata.entry_points(group=ENTRY_POINT_GROUP) if entry_points is None
           else entry_points)
    for ep in eps:
        dist = getattr(getattr(ep, "dist", None), "name", None) or "an installed package"
        try:
            factory = ep.load()
            register(ep.name, factory, source=f"entry point of {dist}",
                     description=(inspect.getdoc(factory) or "").split("\n")[0],
                     persona_names=getattr(factory, "persona_names", None))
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


def spec(name: str) -> UserSpec:
    """The spec of user ``name``; an unknown name raises :class:`ConfigError`."""
    _ensure_plugins()
    try:
        return _SPECS[name]
    except KeyError:
        why = f" (the plugin of that name failed to load: {_PLUGIN_ERRORS[name]})" \
            if name in _PLUGIN_ERRORS else ""
        raise ConfigError(f"unknown user {name!r}{why}; known: {', '.join(_SPECS)}") from None


def specs() -> tuple[UserSpec, ...]:
    """Every registered user, built-ins first."""
    _ensure_plugins()
    return tuple(_SPECS.values())


def names() -> tuple[str, ...]:
    return tuple(s.name for s in specs())


def make_user_model(name: str, *, persona: str | None = None, seed: int = 0) -> PreferenceModel:
    """The preference model of user ``name`` for ``persona`` and cell ``seed``."""
    return spec(name).make(persona=persona, seed=seed)


def _expert(persona: Any = None) -> ExpertUser:
    return ExpertUser(persona or "default")


def _linear(seed: int = 0) -> LinearUser:
    return LinearUser(seed=seed)


def _register_built_ins() -> None:
    register("expert", _expert, label="simulated expert",
             capabilities=ExpertUser.capabilities, source=BUILT_IN,
             persona_names=lambda: tuple(PERSONAS), find_persona=get_persona,
             description="judges the geometry and the objects' attributes directly, per "
                         "persona (built in, or fitted to a person: DIR/personas/NAME.json)")
    register("linear", _linear, label="linear user", capabilities=LinearUser.capabilities,
             source=BUILT_IN,
             description="s* = w*.phi over the learners' features (w* from the seed): the "
                         "regret bound is exact")
    register("ratings", RatingsUser, label="ratings user", capabilities=RatingsUser.capabilities,
             source=BUILT_IN,
             description="s* = people's ratings (--gains-from human|human:NAME): feedback and "
                         "ground truth from the same people, regret in rating points")


_register_built_ins()

USER_NAMES: tuple[str, ...] = tuple(_SPECS)
"""The built-in names (plugins add to :func:`names`)."""


__all__ = [
    "ENTRY_POINT_GROUP",
    "USER_NAMES",
    "UserSpec",
    "load_plugins",
    "make_user_model",
    "names",
    "plugin_errors",
    "register",
    "spec",
    "specs",
    "unregister",
]
