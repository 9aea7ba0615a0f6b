"""What a study computes (:class:`StudyConfig`) and how it is run (:class:`RunSettings`).

A :class:`StudyConfig` is the science: learners, user, feedback, noise, rounds, seeds, tasks.
It is stored in ``RUN/study.json`` and fingerprinted, and a resumed RUN must have the same one.
:class:`RunSettings` is how this machine runs it (Ray CPUs or a cluster address, cells per Ray
task, whether to write the recording): it changes nothing a cell computes, so a RUN may be
resumed with other settings.

:func:`load_config` builds the config from a preset (:mod:`coactive.reports.presets`), refined by
a TOML file, refined by overrides (flags win). Learner and user names are checked against
their registries (:mod:`coactive.learners.registry`, :mod:`coactive.labeling.registry`), so a
plugin's names are valid wherever a built-in's are.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from coactive.errors import ConfigError
from coactive.labeling import registry as users
from coactive.learners import registry as learners
from coactive.learners.metrics import GAINS
from coactive.learners.mmp import C_GRID
from coactive.reports.presets import preset
from coactive.seeding import derive_seed

FEEDBACKS: tuple[str, ...] = ("rerank", "zerog", "alpha", "rerank+zerog")
VARIANT_KINDS: tuple[str, ...] = ("object", "env", "both")
DEFAULT_MMP_C_GRID: tuple[float, ...] = C_GRID
"""The grid C is chosen from in hindsight (one grid: MMP-online's :data:`C_GRID`)."""
HINDSIGHT_SELECTIONS: tuple[str, ...] = ("study", "cell")
CONTEXTS: tuple[str, ...] = ("task", "stream")
POOLS: tuple[str, ...] = ("all", "top-half")
SCALINGS: tuple[str, ...] = ("all", "others")
STREAM = "stream"
"""The ``task_id`` of a stream cell (its rounds' tasks are in ``context_task``)."""
PRETRAIN_ON: tuple[str, ...] = ("others", "base", "paper")


def pretrain_mode(pretrain_on: str, task_id: str) -> str:
    """``base`` or ``others`` for a test task (``paper`` decides by the variant kind)."""
    if pretrain_on != "paper":
        return pretrain_on
    return "base" if task_id.partition("~")[2] in ("object", "env") else "others"
ADDED_FIELDS: tuple[str, ...] = (
    "gains_from", "consensus", "skip_unrated", "pretrain_from", "persona_files", "ndcg_gain",
    "context", "min_pool", "mistake", "pool", "scaling", "focus", "hindsight_grids",
    "hindsight_seeds")
"""Fields added after the first studies were run: left out of the fingerprint while at their
default (:meth:`StudyConfig.fingerprint`)."""


def _floats(values: Iterable[Any], name: str) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be numbers, got {values!r}") from None
    return out


def _names(value: Any) -> tuple[str, ...]:
    if isinstance(value, str):
        return tuple(x.strip() for x in value.split(",") if x.strip())
    return tuple(str(x) for x in value)


@dataclass(frozen=True)
class StudyConfig:
    """Everything a study computes from; stored in ``RUN/study.json``."""

    study: str = "custom"
    """The study's name (the ``study`` column)."""
    algorithms: tuple[str, ...] = ("tpp",)
    """Learner names (:func:`coactive.learners.registry.names`, plugins included)."""
    user: str = "expert"
    """A simulated user's name (:func:`coactive.labeling.registry.names`): ``expert`` (the
    simulated expert, geometric judgement), ``linear`` (hidden w*) or a plugin's."""
    personas: tuple[str, ...] = ("default",)
    """Personas of a user that takes them (the expert's :data:`coactive.labeling.preferences.
    PERSONAS`); ignored for users without personas."""
    alphas: tuple[float, ...] = (1.0,)
    """Requested informativeness of the feedback, each in (0, 1]."""
    noises: tuple[float, ...] = (0.0,)
    """Feedback noise levels: the sd of the user's perception noise on scores normalised over
    the task's candidates (:class:`coactive.labeling.feedback.NoiseModel` ``sigma``), each >= 0."""
    mistake: float = 0.0
    """Probability that a judgement of the user is flipped (B-Pref's mistake,
    :class:`coactive.labeling.feedback.NoiseModel` ``mistake``), in [0, 1)."""
    pool: str = "all"
    """The candidates a task offers: ``all``, or ``top-half``, only those whose s* is at least
    the task's median for the cell's user -- a pool of good trajectories, where "the feedback is
    the optimal trajectory" is false far more often, as for a person choosing among good ones."""
    scaling: str = "all"
    """How features are scaled per dimension: ``all``, over every loaded candidate set (test
    tasks included: no labels are used); ``others``, each task's features over the other tasks'
    sets only, as if the test task were unseen (not with pre-trained learners)."""
    slack: float = 0.0
    """Mean of the exponential slack the ``alpha`` user draws (in units of the task's spread)."""
    satisfied_tol: float = 0.0
    """The user gives no feedback when the top trajectory is within this fraction of the
    task's spread of the best candidate."""
    feedback: str = "rerank"
    """``rerank``, ``zerog``, ``alpha`` or ``rerank+zerog`` (zero-G when re-ranking finds no
    better candidate in the list)."""
    rounds: int = 20
    """Rounds T per cell (a cell may end earlier with ``until_satisfied``)."""
    seeds: int = 1
    """Number of seeds per cell."""
    seed: int = 0
    """Base seed; every cell's seed derives from it."""
    tasks: tuple[str, ...] | None = None
    """Task ids to run (None: every base task of the dataset)."""
    max_tasks: int = 0
    """Use only the first this many tasks (0: all), for the user-study preset's ten."""
    variants: tuple[str, ...] = ()
    """Run on these variants (``object``, ``env``, ``both``) of the tasks instead of the tasks
    themselves; pre-trained learners are fitted on base tasks (see ``pretrain_on``)."""
    pretrain_on: str = "others"
    """What pre-trained learners train on: ``others``, the base tasks other than the test
    task's own base; ``base``, all base tasks; ``paper``, our reading of the paper's
    generalisation settings -- where only the object (``~object``) or only the environment
    (``~env``) changes, the unchanged part was seen in training, so all base tasks; where both
    change (``~both``), the other base tasks."""
    pretrain_rounds: int = 5
    """Feedback rounds per training task when pre-training an online learner."""
    context: str = "task"
    """What a cell's rounds rank. ``task``: one task per cell, every round that task's
    candidates (the paper's interaction, Table 1). ``stream``: one learner per cell across all
    of the study's tasks, each round's context a task drawn (seeded) from them with a fresh
    subsample of its candidates (``subsample``), the changing contexts coactive learning's
    regret bound is stated for (the regret-bound preset)."""
    subsample: int = 0
    """0: every round ranks the task's whole candidate set; k > 0: k candidates drawn afresh
    each round from it."""
    min_pool: int = 0
    """Candidates per task the study requires (0: any): a stream subsamples a large pool, so
    that the same context rarely comes back."""
    ndcg_gain: str = "linear"
    """How ratings become nDCG gains: ``linear`` (the rating) or ``exponential`` (2^r - 1, the
    definition the paper uses; :func:`coactive.learners.metrics.gain_values`)."""
    rerank_depth: int = 0
    """How many trajectories below the top a re-ranking user watches (0: the whole list); with
    ``rerank+zerog`` the user turns to zero-G when none of them is better."""
    until_satisfied: bool = False
    """End a cell at the first round the user is satisfied with the top trajectory."""
    mmp_c_grid: tuple[float, ...] = DEFAULT_MMP_C_GRID
    """The grid of C for every learner that chooses C in hindsight (MMP-online, as the paper
    does to favour it)."""
    hindsight_grids: Mapping[str, tuple[float, ...]] = field(
        default_factory=lambda: MappingProxyType({}))
    """Grids of other hyper-parameters chosen in hindsight (a learner's declared grid
    otherwise), for example ``{eta = [0.1, 1.0]}``."""
    focus: str | None = None
    """The learner the report compares every other one with (None: the first of
    ``algorithms`` that learns online, untrained, on all features -- TPP in the presets)."""
    hindsight_seeds: int = 0
    """0 (the default): the hyper-parameter chosen in hindsight is chosen on every seed. k > 0:
    the grid is played on the first k seeds only, and the other seeds play the value chosen
    on those -- a cheaper study, whose choice no longer sees the seeds it is applied to (only
    with ``mmp_c_selection = "study"``)."""
    mmp_c_selection: str = "study"
    """How hyper-parameters are chosen in hindsight. ``study``: one value per learner and
    setting (user, persona, alpha, noise, feedback), the grid value with the best result over
    all of the study's tasks and seeds -- the paper's "C chosen in hindsight". ``cell``: the
    best value for each task and seed on its own, which favours such a learner further (a
    best-of-grid pick on each cell's noise)."""
    gains_from: str = "simulated"
    """Where the ground truth (nDCG's gains, Oracle-SVM's ratings, the ratings user's s*)
    comes from: ``simulated`` (the study's user's 1-5 labels), ``human`` (the consensus of
    everyone who rated in the labelling service) or ``human:NAME`` (one person's ratings);
    :mod:`coactive.reports.study.gains`."""
    consensus: str = "mean"
    """How several people's ratings of a trajectory combine (``gains_from = "human"``):
    ``mean`` (the mean of their gains) or ``calibrated`` (each labeller's bias and scale,
    fitted over everything they rated, removed first)."""
    skip_unrated: bool = False
    """With people's gains, skip the tasks whose candidates are not all rated (the report
    lists them) instead of refusing the study."""
    pretrain_from: str = "simulated"
    """Whose feedback pre-trained learners train on: ``simulated`` (the study's user plays the
    training tasks, ``pretrain_rounds`` each), or ``human`` / ``human:NAME`` (the labelling
    service's re-rank and side-by-side events on them); :mod:`coactive.reports.study.
    pretraining`. ``pretrain_on`` still chooses the tasks."""
    persona_files: tuple[str, ...] = ()
    """Persona files (``coactive users fit``) whose personas ``personas`` may name, besides the
    built-in ones and the dataset's own (``DIR/personas/NAME.json``)."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("algorithms", "personas", "variants", "persona_files"):
            set_(self, name, _names(getattr(self, name)))
        set_(self, "personas", self.personas or ("default",))
        set_(self, "alphas", _floats(self.alphas, "alphas"))
        set_(self, "noises", _floats(self.noises, "noises"))
        set_(self, "mmp_c_grid", _floats(self.mmp_c_grid, "mmp_c_grid"))
        if not isinstance(self.hindsight_grids, Mapping):
            raise ConfigError(f"hindsight_grids must be a table of name = [values], got "
                              f"{self.hindsight_grids!r}")
        set_(self, "hindsight_grids", MappingProxyType(
            {str(k): _floats(v, f"hindsight_grids.{k}") for k, v in
             dict(self.hindsight_grids).items()}))
        if self.tasks is not None:
            set_(self, "tasks", _names(self.tasks))
        if not self.algorithms:
            raise ConfigError("algorithms: expected at least one, found none")
        unknown = [a for a in self.algorithms if a not in learners.names()]
        if unknown:
            raise ConfigError(f"unknown algorithms {unknown}; known: "
                              f"{', '.join(learners.names())}")
        if len(set(self.algorithms)) != len(self.algorithms):
            raise ConfigError(f"algorithms listed twice: {self.algorithms}")
        if self.focus is not None and self.focus not in self.algorithms:
            raise ConfigError(f"focus {self.focus!r} is not one of the algorithms "
                              f"{list(self.algorithms)}")
        for a in self.algorithms:
            if len(learners.spec(a).capabilities.hindsight) > 1:
                raise ConfigError(f"learner {a!r} declares several hyper-parameters chosen in "
                                  f"hindsight; a study chooses at most one per learner")
        if self.user not in users.names():
            raise ConfigError(f"unknown user {self.user!r}; known: {', '.join(users.names())}")
        if self.ndcg_gain not in GAINS:
            raise ConfigError(f"ndcg_gain must be one of {GAINS}, got {self.ndcg_gain!r}")
        if self.feedback not in FEEDBACKS:
            raise ConfigError(f"feedback must be one of {FEEDBACKS}, got {self.feedback!r}")
        if not self.alphas or any(not 0.0 < a <= 1.0 for a in self.alphas):
            raise ConfigError(f"alphas must be in (0, 1], got {self.alphas}")
        if not self.noises or any(n < 0 or not math.isfinite(n) for n in self.noises):
            raise ConfigError(f"noises must be finite and >= 0, got {self.noises}")
        if not self.mmp_c_grid or any(c <= 0 for c in self.mmp_c_grid):
            raise ConfigError(f"mmp_c_grid must be positive numbers, got {self.mmp_c_grid}")
        if any(not g for g in self.hindsight_grids.values()):
            raise ConfigError(f"hindsight_grids must not hold empty grids, got "
                              f"{dict(self.hindsight_grids)}")
        if self.mmp_c_selection not in HINDSIGHT_SELECTIONS:
            raise ConfigError(
                f"mmp_c_selection must be 'study' or 'cell', got {self.mmp_c_selection!r}")
        for name, low in (("rounds", 1), ("seeds", 1), ("seed", 0), ("max_tasks", 0),
                          ("subsample", 0), ("pretrain_rounds", 0), ("rerank_depth", 0),
                          ("min_pool", 0), ("hindsight_seeds", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise ConfigError(f"{name} must be an integer >= {low}, got {v!r}")
            set_(self, name, int(v))
        bad = [v for v in self.variants if v not in VARIANT_KINDS]
        if bad:
            raise ConfigError(f"unknown variants {bad}; known: {', '.join(VARIANT_KINDS)}")
        if self.pretrain_on not in PRETRAIN_ON:
            raise ConfigError(f"pretrain_on must be one of {PRETRAIN_ON}, got "
                              f"{self.pretrain_on!r}")
        for name in ("slack", "satisfied_tol"):
            v = float(getattr(self, name))
            if not (v >= 0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be finite and >= 0, got {v}")
            set_(self, name, v)
        if not isinstance(self.until_satisfied, bool):
            raise ConfigError(f"until_satisfied must be true or false, got "
                              f"{self.until_satisfied!r}")
        if self.subsample == 1:
            raise ConfigError("subsample must be 0 (whole set) or at least 2 candidates")
        if self.hindsight_seeds and self.mmp_c_selection != "study":
            raise ConfigError("hindsight_seeds needs mmp_c_selection = 'study'")
        if self.hindsight_seeds >= self.seeds and self.hindsight_seeds:
            raise ConfigError(f"hindsight_seeds ({self.hindsight_seeds}) must be fewer than "
                              f"the seeds ({self.seeds}), or 0 for all")
        if not (0.0 <= float(self.mistake) < 1.0):
            raise ConfigError(f"mistake must be in [0, 1), got {self.mistake!r}")
        set_(self, "mistake", float(self.mistake))
        if self.pool not in POOLS:
            raise ConfigError(f"pool must be one of {POOLS}, got {self.pool!r}")
        if self.scaling not in SCALINGS:
            raise ConfigError(f"scaling must be one of {SCALINGS}, got {self.scaling!r}")
        if self.scaling == "others":
            training = [a for a in self.algorithms if learners.spec(a).pretrained
                        or learners.spec(a).capabilities.fit_on_ratings]
            if training:
                raise ConfigError(f"scaling = 'others' scales each task by the other tasks, "
                                  f"which pre-trained learners {training} train on: use "
                                  f"scaling = 'all'")
        if self.context not in CONTEXTS:
            raise ConfigError(f"context must be one of {CONTEXTS}, got {self.context!r}")
        if self.context == "stream":
            training = [a for a in self.algorithms if learners.spec(a).pretrained
                        or learners.spec(a).capabilities.fit_on_ratings]
            if training:
                raise ConfigError(f"a context stream runs one learner over all the study's "
                                  f"tasks, so there are no other tasks to train on: "
                                  f"{training} train before round 1; use context = 'task'")
        self._check_people()

    def _check_people(self) -> None:
        """The fields of people's ground truth and pre-training (``gains_from`` ...)."""
        from coactive.labeling.quality import CONSENSUS_METHODS
        from coactive.labeling.sources import parse_source

        gains = parse_source(self.gains_from, what="gains_from")
        object.__setattr__(self, "gains_from", gains.text)
        object.__setattr__(self, "pretrain_from",
                           parse_source(self.pretrain_from, what="pretrain_from").text)
        if self.consensus not in CONSENSUS_METHODS:
            raise ConfigError(f"consensus must be one of {CONSENSUS_METHODS}, got "
                              f"{self.consensus!r}")
        if self.consensus != "mean" and not (gains.human and gains.labeller is None):
            raise ConfigError(f"consensus {self.consensus!r} combines several people's ratings: "
                              f"it needs gains_from 'human', got {gains.text!r}")
        if not isinstance(self.skip_unrated, bool):
            raise ConfigError(f"skip_unrated must be true or false, got {self.skip_unrated!r}")
        caps = users.spec(self.user).capabilities
        if caps.ratings and not gains.human:
            raise ConfigError(f"user {self.user!r} answers with people's ratings: give "
                              f"gains_from 'human' or 'human:NAME' (got {gains.text!r})")
        if not caps.edits and self.feedback in ("zerog", "rerank+zerog"):
            raise ConfigError(f"user {self.user!r} cannot score zero-G edits (new trajectories "
                              f"nobody rated): use feedback 'rerank' or 'alpha'")

    # ----------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly fields (tuples become lists)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, tuple):
                v = list(v)
            elif isinstance(v, Mapping):
                v = {k: list(g) for k, g in v.items()}
            out[f.name] = v
        return out

    def fingerprint(self) -> str:
        """A hash of everything a cell computes from. Fields added later (:data:`ADDED_FIELDS`)
        count only when they differ from their default, so a RUN made before they existed
        still resumes."""
        d = self.to_dict()
        for f in dataclasses.fields(self):
            if f.name not in ADDED_FIELDS:
                continue
            default = (f.default_factory() if f.default is dataclasses.MISSING  # type: ignore
                       else f.default)
            if isinstance(default, tuple):
                default = list(default)
            elif isinstance(default, Mapping):
                default = {k: list(g) for k, g in default.items()}
            if d.get(f.name) == default:
                d.pop(f.name, None)
        return hashlib.sha1(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]

    def seed_values(self) -> tuple[int, ...]:
        """The seed of each seed index, as recorded in the ``seed`` column."""
        return tuple(derive_seed(self.seed, "seed", i) for i in range(self.seeds))

    def hindsight(self, algorithm: str,
                  spec: learners.LearnerSpec | None = None) -> tuple[str, tuple[float, ...]] | None:
        """(parameter, grid) of ``algorithm``'s hyper-parameter chosen in hindsight, or None.
        The grid is the study's (``mmp_c_grid`` for C, ``hindsight_grids`` for others), else
        the learner's declared one. ``spec``: the learner's registry entry where the registry
        may not hold it (a Ray worker, for a learner registered in the driver's notebook)."""
        declared = (spec or learners.spec(algorithm)).capabilities.hindsight
        if not declared:
            return None
        (param, grid), = declared.items()
        if param in self.hindsight_grids:
            return param, self.hindsight_grids[param]
        if param == "C":
            return param, self.mmp_c_grid
        return param, grid


def config_fields() -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(StudyConfig))


