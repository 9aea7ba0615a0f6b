"""Regret studies: a grid of cells (algorithm x user x alpha x noise x task x seed) run on Ray.

A :class:`StudyConfig` says what to run (a preset from :mod:`coactive.reports.presets` gives the
base, a TOML file refines it, flags win over both). :func:`build_grid` turns it into :class:`Cell`\\
s; :func:`run_cell` plays one cell's rounds; :func:`run_study` runs the cells that are not done yet
(batched into Ray tasks, so Ray's per-task overhead does not dominate), and writes

- ``RUN/rounds``: the shared ``rounds`` table (:mod:`coactive.datasets.schemas`), one row per cell
  and round;
- ``RUN/trace``: per cell and round, what the robot showed and what the user answered (top
  trajectory id, feedback kind and id, skipped, satisfied);
- ``RUN/cells``: one row per finished cell (hyper-parameter chosen in hindsight, feedback
  counts, the final top trajectory and its self and cross scores);
- ``RUN/study.json``: the full config, ``coactive.__version__`` and the seeds.

All three tables are directories of part files, one per Ray batch, written atomically; the
``cells`` part of a batch is written last, so a cell counts as done exactly when its ``cells``
row exists. Re-running into the same RUN resumes: finished cells are skipped and parts of a
batch that died half-written are removed first.

One round of a cell, on the task's context (the untrained setting learns per task, as the
paper's Table 1 does): the learner ranks the candidate set (or, with ``subsample`` k > 0, k
candidates drawn afresh each round from it); the regret is s*(y*) - s*(y_t) with y_t the top of
the ranking and y* the best of the candidates ranked; nDCG@1 and @3 use the user's 1-5 Likert
gains of those candidates; the simulated user answers and the learner updates.

Seeds: seed index i of a study with base seed S is ``derive_seed(S, "seed", i)`` (the ``seed``
column). Within a cell the user's randomness depends on the seed, task, alpha, noise and
persona but not on the algorithm, so algorithms are compared on the same random user
(common random numbers); a linear user's w* depends on the seed only (one user per seed).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
import time
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from coactive.errors import ConfigError, DatasetError
from coactive.seeding import derive_seed, np_random

USERS: tuple[str, ...] = ("expert", "linear")
FEEDBACKS: tuple[str, ...] = ("rerank", "zerog", "alpha", "rerank+zerog")
BASE_ALGORITHMS: tuple[str, ...] = (
    "tpp", "tpp:object-object", "tpp:robot-arm", "tpp:object-trajectory",
    "tpp:object-environment", "mmp-online", "oracle-svm", "manual", "geometric",
    "tpp-pretrained", "mmp-online-pretrained",
)
PRETRAINED: frozenset[str] = frozenset({"tpp-pretrained", "mmp-online-pretrained", "oracle-svm"})
"""Algorithms that are fitted on the training tasks before the first round."""
STATIC: frozenset[str] = frozenset({"manual", "geometric", "oracle-svm"})
"""Algorithms whose ranking never changes with feedback (scores are per candidate)."""
VARIANT_KINDS: tuple[str, ...] = ("object", "env", "both")
DEFAULT_MMP_C_GRID: tuple[float, ...] = (0.01, 0.1, 1.0, 10.0, 100.0)

# Fields that do not change what a cell computes: a resumed RUN may differ in these.
_RUNTIME_FIELDS = frozenset({"workers", "ray_address", "record", "batch_size"})


def _floats(values: Iterable[Any], name: str) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be numbers, got {values!r}") from None
    return out


@dataclass(frozen=True)
class StudyConfig:
    """Everything a study computes from; stored in ``RUN/study.json``."""

    study: str = "custom"
    """The study's name (the ``study`` column)."""
    algorithms: tuple[str, ...] = ("tpp",)
    """Learner names of :func:`coactive.learners.registry.make_learner`."""
    user: str = "expert"
    """``expert`` (the simulated expert, geometric judgement) or ``linear`` (hidden w*)."""
    personas: tuple[str, ...] = ("default",)
    """Expert personas (:data:`coactive.labeling.preferences.PERSONAS`); ignored for the linear
    user."""
    alphas: tuple[float, ...] = (1.0,)
    """Requested informativeness of the feedback, each in (0, 1]."""
    noises: tuple[float, ...] = (0.0,)
    """Feedback noise levels: the sd of the user's perception noise on scores normalised over
    the task's candidates (:class:`coactive.labeling.feedback.NoiseModel` ``sigma``), each >= 0."""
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
    """``others``: the base tasks other than the test task's own base; ``base``: all base tasks."""
    pretrain_rounds: int = 5
    """Feedback rounds per training task when pre-training an online learner."""
    subsample: int = 0
    """0: every round ranks the task's whole candidate set; k > 0: k candidates drawn afresh
    each round (a changing context for the regret study)."""
    rerank_depth: int = 0
    """How many trajectories below the top a re-ranking user watches (0: the whole list); with
    ``rerank+zerog`` the user turns to zero-G when none of them is better."""
    until_satisfied: bool = False
    """End a cell at the first round the user is satisfied with the top trajectory."""
    mmp_c_grid: tuple[float, ...] = DEFAULT_MMP_C_GRID
    """MMP-online's C, chosen in hindsight from this grid (as the paper does, to favour it)."""
    mmp_c_selection: str = "study"
    """``study``: one C per MMP algorithm and setting (user, persona, alpha, noise, feedback),
    the grid value with the best result over all of the study's tasks and seeds -- the paper's
    "C chosen in hindsight". ``cell``: the best C for each task and seed on its own, which
    favours MMP-online further (a best-of-grid pick on each cell's noise)."""
    workers: int = 0
    """Ray CPUs for a local instance (0: all cores); -1 runs in this process without Ray."""
    ray_address: str | None = None
    """An existing Ray cluster to join (else ``RAY_ADDRESS``, else a local instance)."""
    batch_size: int = 0
    """Cells per Ray task (0: chosen from the grid size and worker count)."""
    record: bool = True
    """Write ``RUN/study.rrd`` (learning curves, top trajectory per round) at the end."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("algorithms", "personas", "variants"):
            v = getattr(self, name)
            if isinstance(v, str):
                v = tuple(x.strip() for x in v.split(",") if x.strip())
            set_(self, name, tuple(v))
        set_(self, "personas", tuple(str(p) for p in self.personas) or ("default",))
        set_(self, "alphas", _floats(self.alphas, "alphas"))
        set_(self, "noises", _floats(self.noises, "noises"))
        set_(self, "mmp_c_grid", _floats(self.mmp_c_grid, "mmp_c_grid"))
        if self.tasks is not None:
            t = self.tasks.split(",") if isinstance(self.tasks, str) else self.tasks
            set_(self, "tasks", tuple(str(x).strip() for x in t if str(x).strip()))
        if not self.algorithms:
            raise ConfigError("algorithms: expected at least one, found none")
        unknown = [a for a in self.algorithms if a not in BASE_ALGORITHMS]
        if unknown:
            raise ConfigError(f"unknown algorithms {unknown}; known: {', '.join(BASE_ALGORITHMS)}")
        if len(set(self.algorithms)) != len(self.algorithms):
            raise ConfigError(f"algorithms listed twice: {self.algorithms}")
        if self.user not in USERS:
            raise ConfigError(f"user must be one of {USERS}, got {self.user!r}")
        if self.feedback not in FEEDBACKS:
            raise ConfigError(f"feedback must be one of {FEEDBACKS}, got {self.feedback!r}")
        if not self.alphas or any(not 0.0 < a <= 1.0 for a in self.alphas):
            raise ConfigError(f"alphas must be in (0, 1], got {self.alphas}")
        if not self.noises or any(n < 0 or not math.isfinite(n) for n in self.noises):
            raise ConfigError(f"noises must be finite and >= 0, got {self.noises}")
        if not self.mmp_c_grid or any(c <= 0 for c in self.mmp_c_grid):
            raise ConfigError(f"mmp_c_grid must be positive numbers, got {self.mmp_c_grid}")
        if self.mmp_c_selection not in ("study", "cell"):
            raise ConfigError(
                f"mmp_c_selection must be 'study' or 'cell', got {self.mmp_c_selection!r}")
        for name, low in (("rounds", 1), ("seeds", 1), ("seed", 0), ("max_tasks", 0),
                          ("subsample", 0), ("batch_size", 0), ("workers", -1),
                          ("pretrain_rounds", 0), ("rerank_depth", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise ConfigError(f"{name} must be an integer >= {low}, got {v!r}")
            set_(self, name, int(v))
        bad = [v for v in self.variants if v not in VARIANT_KINDS]
        if bad:
            raise ConfigError(f"unknown variants {bad}; known: {', '.join(VARIANT_KINDS)}")
        if self.pretrain_on not in ("others", "base"):
            raise ConfigError(f"pretrain_on must be 'others' or 'base', got {self.pretrain_on!r}")
        for name in ("slack", "satisfied_tol"):
            v = float(getattr(self, name))
            if not (v >= 0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be finite and >= 0, got {v}")
            set_(self, name, v)
        if self.subsample == 1:
            raise ConfigError("subsample must be 0 (whole set) or at least 2 candidates")

    # ----------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly fields (tuples become lists)."""
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v)
                for f in dataclasses.fields(self)}

    def fingerprint(self) -> str:
        """A hash of the fields that change what cells compute (not workers, Ray address...)."""
        d = {k: v for k, v in self.to_dict().items() if k not in _RUNTIME_FIELDS}
        return hashlib.sha1(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]

    def seed_values(self) -> tuple[int, ...]:
        """The seed of each seed index, as recorded in the ``seed`` column."""
        return tuple(derive_seed(self.seed, "seed", i) for i in range(self.seeds))


