"""Personas saved as files: fitted to a person (``coactive users fit``) and used like any other.

A persona file is JSON, versioned like the tables (``format`` ``coactive.persona``,
``version``)::

    {"format": "coactive.persona", "version": 1, "user": "expert",
     "persona": {"name": "alice-fit", "scale": {"tilt": 2.1, ...}, "safe_distance": 0.55, ...},
     "likert": {"noise": 0.08, "bias": 0.0, "thresholds": [1.4, 2.6, 3.5, 4.4]},
     "fit": {"source": "human:alice", "ratings": 96, "held_out": {...}, ...}}

``persona`` holds the fields of :class:`coactive.labeling.preferences.Persona` (the expert's
term scales and thresholds); ``likert`` the Likert labeller's noise, bias and rating thresholds
(:class:`coactive.labeling.likert.LikertLabeller`), or null; ``fit`` how it was fitted.

A dataset keeps its personas in ``DIR/personas/NAME.json``; a study or ``label simulate`` on
that dataset finds them by name (``--persona NAME``), and ``--persona-file FILE`` uses one
elsewhere. Lookups go through :func:`find_persona` with a *search* list: dataset directories
(their ``personas/`` folder is searched) and persona files (matched by the name inside).
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from coactive.atomic import atomic_write_json
from coactive.errors import ConfigError, DatasetError, SchemaVersionError

FORMAT = "coactive.persona"
VERSION = 1
"""The persona file version this code writes and reads."""
PERSONAS_DIR = "personas"
"""A dataset's persona files live in ``DIR/personas/NAME.json``."""
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


@dataclass(frozen=True)
class LikertProfile:
    """How a fitted person turns their judgement into 1-5 ratings."""

    noise: float
    """The labeller's Gaussian noise, in units of the task's spread (0.1 is 0.4 points)."""
    bias: float = 0.0
    """Rating points added before the thresholds."""
    thresholds: tuple[float, float, float, float] | None = None
    """Cut points between 1|2, 2|3, 3|4 and 4|5 on the continuous rating; None: rounding."""

    def __post_init__(self) -> None:
        if not (self.noise >= 0 and self.noise < float("inf")):
            raise ConfigError(f"likert noise must be finite and >= 0, got {self.noise}")
        if self.thresholds is not None:
            t = tuple(float(x) for x in self.thresholds)
            if len(t) != 4 or any(b <= a for a, b in zip(t, t[1:], strict=False)):
                raise ConfigError(f"likert thresholds must be 4 increasing numbers, got {t}")
            object.__setattr__(self, "thresholds", t)

    def as_dict(self) -> dict[str, Any]:
        return {"noise": self.noise, "bias": self.bias,
                "thresholds": None if self.thresholds is None else list(self.thresholds)}


@dataclass(frozen=True)
class PersonaFile:
    """A persona and what came with it."""

    persona: Any
    """The :class:`coactive.labeling.preferences.Persona`."""
    user: str = "expert"
    """The simulated user it is a persona of."""
    likert: LikertProfile | None = None
    """The Likert labeller's fitted settings (None: the defaults)."""
    fit: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    """How it was fitted (source, counts, held-out scores): for the record."""
    path: Path | None = None
    """Where it was read from."""

    @property
    def name(self) -> str:
        return str(self.persona.name)

    def as_dict(self) -> dict[str, Any]:
        p = {f.name: getattr(self.persona, f.name) for f in dataclasses.fields(self.persona)}
        p["scale"] = {k: float(v) for k, v in dict(p["scale"]).items()}
        return {"format": FORMAT, "version": VERSION, "user": self.user, "persona": p,
                "likert": None if self.likert is None else self.likert.as_dict(),
                "fit": _plain(dict(self.fit))}