@dataclass(frozen=True)
class RunSettings:
    """How a study is run here; none of it changes what a cell computes."""

    workers: int = 0
    """Ray CPUs for a local instance (0: all cores); -1 runs in this process without Ray."""
    ray_address: str | None = None
    """An existing Ray cluster to join (else ``RAY_ADDRESS``, else a local instance)."""
    batch_size: int = 0
    """Cells per Ray task (0: chosen from the grid size and worker count)."""
    record: bool = True
    """Write ``RUN/study.rrd`` (learning curves, top trajectory per round) at the end."""

    def __post_init__(self) -> None:
        for name, low in (("workers", -1), ("batch_size", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise ConfigError(f"{name} must be an integer >= {low}, got {v!r}")
            object.__setattr__(self, name, int(v))
        if not isinstance(self.record, bool):
            raise ConfigError(f"record must be true or false, got {self.record!r}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


RUN_SETTINGS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(RunSettings))


def load_config(
    preset_name: str | None = None,
    config_file: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> StudyConfig:
    """The config of a preset, refined by a TOML file, refined by ``overrides`` (flags win).

    The TOML file holds StudyConfig fields at the top level (or under ``[study]``), for example
    ``algorithms = ["tpp", "mmp-online"]``, ``alphas = [0.25, 1.0]``, ``rounds = 100``; it may
    name its own ``preset``. Unknown keys raise :class:`ConfigError`, and so do run-time
    settings (workers, Ray address, batch size, recording), which belong to
    :class:`RunSettings`.
    """
    fields: dict[str, Any] = {}
    file_fields: dict[str, Any] = {}
    if config_file is not None:
        path = Path(config_file)
        try:
            data = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise ConfigError(f"config file {path} does not exist") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"config file {path}: {exc}") from None
        if "study" in data and isinstance(data["study"], dict):
            data = {**{k: v for k, v in data.items() if k != "study"}, **data["study"]}
        file_preset = data.pop("preset", None)
        if preset_name is None and file_preset is not None:
            preset_name = str(file_preset)
        file_fields = data
    if preset_name is not None:
        fields.update(preset(preset_name))
    fields.update(file_fields)
    fields.update({k: v for k, v in (overrides or {}).items() if v is not None})
    runtime = sorted(set(fields) & set(RUN_SETTINGS))
    if runtime:
        raise ConfigError(f"{runtime} are run-time settings, not study settings: pass them to "
                          f"run_study (RunSettings) or as flags")
    known = set(config_fields())
    unknown = sorted(set(fields) - known)
    if unknown:
        raise ConfigError(f"unknown study settings {unknown}; known: {sorted(known)}")
    return StudyConfig(**fields)


def differing(a: Mapping[str, Any], b: Mapping[str, Any]) -> list[str]:
    """Names of the fields two config dicts disagree on."""
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


__all__ = [
    "CONTEXTS", "DEFAULT_MMP_C_GRID", "FEEDBACKS", "HINDSIGHT_SELECTIONS", "PRETRAIN_ON",
    "RUN_SETTINGS", "STREAM", "RunSettings", "StudyConfig", "VARIANT_KINDS", "config_fields",
    "differing", "load_config", "pretrain_mode",
]