def config_fields() -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(StudyConfig))


def load_config(
    preset_name: str | None = None,
    config_file: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> StudyConfig:
    """The config of a preset, refined by a TOML file, refined by ``overrides`` (flags win).

    The TOML file holds StudyConfig fields at the top level (or under ``[study]``), for example
    ``algorithms = ["tpp", "mmp-online"]``, ``alphas = [0.25, 1.0]``, ``rounds = 100``; it may
    name its own ``preset``. Unknown keys raise :class:`ConfigError`.
    """
    from coactive.reports.presets import preset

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
    known = set(config_fields())
    unknown = sorted(set(fields) - known)
    if unknown:
        raise ConfigError(f"unknown study settings {unknown}; known: {sorted(known)}")
    return StudyConfig(**fields)


# --------------------------------------------------------------------------------------------
# The grid


@dataclass(frozen=True, order=True)
class Cell:
    """One independent run: an algorithm learning one task from one simulated user."""

    algorithm: str
    """Learner name (the ``algorithm`` column)."""
    user: str
    """``expert`` or ``linear``."""
    persona: str | None
    """Expert persona (None: default, or the linear user)."""
    alpha: float
    """Requested alpha."""
    noise: float
    """Feedback noise."""
    feedback: str
    """Feedback kind."""
    task_id: str
    """The task (a variant id in the generalisation study)."""
    seed: int
    """The cell's seed (the ``seed`` column)."""
    c: float | None = None
    """MMP-online's C when the study picks C in hindsight over the whole study: each grid
    value is a cell of its own (``RUN/mmp-grid``) and the chosen one's rows are copied into
    the study's tables. None otherwise."""

    @property
    def key(self) -> str:
        """A stable identifier (resume bookkeeping)."""
        return "|".join(str(v) for v in dataclasses.astuple(self))


def study_tasks(config: StudyConfig, dataset: Any) -> tuple[list[str], list[str]]:
    """(test task ids, base task ids available for pre-training) of ``config`` on ``dataset``.

    Raises :class:`DatasetError` naming what is missing (a variant study on a dataset built
    without variants stops here, before any work).
    """
    have = list(dataset.task_ids())
    base = [t for t in have if "~" not in t]
    if config.tasks is not None:
        missing = [t for t in config.tasks if t not in have]
        if missing:
            raise DatasetError(f"tasks {missing} are not in the dataset; it holds {have}")
        chosen = ([t for t in config.tasks if "~" not in t] if config.variants
                  else list(config.tasks))
    else:
        chosen = base
    if config.variants:
        if not dataset.has_variants():
            raise DatasetError(
                f"study {config.study!r} needs a dataset with the generalisation variants "
                f"(~object, ~env, ~both) and this one has none; build one with "
                f"`coactive generate --tasks all --out DIR` (all base tasks and their variants)"
            )
        test = [f"{t}~{k}" for t in chosen for k in config.variants]
        missing = [t for t in test if t not in have]
        if missing:
            raise DatasetError(f"variants {missing[:6]} are not in the dataset; build it with "
                               f"`coactive generate --tasks all --out DIR`")
    else:
        test = chosen
    if config.max_tasks:
        test = test[: config.max_tasks]
    if not test:
        raise DatasetError("the study selects no tasks from the dataset")
    return test, base


def build_grid(config: StudyConfig, task_ids: Sequence[str]) -> list[Cell]:
    """Every cell of the study, in a fixed order."""
    personas = config.personas if config.user == "expert" else (None,)
    cells = []
    for a, p, al, n, t, s in itertools.product(
            config.algorithms, personas, config.alphas, config.noises, task_ids,
            config.seed_values()):
        cs: tuple[float | None, ...] = (None,)
        if a.startswith("mmp-online") and config.mmp_c_selection == "study":
            cs = config.mmp_c_grid
        cells.extend(Cell(algorithm=a, user=config.user, persona=p, alpha=al, noise=n,
                          feedback=config.feedback, task_id=t, seed=s, c=c) for c in cs)
    return cells


# --------------------------------------------------------------------------------------------
# What a worker needs: the candidate sets, scaled once for every learner, and the Likert gains


@dataclass(frozen=True, eq=False)
class StudyContext:
    """The data every cell of a study reads (shipped once to the Ray object store)."""

    config: StudyConfig
    """The study."""
    sets: Mapping[str, Any]
    """task id -> scaled CandidateSet (every learner and user sees the same features)."""
    train_ids: Mapping[str, tuple[str, ...]]
    """test task id -> base task ids a pre-trained learner is fitted on."""
    gains: Mapping[tuple[str | None, str], np.ndarray] = field(default_factory=dict)
    """(persona, task id) -> (n,) Likert gains of the expert persona (labels table if it holds
    them, else computed from the persona's s*)."""
    persona_names: tuple[str | None, ...] = (None,)
    """Personas whose gains are in ``gains`` (self and cross scores)."""
    featurizer: Any = None
    """phi of zero-G edits, scaled like ``sets`` (None: the users' default featurizer)."""
    scores: Mapping[tuple[str | None, str], np.ndarray] = field(default_factory=dict)
    """(persona, task id) -> (n,) the expert persona's s* of the task's candidates."""

    def preference(self, cell: Cell, task_ids: Sequence[str]) -> Any:
        """The cell's hidden preference model, serving the known s* of ``task_ids``' candidates."""
        if cell.user == "linear":
            model = _linear(cell.seed)
            s = {i: float(v) for t in task_ids
                 for i, v in zip(self.sets[t].trajectory_ids, model.score(self.sets[t]),
                                 strict=True)}
        else:
            model = _expert(cell.persona)
            s = {i: float(v) for t in task_ids
                 for i, v in zip(self.sets[t].trajectory_ids, self.scores[(cell.persona, t)],
                                 strict=True)}
        return CachedPreference(model, s)


def _labels_gains(dataset: Any,
                  sets: Mapping[str, Any]) -> dict[tuple[str | None, str], np.ndarray]:
    """Likert ratings from the dataset's ``labels`` table, where it covers a task's candidates
    for a simulated persona (the newest label of each trajectory wins)."""
    try:
        labels = dataset.read_labels()
    except Exception:  # a dataset without labels: gains are computed instead
        return {}
    if labels is None:
        return {}
    df = labels.to_pandas() if hasattr(labels, "to_pandas") else labels
    if len(df) == 0:
        return {}
    # Only the simulated expert's personas (the linear user's labels carry no persona).
    df = df[(df["source"] == "simulated") & df["persona"].notna()
            & df["labeller"].str.startswith("sim:expert")]
    out: dict[tuple[str | None, str], np.ndarray] = {}
    df = df.sort_values("created_at") if "created_at" in df else df
    for (persona, task_id), g in df.groupby(["persona", "task_id"]):
        cs = sets.get(task_id)
        if cs is None:
            continue
        latest = g.drop_duplicates("trajectory_id", keep="last").set_index("trajectory_id")
        if not set(cs.trajectory_ids) <= set(latest.index):
            continue
        key = str(persona)
        out[(key, task_id)] = latest.loc[list(cs.trajectory_ids), "rating"].to_numpy(np.float64)
    return out


def _scale(sets: Sequence[Any]) -> tuple[dict[str, Any], Any]:
    """One :class:`coactive.learners.scaling.FeatureScaler` fitted on every set, applied to each."""
    from coactive.learners.scaling import FeatureScaler

    scaler = FeatureScaler().fit(list(sets))
    return {cs.task_id: scaler.transform(cs) for cs in sets}, scaler


@dataclass(frozen=True)
class ScaledFeaturizer:
    """phi of new (zero-G) trajectories through the study's scaler, so that feedback phi is in
    the same units as the candidates' (picklable, for Ray)."""

    scaler: Any
    """The fitted :class:`coactive.learners.scaling.FeatureScaler`."""

    def __call__(self, task: Any, trajectories: Sequence[Any]) -> np.ndarray:
        from coactive.labeling.feedback import default_featurizer

        return self.scaler.transform_phi(default_featurizer(task, trajectories))


def build_context(config: StudyConfig, dataset_dir: str | Path) -> tuple[StudyContext, list[Cell]]:
    """Load the dataset, check the study against it, scale features and compute gains."""
    from coactive.datasets import Dataset

    ds = Dataset(dataset_dir)
    if "zerog" in config.feedback:
        try:  # the zero-G editor needs the Baxter model and OMPL
            import coactive.simulation.planner  # noqa: F401
            from coactive.labeling.feedback import ZeroGEditor  # noqa: F401
        except ImportError as exc:
            raise ConfigError(
                f"feedback {config.feedback!r} needs the zero-G editor "
                f"(labeling.feedback.ZeroGEditor and the planner), which this installation "
                f"lacks ({exc}); use --feedback rerank") from None
    test, base = study_tasks(config, ds)
    needs_pretrain = any(a in PRETRAINED for a in config.algorithms)
    train_ids: dict[str, tuple[str, ...]] = {}
    for t in test:
        own = t.split("~")[0]
        ids = [b for b in base if config.pretrain_on == "base" or b != own]
        train_ids[t] = tuple(ids) if needs_pretrain else ()
    load = sorted(set(test) | {b for ids in train_ids.values() for b in ids})
    raw = {cs.task_id: cs for cs in ds.candidate_sets(load, with_trajectories=True)}
    # One scaler for all learners and users, fitted on every loaded set (unsupervised).
    sets, scaler = _scale(list(raw.values()))
    personas: tuple[str | None, ...] = config.personas if config.user == "expert" else ()
    gains: dict[tuple[str | None, str], np.ndarray] = {}
    scores: dict[tuple[str | None, str], np.ndarray] = {}
    if personas:
        from_labels = _labels_gains(ds, raw)
        for p in personas:
            model = _expert(p)
            for t in load:
                scores[(p, t)] = np.asarray(model.score(sets[t]), dtype=np.float64)
                g = from_labels.get((p, t))
                gains[(p, t)] = g if g is not None else _likert(scores[(p, t)], sets[t], model)
    ctx = StudyContext(config=config, sets=sets, train_ids=train_ids, gains=gains,
                       persona_names=personas or (None,), featurizer=ScaledFeaturizer(scaler),
                       scores=scores)
    return ctx, build_grid(config, test)


# --------------------------------------------------------------------------------------------
# Adapters to the users and learners (one place to change when their interfaces move)


class CachedPreference:
    """A preference model whose s* of known candidates is looked up, not recomputed.

    The simulated user asks for s* of the ranked set every round; for the expert that is a
    geometric evaluation of every candidate, the same in every round and cell of a task. The
    study computes it once per (persona, task) and serves it from here; trajectories that are
    not candidates (zero-G edits) go to the wrapped model.
    """

    def __new__(cls, model: Any, scores: Mapping[str, float]):
        from coactive.labeling.base import PreferenceModel

        # Built as a subclass of PreferenceModel at call time so that importing this module
        # does not import labeling (and SimulatedUser's isinstance check holds).
        sub = _cached_class(PreferenceModel)
        obj = object.__new__(sub)
        obj.model = model
        obj.scores = dict(scores)
        obj.name = getattr(model, "name", "model")
        obj.supports_myopia = getattr(model, "supports_myopia", False)
        return obj


@lru_cache(maxsize=1)
def _cached_class(base: type) -> type:
    class _Cached(base):  # type: ignore[misc, valid-type]
        def score(self, cs: Any) -> np.ndarray:
            try:
                return np.fromiter((self.scores[t] for t in cs.trajectory_ids), np.float64, cs.n)
            except KeyError:
                return np.asarray(self.model.score(cs), dtype=np.float64)

        def score_trajectories(self, task, trajectories, phi=None, **kw):
            return self.model.score_trajectories(task, trajectories, phi, **kw)

        def score_myopic(self, cs, gamma):
            return self.model.score_myopic(cs, gamma)

        def __getattr__(self, name):  # persona, norm_w_, w_ ... of the wrapped model
            if name in ("model", "scores"):
                raise AttributeError(name)
            return getattr(self.model, name)

        def __reduce__(self):
            return (CachedPreference, (self.model, self.scores))

        @property
        def labeller_id(self) -> str:
            return self.model.labeller_id

    _Cached.__name__ = _Cached.__qualname__ = "CachedPreference"
    return _Cached


def _expert(persona: str | None) -> Any:
    from coactive.labeling.preferences import ExpertUser

    return ExpertUser(persona=persona or "default")


def _linear(seed: int) -> Any:
    from coactive.labeling.preferences import LinearUser

    return LinearUser(seed=derive_seed(seed, "linear-user"))


def _likert(scores: np.ndarray, cs: Any, pref: Any = None) -> np.ndarray:
    """Noiseless 1-5 gains of scores s* over a task's candidates (worst 1, best 5)."""
    from coactive.labeling.likert import LikertLabeller
    from coactive.labeling.preferences import LinearUser

    lab = LikertLabeller(pref if pref is not None else LinearUser(seed=0), noise=0.0)
    return lab.rate(cs, np.asarray(scores, dtype=np.float64)).astype(np.float64)


def _simulated_user(pref: Any, kind: str, alpha: float, noise: float, seed: int,
                    ctx: StudyContext) -> Any:
    from coactive.labeling.feedback import NoiseModel, SimulatedUser

    cfg = ctx.config
    return SimulatedUser(pref, feedback=kind, alpha=alpha, noise=NoiseModel(sigma=noise),
                         slack=cfg.slack, satisfied_tol=cfg.satisfied_tol, seed=seed,
                         featurizer=ctx.featurizer, depth=cfg.rerank_depth or None)


def _learner(name: str, c: float | None) -> Any:
    kw: dict[str, Any] = {} if c is None else {"C": c}
    try:
        from coactive.learners.registry import make_learner
    except ModuleNotFoundError as exc:  # the registry is optional: build the classes directly
        if exc.name != "coactive.learners.registry":
            raise
        return _learner_direct(name, kw)
    return make_learner(name, **kw)


def _learner_direct(name: str, kw: dict[str, Any]) -> Any:
    from coactive.learners.baselines import Geometric, ManualPlanner
    from coactive.learners.mmp import MMPOnline
    from coactive.learners.oracle import OracleSVM
    from coactive.learners.tpp import TPP

    if name == "tpp" or name.startswith("tpp:"):
        return TPP(features=name.partition(":")[2] or "all")
    if name == "mmp-online":
        return MMPOnline(**kw)
    if name == "oracle-svm":
        return OracleSVM()
    if name == "manual":
        return ManualPlanner()
    if name == "geometric":
        return Geometric()
    raise ConfigError(f"unknown learner {name!r}")


# --------------------------------------------------------------------------------------------
# One cell


@dataclass(frozen=True)
class CellResult:
    """What one cell produced."""

    rounds: list[dict[str, Any]]
    """Rows of the ``rounds`` table."""
    trace: list[dict[str, Any]]
    """Rows of ``RUN/trace``."""
    summary: dict[str, Any]
    """The cell's ``RUN/cells`` row."""


def stable_rank(scores: np.ndarray) -> np.ndarray:
    from coactive.learners.base import stable_rank as rank

    return np.asarray(rank(scores), dtype=np.int64)


def _ndcg(ranking: np.ndarray, gains: np.ndarray, k: int) -> float:
    from coactive.learners.metrics import ndcg_at_k

    return float(ndcg_at_k(ranking, gains, k))


def _play(cell: Cell, ctx: StudyContext, c: float | None) -> CellResult:
    """Play the rounds of ``cell`` with learner hyper-parameter ``c``."""
    cfg = ctx.config
    cs_full = ctx.sets[cell.task_id]
    pref = ctx.preference(cell, [cell.task_id, *ctx.train_ids.get(cell.task_id, ())])
    s_full = np.asarray(pref.score(cs_full), dtype=np.float64)
    if cell.user == "linear":
        gains_full = _likert(s_full, cs_full, pref)
    else:
        gains_full = ctx.gains[(cell.persona, cell.task_id)]
    user_seed = derive_seed(cell.seed, "user", cell.task_id, cell.alpha, cell.noise,
                            cell.persona, cell.feedback)
    kinds = ("rerank", "zerog") if cell.feedback == "rerank+zerog" else (cell.feedback,)
    users = {k: _simulated_user(pref, k, cell.alpha, cell.noise, derive_seed(user_seed, k), ctx)
             for k in kinds}
    rng, _ = np_random(user_seed)
    ctx_rng, _ = np_random(derive_seed(cell.seed, "context", cell.task_id))
    learner = _learner(cell.algorithm.removesuffix("-pretrained"), c)
    train = [ctx.sets[t] for t in ctx.train_ids.get(cell.task_id, ())]
    if cell.algorithm == "oracle-svm":
        # Batch SVM-rank on the user's ratings of the training tasks; it never updates.
        learner.fit(train, _train_ratings(cell, ctx, pref, train))
    elif cell.algorithm.endswith("-pretrained"):
        # Pre-training is the same interaction on the other tasks, before the test task.
        pre_rng, _ = np_random(derive_seed(user_seed, "pretrain"))
        for tcs in train:
            for _ in range(cfg.pretrain_rounds):
                ranking = np.asarray(learner.rank(tcs), dtype=np.int64)
                ev = _answer(users, kinds, tcs, ranking, pre_rng)
                if ev.has_feedback:
                    learner.update(tcs, int(ev.shown_index), np.asarray(ev.feedback_phi))

    # A learner that never learns ranks by a fixed per-candidate score: score the task once
    # (Manual's geometric costs are the expensive part of a cell otherwise).
    static_scores = (np.asarray(learner.score(cs_full), dtype=np.float64)
                     if cell.algorithm in STATIC else None)
    rounds, trace = [], []
    regrets, xis = [], []
    counts = {"rerank": 0, "zerog": 0, "alpha": 0, "none": 0}
    # R of the bound, on the context's features translated to their mean (labeling.bound)
    center = cs_full.phi.mean(axis=0)
    max_norm = _row_norm_max(cs_full.phi, center)
    satisfied_round = None
    for t in range(1, cfg.rounds + 1):
        if cfg.subsample and cfg.subsample < cs_full.n:
            idx = np.sort(ctx_rng.choice(cs_full.n, size=cfg.subsample, replace=False))
            cs = _subset(cs_full, idx)
        else:
            idx = np.arange(cs_full.n)
            cs = cs_full
        s = s_full[idx]
        gains = gains_full[idx]
        if static_scores is not None:
            ranking = stable_rank(static_scores[idx])
        else:
            ranking = np.asarray(learner.rank(cs), dtype=np.int64)
        top = int(ranking[0])
        regret = float(s.max() - s[top])
        regrets.append(regret)
        ev = _answer(users, kinds, cs, ranking, rng)
        used = str(ev.kind)
        counts[used] = counts.get(used, 0) + 1
        if ev.has_feedback:
            learner.update(cs, int(ev.shown_index), np.asarray(ev.feedback_phi, dtype=np.float64))
            max_norm = max(max_norm, float(np.linalg.norm(np.asarray(ev.feedback_phi) - center)))
        xi = None if ev.xi is None else float(ev.xi)
        xis.append(0.0 if xi is None else xi)
        rounds.append({
            "study": cfg.study, "algorithm": cell.algorithm, "user": cell.user,
            "persona": cell.persona, "alpha": cell.alpha, "noise": cell.noise,
            "feedback": cell.feedback, "task_id": cell.task_id, "activity": cs.task.activity,
            "seed": cell.seed, "round": t, "regret": regret,
            "avg_regret": float(np.mean(regrets)),
            "ndcg1": _ndcg(ranking, gains, 1), "ndcg3": _ndcg(ranking, gains, 3),
            "alpha_achieved": None if ev.alpha_achieved is None else float(ev.alpha_achieved),
            "xi": xi, "bound": None,
        })
        trace.append({
            "algorithm": cell.algorithm, "persona": cell.persona, "alpha": cell.alpha,
            "noise": cell.noise, "task_id": cell.task_id, "seed": cell.seed, "round": t,
            "top_trajectory_id": cs.trajectory_ids[top],
            "feedback_kind": used,
            "feedback_id": ev.feedback_id,
            "satisfied": bool(ev.satisfied),
        })
        if ev.satisfied and satisfied_round is None:
            satisfied_round = t
            if cfg.until_satisfied:
                break
    if cell.user == "linear":
        from coactive.labeling.bound import regret_bound

        bound = np.asarray(regret_bound(None, max_norm, float(pref.norm_w_), cell.alpha,
                                        np.asarray(xis)), dtype=np.float64)
        for row, b in zip(rounds, bound, strict=True):
            row["bound"] = float(b)
    final_rank = (stable_rank(static_scores) if static_scores is not None
                  else np.asarray(learner.rank(cs_full), dtype=np.int64))
    final_top = int(final_rank[0])
    summary = {
        "algorithm": cell.algorithm, "user": cell.user, "persona": cell.persona,
        "alpha": cell.alpha, "noise": cell.noise, "feedback": cell.feedback,
        "task_id": cell.task_id, "activity": cs_full.task.activity, "seed": cell.seed,
        "cell": cell.key, "C": c, "rounds_played": len(regrets),
        "satisfied_round": satisfied_round, "n_rerank": counts.get("rerank", 0),
        "n_zerog": counts.get("zerog", 0), "n_alpha": counts.get("alpha", 0),
        "final_top_id": cs_full.trajectory_ids[final_top],
        "self_score": float(gains_full[final_top]),
        "cross_scores": json.dumps({
            str(p): float(ctx.gains[(p, cell.task_id)][final_top])
            for p in ctx.persona_names if p != cell.persona and (p, cell.task_id) in ctx.gains
        }),
        "R": max_norm, "norm_w": float(pref.norm_w_) if cell.user == "linear" else None,
    }
    return CellResult(rounds, trace, summary)


def _answer(users: Mapping[str, Any], kinds: Sequence[str], cs: Any, ranking: np.ndarray,
            rng: np.random.Generator) -> Any:
    ev = users[kinds[0]].feedback(cs, ranking, rng)
    if len(kinds) > 1 and ev.kind == "none" and not (ev.skipped or ev.satisfied):
        # Re-ranking found nothing better in the list: the user edits the trajectory (zero-G).
        ev = users[kinds[1]].feedback(cs, ranking, rng)
    return ev


def _train_ratings(cell: Cell, ctx: StudyContext, pref: Any,
                   train: Sequence[Any]) -> list[np.ndarray]:
    """The 1-5 ratings of the training sets by the cell's user (what Oracle-SVM learns from)."""
    if cell.user == "linear":
        return [_likert(pref.score(cs), cs, pref) for cs in train]
    return [ctx.gains[(cell.persona, cs.task_id)] for cs in train]


def _row_norm_max(phi: np.ndarray, center: np.ndarray | None = None) -> float:
    from coactive.labeling.bound import measured_R

    return float(measured_R(phi, center))


def _subset(cs: Any, idx: np.ndarray) -> Any:
    from coactive.datasets.candidates import CandidateSet

    trajs = None if cs.trajectories is None else tuple(cs.trajectories[i] for i in idx)
    return CandidateSet(task=cs.task, trajectory_ids=tuple(cs.trajectory_ids[i] for i in idx),
                        phi=cs.phi[idx], trajectories=trajs)


def _hindsight_value(user: str, rounds: Sequence[Mapping[str, Any]]) -> float:
    """What "best in hindsight" maximises: the mean of nDCG@1 and nDCG@3 over the rounds for
    the expert user, minus the final average regret for the linear user."""
    if user == "linear":
        return -float(rounds[-1]["avg_regret"])
    return float(np.mean([(r["ndcg1"] + r["ndcg3"]) / 2 for r in rounds]))


def run_cell(cell: Cell, ctx: StudyContext) -> CellResult:
    """Play one cell. A cell with ``c`` set plays MMP-online with that C (study-level
    selection happens after every cell is done, in :func:`select_mmp_in_hindsight`); with
    ``mmp_c_selection = "cell"``, MMP-online is played once per C of ``mmp_c_grid`` and the
    best C for this cell is kept."""
    if not cell.algorithm.startswith("mmp-online"):
        return _play(cell, ctx, None)
    if cell.c is not None:
        return _play(cell, ctx, cell.c)
    best, best_value = None, -math.inf
    for c in ctx.config.mmp_c_grid:
        res = _play(cell, ctx, c)
        value = _hindsight_value(cell.user, res.rounds)
        if value > best_value:
            best, best_value = res, value
    if best is None:  # pragma: no cover - StudyConfig refuses an empty grid
        raise ConfigError("mmp_c_grid is empty")
    return best


def run_batch(cells: Sequence[Cell], ctx: StudyContext) -> list[CellResult]:
    """Play several cells in order (one Ray task)."""
    return [run_cell(c, ctx) for c in cells]


# --------------------------------------------------------------------------------------------
# Tables of a RUN directory

_KEY_COLUMNS = ("algorithm", "persona", "alpha", "noise", "task_id", "seed")


def _trace_schema():
    from coactive.datasets.schemas import schema

    return schema("trace")


def _cells_schema():
    from coactive.datasets.schemas import schema

    return schema("cells")


MMP_GRID_DIR = "mmp-grid"
"""Sub-directory of a RUN holding every C's MMP-online cells when C is chosen per study."""


def _write_batch(run: Path, batch_id: str, results: Sequence[CellResult],
                 cells: Sequence[Cell]) -> None:
    """Write a batch's rows; cells of a study-level C grid go to ``RUN/mmp-grid``."""
    by_c: dict[float, list[CellResult]] = {}
    for res, cell in zip(results, cells, strict=True):
        if cell.c is not None:
            by_c.setdefault(cell.c, []).append(res)
    for c, grid in by_c.items():
        _write_tables(_grid_dir(run, c), batch_id, grid)
    main = [res for res, cell in zip(results, cells, strict=True) if cell.c is None]
    if main:
        _write_tables(run, batch_id, main)


def _write_tables(run: Path, batch_id: str, results: Sequence[CellResult]) -> None:
    import pyarrow as pa

    from coactive.datasets.io import part_name, write_parquet_atomic, write_table

    rounds = [r for res in results for r in res.rounds]
    write_table(run / "rounds", batch_id, pa.Table.from_pylist(rounds), "rounds")
    trace = [r for res in results for r in res.trace]
    write_parquet_atomic(run / "trace" / part_name(batch_id),
                         pa.Table.from_pylist(trace, schema=_trace_schema()))
    cells = [{**res.summary, "batch": batch_id} for res in results]
    # Written last: a cell is done exactly when its row is here.
    write_parquet_atomic(run / "cells" / part_name(batch_id),
                         pa.Table.from_pylist(cells, schema=_cells_schema()))


def _read_dir(directory: Path, schema: Any):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from coactive.datasets.io import part_files

    parts = part_files(directory)
    if not parts:
        return schema.empty_table()
    return pa.concat_tables([pq.read_table(p, schema=schema) for p in parts])


def read_rounds(run: str | Path):
    """``RUN/rounds`` as a pandas DataFrame, sorted by cell and round."""
    from coactive.datasets.io import read_table

    df = read_table(Path(run) / "rounds", "rounds").to_pandas()
    return df.sort_values([*_KEY_COLUMNS, "round"], na_position="first").reset_index(drop=True)


def read_trace(run: str | Path):
    """``RUN/trace`` as a pandas DataFrame, sorted by cell and round."""
    df = _read_dir(Path(run) / "trace", _trace_schema()).to_pandas()
    return df.sort_values([*_KEY_COLUMNS, "round"], na_position="first").reset_index(drop=True)


def read_cells(run: str | Path):
    """``RUN/cells`` as a pandas DataFrame, sorted by cell."""
    df = _read_dir(Path(run) / "cells", _cells_schema()).to_pandas()
    return df.sort_values(list(_KEY_COLUMNS), na_position="first").reset_index(drop=True)


def read_study(run: str | Path) -> dict[str, Any]:
    """``RUN/study.json``."""
    path = Path(run) / "study.json"
    if not path.exists():
        raise DatasetError(f"{run} is not a study run directory (no study.json)")
    return json.loads(path.read_text())


def _clean_partial(run: Path) -> set[str]:
    """Remove parts of batches whose ``cells`` part is missing; return the done cell keys."""
    import pyarrow.parquet as pq

    from coactive.datasets.io import part_files, part_key

    done_batches = {part_key(p.name) for p in part_files(run / "cells")}
    for sub in ("rounds", "trace"):
        for p in part_files(run / sub):
            if part_key(p.name) not in done_batches:
                p.unlink()
    keys: set[str] = set()
    for p in part_files(run / "cells"):
        keys.update(pq.read_table(p, columns=["cell"]).column("cell").to_pylist())
    return keys


# --------------------------------------------------------------------------------------------
# The study


@dataclass(frozen=True)
class StudyRun:
    """What :func:`run_study` did."""

    run: Path
    """The RUN directory."""
    cells_total: int
    """Cells in the grid."""
    cells_run: int
    """Cells run now (the rest were already done)."""
    seconds: float
    """Wall time of the cells (not counting loading the dataset, starting Ray or the
    recording)."""
    ray_start_seconds: float = 0.0
    """Time spent connecting to or starting Ray."""


def _batches(cells: Sequence[Cell], size: int) -> list[list[Cell]]:
    """Batches of about ``size`` cells, dealt round-robin: the grid is algorithm-major, and a
    batch of consecutive cells would hold one algorithm only (MMP-online's cells cost many
    times TPP's), leaving a worker idle behind the last heavy batch."""
    n = max(1, math.ceil(len(cells) / max(1, size)))
    return [list(cells[i::n]) for i in range(n) if cells[i::n]]


def _batch_id(cells: Sequence[Cell]) -> str:
    return hashlib.sha1("\n".join(c.key for c in cells).encode()).hexdigest()[:16]


def _write_manifest(run: Path, config: StudyConfig, dataset_dir: str | Path, n_cells: int) -> None:
    from coactive import __version__
    from coactive.datasets.io import atomic_write_json

    atomic_write_json(run / "study.json", {
        "config": config.to_dict(),
        "fingerprint": config.fingerprint(),
        "coactive_version": __version__,
        "dataset": str(Path(dataset_dir).resolve()),
        "seed": config.seed,
        "seeds": list(config.seed_values()),
        "cells": n_cells,
    })


def run_study(
    config: StudyConfig,
    dataset_dir: str | Path,
    run: str | Path,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> StudyRun:
    """Run the cells of ``config`` not yet done in ``run``; ``progress(done, total)`` is called
    as batches finish. A RUN holding a study with a different config raises ConfigError."""
    run = Path(run)
    ctx, cells = build_context(config, dataset_dir)
    manifest = run / "study.json"
    if manifest.exists():
        old = json.loads(manifest.read_text())
        if old.get("fingerprint") != config.fingerprint():
            raise ConfigError(
                f"{run} holds study {old['config'].get('study')!r} with a different config; "
                f"use a new --out directory (differing: "
                f"{_differing(old['config'], config.to_dict())})"
            )
    run.mkdir(parents=True, exist_ok=True)
    _write_manifest(run, config, dataset_dir, len(cells))
    done = _clean_partial(run).union(
        *(_clean_partial(_grid_dir(run, c)) for c in config.mmp_c_grid))
    todo = [c for c in cells if c.key not in done]
    total = len(cells)
    finished = total - len(todo)
    if progress:
        progress(finished, total)
    start = time.perf_counter()
    ray_start = 0.0
    if todo:
        workers = config.workers or (os.cpu_count() or 1)
        if config.workers == -1:
            for batch in _batches(todo, max(1, config.batch_size or 8)):
                _write_batch(run, _batch_id(batch), run_batch(batch, ctx), batch)
                finished += len(batch)
                if progress:
                    progress(finished, total)
        else:
            finished, ray_start = _run_on_ray(run, ctx, todo, workers, finished, total,
                                              progress)
    select_mmp_in_hindsight(run, config)
    seconds = time.perf_counter() - start - ray_start
    if config.record:
        from coactive.reports.recording import record_study

        record_study(run, ctx)
    return StudyRun(run=run, cells_total=total, cells_run=len(todo), seconds=seconds,
                    ray_start_seconds=ray_start)


SELECTED_BATCH = "mmp-selected"


def _grid_dir(run: Path, c: float) -> Path:
    return run / MMP_GRID_DIR / f"C={c:g}"


def select_mmp_in_hindsight(run: str | Path, config: StudyConfig) -> dict[str, float]:
    """Choose MMP-online's C in hindsight over the whole study and copy the chosen C's rows
    from ``RUN/mmp-grid/C=<c>`` into the study's tables (one part, rewritten atomically each
    time, so a resumed study re-decides on all its cells).

    One C per setting (algorithm, user, persona, alpha, noise, feedback): the grid value whose
    cells have the best mean :func:`_hindsight_value` over the study's tasks and seeds (ties:
    the smaller C). Returns ``{setting: C}``."""
    import pandas as pd
    import pyarrow as pa

    from coactive.datasets.io import part_name, write_parquet_atomic, write_table

    run = Path(run)
    if config.mmp_c_selection != "study":
        return {}
    setting = ["algorithm", "user", "persona", "alpha", "noise", "feedback"]
    per_c: dict[float, tuple[Any, Any, Any]] = {}
    values = []
    for c in config.mmp_c_grid:
        d = _grid_dir(run, c)
        if not (d / "cells").is_dir():
            continue
        cells, rounds, trace = read_cells(d), read_rounds(d), read_trace(d)
        per_c[c] = (cells, rounds, trace)
        for _, grp in rounds.groupby(list(_KEY_COLUMNS), dropna=False, sort=False):
            rows = grp.sort_values("round").to_dict("records")
            values.append({**{k: rows[0][k] for k in setting}, "C": c,
                           "value": _hindsight_value(rows[0]["user"], rows)})
    if not values:
        return {}
    values_df = pd.DataFrame(values)
    chosen: dict[str, float] = {}
    sel = {"cells": [], "rounds": [], "trace": []}
    for keys, grp in values_df.groupby(setting, dropna=False, sort=True):
        means = grp.groupby("C")["value"].mean().sort_index()
        best_c = float(means.idxmax())
        chosen["|".join(str(k) for k in keys)] = best_c
        cells, rounds, trace = per_c[best_c]
        for name, df in (("cells", cells), ("rounds", rounds), ("trace", trace)):
            mask = np.ones(len(df), dtype=bool)
            for col, v in zip(setting, keys, strict=True):
                if col in df.columns:
                    mask &= (df[col].isna() if pd.isna(v) else df[col] == v).to_numpy()
            sel[name].append(df[mask])
    write_table(run / "rounds", SELECTED_BATCH,
                pa.Table.from_pandas(pd.concat(sel["rounds"]), preserve_index=False), "rounds")
    write_parquet_atomic(run / "trace" / part_name(SELECTED_BATCH),
                         pa.Table.from_pandas(pd.concat(sel["trace"]), schema=_trace_schema(),
                                              preserve_index=False))
    write_parquet_atomic(run / "cells" / part_name(SELECTED_BATCH),
                         pa.Table.from_pandas(pd.concat(sel["cells"]).assign(batch=SELECTED_BATCH),
                                              schema=_cells_schema(), preserve_index=False))
    return chosen


def _differing(a: Mapping[str, Any], b: Mapping[str, Any]) -> list[str]:
    return sorted(k for k in set(a) | set(b)
                  if k not in _RUNTIME_FIELDS and a.get(k) != b.get(k))


def _run_on_ray(run: Path, ctx: StudyContext, todo: Sequence[Cell], workers: int,
                finished: int, total: int,
                progress: Callable[[int, int], None] | None) -> tuple[int, float]:
    """Batches of cells as Ray tasks (:func:`coactive.parallel.ray_map`: retried when they fail
    or their worker dies), each batch's tables written as it arrives."""
    import ray

    from coactive.parallel import error_message, ray_map, ray_session

    # A new local instance on loopback unless an address is given (the same rule as
    # `coactive generate`); a Ray already initialised in this process is used as it is.
    with ray_session(workers, ctx.config.ray_address) as session:
        n_cpus = session.cpus if not session.started else workers
        size = ctx.config.batch_size or max(1, math.ceil(len(todo) / (4 * max(1, n_cpus))))
        ctx_ref = ray.put(ctx)
        batches = _batches(todo, size)
        jobs = ((i, (batch, ctx_ref), {}) for i, batch in enumerate(batches))
        for res in ray_map(run_batch, jobs):
            if not res.ok:
                raise DatasetError(
                    f"a batch of {len(batches[res.key])} study cells failed after its retries "
                    f"({error_message(res.error)}); the finished cells are kept: run the same "
                    f"command again to resume") from res.error
            batch = batches[res.key]
            _write_batch(run, _batch_id(batch), res.value, batch)
            finished += len(batch)
            if progress:
                progress(finished, total)
    return finished, session.start_seconds


__all__ = [
    "BASE_ALGORITHMS", "Cell", "CellResult", "FEEDBACKS", "PRETRAINED", "StudyConfig",
    "StudyContext", "StudyRun", "USERS", "build_context", "build_grid", "load_config",
    "read_cells", "read_rounds", "read_study", "read_trace", "run_batch", "run_cell",
    "run_study", "study_tasks",
]