def _plain(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if hasattr(obj, "item"):  # numpy scalars
        return obj.item()
    return obj


def check_name(name: str) -> str:
    """A persona name usable as a file name; raises :class:`ConfigError` otherwise."""
    if not isinstance(name, str) or not NAME_RE.match(name):
        raise ConfigError(f"a persona name is 1-64 letters, digits or _.- starting with a "
                          f"letter or digit, got {name!r}")
    return name


def persona_path(dataset_dir: str | os.PathLike[str], name: str) -> Path:
    """``DIR/personas/NAME.json``."""
    return Path(dataset_dir) / PERSONAS_DIR / f"{check_name(name)}.json"


def save_persona(path: str | os.PathLike[str], pf: PersonaFile, *,
                 overwrite: bool = False) -> Path:
    """Write ``pf`` to ``path`` atomically; an existing file raises :class:`ConfigError`
    unless ``overwrite``."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise ConfigError(f"{path} exists; choose another --name or pass --overwrite")
    atomic_write_json(path, pf.as_dict())
    return path


def load_persona_file(path: str | os.PathLike[str]) -> PersonaFile:
    """Read a persona file (:data:`FORMAT`, :data:`VERSION`)."""
    from coactive.labeling.preferences import Persona

    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"persona file {path} does not exist") from None
    except (OSError, ValueError) as exc:
        raise DatasetError(f"cannot read persona file {path}: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise DatasetError(f"{path} is not a persona file (format {FORMAT!r})")
    if data.get("version") != VERSION:
        raise SchemaVersionError(f"persona file {path}: found version {data.get('version')!r}, "
                                 f"expected {VERSION}")
    known = {f.name for f in dataclasses.fields(Persona)}
    raw = dict(data.get("persona") or {})
    extra = sorted(set(raw) - known)
    if extra:
        raise DatasetError(f"persona file {path}: unknown persona fields {extra}; "
                           f"known: {sorted(known)}")
    try:
        persona = Persona(**raw)
    except (TypeError, ConfigError) as exc:
        raise DatasetError(f"persona file {path}: {exc}") from None
    lk = data.get("likert")
    try:
        likert = None if lk is None else LikertProfile(
            noise=float(lk["noise"]), bias=float(lk.get("bias", 0.0)),
            thresholds=None if lk.get("thresholds") is None else tuple(lk["thresholds"]))
    except (KeyError, TypeError, ValueError, ConfigError) as exc:
        raise DatasetError(f"persona file {path}: bad likert settings ({exc})") from None
    return PersonaFile(persona=persona, user=str(data.get("user", "expert")), likert=likert,
                       fit=MappingProxyType(dict(data.get("fit") or {})), path=path)


def _candidates(search: Iterable[str | os.PathLike[str]]) -> list[Path]:
    out = []
    for entry in search:
        p = Path(entry)
        if p.is_dir():
            d = p / PERSONAS_DIR
            if d.is_dir():
                out.extend(sorted(d.glob("*.json")))
        elif p.suffix == ".json":
            out.append(p)
    return out


def persona_files(search: Sequence[str | os.PathLike[str]],
                  user: str | None = None) -> list[PersonaFile]:
    """Every persona file in ``search`` (dataset directories and files), optionally only
    those of ``user``."""
    files = [load_persona_file(p) for p in _candidates(search)]
    return [f for f in files if user is None or f.user == user]


def find_persona(name: str, search: Sequence[str | os.PathLike[str]]) -> PersonaFile | None:
    """The persona file named ``name`` in ``search``, or None. A file given directly is
    matched by the name inside it; a dataset directory by ``personas/NAME.json``."""
    for entry in search:
        p = Path(entry)
        if p.is_dir():
            f = p / PERSONAS_DIR / f"{name}.json"
            if f.is_file():
                return load_persona_file(f)
        elif p.suffix == ".json":
            pf = load_persona_file(p)
            if pf.name == name:
                return pf
    return None


__all__ = ["FORMAT", "PERSONAS_DIR", "VERSION", "LikertProfile", "PersonaFile", "check_name",
           "find_persona", "load_persona_file", "persona_files", "persona_path",
           "save_persona"]
