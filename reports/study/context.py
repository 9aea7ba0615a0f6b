"""What every cell of a study reads, built once and shipped to the Ray object store.

:func:`build_context` loads the dataset, checks the study against it, scales the features
once for every learner and user (:class:`coactive.learners.scaling.FeatureScaler`, fitted on
every loaded candidate set, unsupervised), resolves the study's learners and user in their
registries (the specs travel with the context, so that a learner registered in a notebook
runs on Ray workers too), and precomputes what does not depend on the cell: the user's true
scores s* and 1-5 Likert gains of each task's candidates, per persona, for users whose
scores do not depend on the seed.

With people's ratings as the ground truth (``gains_from``) or people's feedback as the
pre-training (``pretrain_from``), :mod:`coactive.reports.study.gains` and
:mod:`coactive.reports.study.pretraining` check coverage and build what the cells read
(:attr:`StudyContext.truth`, :attr:`StudyContext.pretraining`); personas not built in are
resolved here, once, from the dataset's ``personas/`` and the study's persona files.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from coactive.datasets import Dataset
from coactive.datasets.candidates import CandidateSet
from coactive.errors import DatasetError
from coactive.labeling import registry as users
from coactive.labeling.base import PreferenceModel, UserCapabilities
from coactive.labeling.feedback import default_featurizer
from coactive.labeling.likert import LikertLabeller
from coactive.labeling.preferences import LinearUser
from coactive.labeling.sources import parse_source
from coactive.learners import registry as learners
from coactive.learners.metrics import gain_values
from coactive.learners.scaling import FeatureScaler
from coactive.reports.study.config import STREAM, StudyConfig, pretrain_mode
from coactive.reports.study.gains import HumanTruth, PeopleData
from coactive.reports.study.grid import Cell, build_grid, cell_personas, study_tasks
from coactive.reports.study.pretraining import human_pretraining
from coactive.seeding import derive_seed

MODEL_SEED_KEY = "linear-user"
"""A cell's user model is built with ``derive_seed(cell seed, MODEL_SEED_KEY)`` (one seeded user
per seed). The key is historical -- it was the linear user's -- and kept so that results stay
as they were."""


@dataclass(frozen=True, eq=False)
class StudyContext:
    """The data every cell of a study reads (shipped once to the Ray object store)."""

    config: StudyConfig
    """The study."""
    sets: Mapping[str, CandidateSet]
    """task id -> scaled CandidateSet (every learner and user sees the same features)."""
    train_ids: Mapping[str, tuple[str, ...]]
    """test task id -> base task ids a pre-trained learner is fitted on."""
    user: users.UserSpec
    """The study's simulated user."""
    learners: Mapping[str, learners.LearnerSpec]
    """The study's learners, by name."""
    gains: Mapping[tuple[str | None, str], np.ndarray] = field(default_factory=dict)
    """(persona, task id) -> (n,) Likert gains of the user's persona (labels table if it holds
    them, else computed from the persona's s*); only for users not seeded."""
    persona_names: tuple[str | None, ...] = (None,)
    """Personas whose gains are in ``gains`` (self and cross scores)."""
    featurizer: Any = None
    """phi of zero-G edits, scaled like ``sets`` (None: the users' default featurizer)."""
    scores: Mapping[tuple[str | None, str], np.ndarray] = field(default_factory=dict)
    """(persona, task id) -> (n,) the user's s* of the task's candidates (users not seeded)."""
    # -- people in the benchmark (reports.study.gains, reports.study.pretraining) -----------
    truth: HumanTruth | None = None
    """People's ratings as the ground truth (``gains_from`` human), else None."""
    pretraining: Mapping[str, tuple] | None = None
    """task id -> pre-training records from people's feedback (``pretrain_from`` human),
    else None (pre-trained learners play the study's user on the training tasks)."""
    persona_objects: Mapping[str, Any] = field(default_factory=dict)
    """persona name -> what the user's factory takes, for personas found in persona files."""
    people: Mapping[str, Any] = field(default_factory=dict)
    """What ``study.json`` and the report say about the people (gains, pre-training)."""
    test_ids: tuple[str, ...] = ()
    """The study's test tasks, in order (a context stream draws from them)."""

    def cell_tasks(self, cell: Cell) -> tuple[str, ...]:
        """The tasks a cell's rounds rank: its own, or every test task for a stream cell."""
        return self.test_ids if cell.task_id == STREAM else (cell.task_id,)

    def model(self, persona: str | None, seed: int) -> PreferenceModel:
        """The user's hidden preference model for a cell of seed ``seed``."""
        return make_model(self.user, persona, seed, self.truth, self.persona_objects)

    def preference(self, cell: Cell, task_ids: Sequence[str]) -> CachedPreference:
        """The cell's hidden preference model, serving the known s* of ``task_ids``'
        candidates."""
        model = self.model(cell.persona, cell.seed)
        if self.user.capabilities.seeded:
            s = {i: float(v) for t in task_ids
                 for i, v in zip(self.sets[t].trajectory_ids, model.score(self.sets[t]),
                                 strict=True)}
        else:
            s = {i: float(v) for t in task_ids
                 for i, v in zip(self.sets[t].trajectory_ids, self.scores[(cell.persona, t)],
                                 strict=True)}
        return CachedPreference(model, s)

    def task_gains(self, cell: Cell, pref: PreferenceModel, task_id: str) -> np.ndarray:
        """(n,) 1-5 gains of a task's candidates for the cell's user (nDCG and Oracle-SVM);
        with people's ratings as the ground truth, their consensus gains (already through the
        gain function: :class:`~coactive.reports.study.gains.HumanTruth`)."""
        if self.truth is not None:
            return self.truth.gains[task_id]
        if self.user.capabilities.seeded:
            return likert_gains(pref.score(self.sets[task_id]), self.sets[task_id], pref)
        return self.gains[(cell.persona, task_id)]

    def ratings_and_gains(self, cell: Cell, pref: PreferenceModel,
                          task_id: str) -> tuple[np.ndarray, np.ndarray]:
        """(n,) 1-5 ratings of a task's candidates for the cell's user (self and cross scores)
        and (n,) their nDCG gains through the study's ``ndcg_gain``. People's consensus is the
        mean of each rater's gain, so its gains come from
        :class:`~coactive.reports.study.gains.HumanTruth` as they are."""
        if self.truth is not None:
            ids = self.sets[task_id].trajectory_ids
            return (np.array([self.truth.ratings[i] for i in ids], dtype=np.float64),
                    np.asarray(self.truth.gains[task_id], dtype=np.float64))
        r = self.task_gains(cell, pref, task_id)
        return r, gain_values(r, self.config.ndcg_gain)


class CachedPreference(PreferenceModel):
    """A preference model whose s* of known candidates is looked up, not recomputed.

    The simulated user asks for s* of the ranked set every round; for the expert that is a
    geometric evaluation of every candidate, the same in every round and cell of a task. The
    study computes it once per (persona, task) and serves it from here; trajectories that are
    not candidates (zero-G edits) go to the wrapped model.
    """

    def __init__(self, model: PreferenceModel, scores: Mapping[str, float]):
        self.model = model
        self.scores = dict(scores)
        self.name = getattr(model, "name", "model")

    @property
    def capabilities(self) -> UserCapabilities:  # type: ignore[override]
        return self.model.capabilities

    def score(self, cs: CandidateSet) -> np.ndarray:
        try:
            return np.fromiter((self.scores[t] for t in cs.trajectory_ids), np.float64, cs.n)
        except KeyError:
            return np.asarray(self.model.score(cs), dtype=np.float64)

    def score_trajectories(self, task, trajectories, phi=None, **kw):
        return self.model.score_trajectories(task, trajectories, phi, **kw)

    def score_myopic(self, cs, gamma):
        return self.model.score_myopic(cs, gamma)

    def __getattr__(self, name: str) -> Any:  # persona, norm_w_, w_ ... of the wrapped model
        if name in ("model", "scores"):
            raise AttributeError(name)
        return getattr(self.model, name)

    @property
    def labeller_id(self) -> str:
        return self.model.labeller_id


def make_model(user: users.UserSpec, persona: str | None, seed: int,
               truth: HumanTruth | None = None,
               persona_objects: Mapping[str, Any] | None = None) -> PreferenceModel:
    """The user's model for ``persona`` and cell ``seed``: a persona found in a persona file
    as its object, and people's consensus ratings for a user answering with them."""
    found = (persona_objects or {}).get(persona, persona) if persona is not None else None
    answers_with_ratings = user.capabilities.ratings and truth is not None
    return user.make(persona=found, seed=derive_seed(seed, MODEL_SEED_KEY),
                     ratings=truth.ratings if answers_with_ratings else None,
                     ratings_source=truth.source if answers_with_ratings else None)


def likert_gains(scores: np.ndarray, cs: CandidateSet,
                 pref: PreferenceModel | None = None) -> np.ndarray:
    """Noiseless 1-5 gains of scores s* over a task's candidates (worst 1, best 5)."""
    lab = LikertLabeller(pref if pref is not None else LinearUser(seed=0), noise=0.0)
    return lab.rate(cs, np.asarray(scores, dtype=np.float64)).astype(np.float64)


def labels_gains(dataset: Dataset, sets: Mapping[str, CandidateSet],
                 labeller: str) -> dict[str, np.ndarray]:
    """task id -> (n,) the simulated ratings of ``labeller`` (a model's ``labeller_id``) from
    the dataset's ``labels`` table, where they cover the task's candidates (the newest label of
    each trajectory wins)."""
    labels = dataset.read_labels()
    if labels.num_rows == 0:
        return {}
    df = labels.to_pandas()
    df = df[(df["source"] == "simulated") & (df["labeller"] == labeller)]
    out: dict[str, np.ndarray] = {}
    df = df.sort_values("created_at", kind="stable")
    for task_id, g in df.groupby("task_id"):
        cs = sets.get(task_id)
        if cs is None:
            continue
        latest = g.drop_duplicates("trajectory_id", keep="last").set_index("trajectory_id")
        if not set(cs.trajectory_ids) <= set(latest.index):
            continue
        out[str(task_id)] = latest.loc[list(cs.trajectory_ids), "rating"].to_numpy(np.float64)
    return out


def scale(sets: Sequence[CandidateSet]) -> tuple[dict[str, CandidateSet], FeatureScaler]:
    """One :class:`FeatureScaler` fitted on every set, applied to each."""
    scaler = FeatureScaler().fit(list(sets))
    return {cs.task_id: scaler.transform(cs) for cs in sets}, scaler


@dataclass(frozen=True)
class ScaledFeaturizer:
    """phi of new (zero-G) trajectories through the study's scaler, so that feedback phi is in
    the same units as the candidates' (picklable, for Ray)."""

    scaler: FeatureScaler | Mapping[str, FeatureScaler]
    """The fitted :class:`coactive.learners.scaling.FeatureScaler`, or one per task id (with
    ``scaling = "others"``)."""

    def __call__(self, task: Any, trajectories: Sequence[Any]) -> np.ndarray:
        scaler = (self.scaler[task.task_id] if isinstance(self.scaler, Mapping)
                  else self.scaler)
        return scaler.transform_phi(default_featurizer(task, trajectories))


def scale_by_others(raw: Mapping[str, CandidateSet]) -> tuple[dict[str, CandidateSet],
                                                              dict[str, FeatureScaler]]:
    """Each task's set scaled by a scaler fitted on the other tasks' sets only (the task itself
    when it is alone)."""
    sets, scalers = {}, {}
    for t, cs in raw.items():
        others = [o for u, o in raw.items() if u != t] or [cs]
        scalers[t] = FeatureScaler().fit(others)
        sets[t] = scalers[t].transform(cs)
    return sets, scalers


def build_context(config: StudyConfig,
                  dataset_dir: str | Path) -> tuple[StudyContext, list[Cell]]:
    """Load the dataset, check the study against it, scale features and compute gains."""
    ds = Dataset(dataset_dir)
    user = users.spec(config.user)
    specs = {a: learners.spec(a) for a in config.algorithms}
    test, base = study_tasks(config, ds)
    needs_training = any(s.pretrained or s.capabilities.fit_on_ratings for s in specs.values())
    train_ids: dict[str, tuple[str, ...]] = {}
    for t in test:
        own = t.split("~")[0]
        mode = pretrain_mode(config.pretrain_on, t)
        ids = [b for b in base if mode == "base" or b != own]
        train_ids[t] = tuple(ids) if needs_training else ()
    people = _people_coverage(config, ds, user, specs, test, train_ids)
    if people is not None:
        test, train_ids = people[1], people[2]
    load = sorted(set(test) | {b for ids in train_ids.values() for b in ids})
    raw = {cs.task_id: cs for cs in ds.candidate_sets(load, with_trajectories=True)}
    small = {t: raw[t].n for t in test if raw[t].n < config.min_pool}
    if small:
        raise DatasetError(
            f"study {config.study!r} needs at least {config.min_pool} candidates per task "
            f"(a context stream draws {config.subsample or 'all'} a round from a large pool, so "
            f"that contexts rarely repeat); {dataset_dir} has "
            + ", ".join(f"{t}: {n}" for t, n in list(small.items())[:6])
            + f"; build a pool with `coactive generate --per-task {config.min_pool} --out DIR`")
    # One scaler for all learners and users, fitted on every loaded set (unsupervised), or one
    # per task fitted on the other tasks.
    if config.scaling == "others":
        sets, scaler = scale_by_others(raw)
    else:
        sets, scaler = scale(list(raw.values()))
    personas = tuple(p for p in cell_personas(config))
    search = [ds.path, *config.persona_files]
    persona_objects = {p: user.resolve_persona(p, search) for p in personas if p is not None}
    truth = None if people is None else people[0].truth(sets, load, config.ndcg_gain)
    pretraining, summary = None, {} if people is None else dict(people[0].summary)
    if parse_source(config.pretrain_from).human:
        pretraining, summary["pretraining"] = human_pretraining(config.pretrain_from, ds, sets,
                                                                train_ids)
    if summary:
        summary["answered_by"] = {"user": user.name, "label": user.label,
                                  "ratings": user.capabilities.ratings}
    gains: dict[tuple[str | None, str], np.ndarray] = {}
    scores: dict[tuple[str | None, str], np.ndarray] = {}
    if not user.capabilities.seeded:
        for p in personas:
            # not seeded: the same for every seed
            model = make_model(user, p, 0, truth, persona_objects)
            from_labels = labels_gains(ds, raw, model.labeller_id)
            for t in load:
                scores[(p, t)] = np.asarray(model.score(sets[t]), dtype=np.float64)
                g = from_labels.get(t)
                gains[(p, t)] = g if g is not None else likert_gains(scores[(p, t)], sets[t],
                                                                     model)
    ctx = StudyContext(config=config, sets=sets, train_ids=train_ids, user=user,
                       learners=specs, gains=gains,
                       persona_names=personas if user.capabilities.personas else (None,),
                       featurizer=ScaledFeaturizer(scaler), scores=scores, truth=truth,
                       pretraining=pretraining, persona_objects=persona_objects,
                       people=summary, test_ids=tuple(test))
    return ctx, build_grid(config, test)


def _people_coverage(config: StudyConfig, ds: Dataset, user: users.UserSpec,
                     specs: Mapping[str, learners.LearnerSpec], test: list[str],
                     train_ids: dict[str, tuple[str, ...]]):
    """With people's ratings as the ground truth: (their data, the test tasks and training
    tasks left once coverage is checked); else None."""
    if not parse_source(config.gains_from).human:
        return None
    people = PeopleData.load(ds, config.gains_from, config.consensus)
    # Training tasks need the ground truth where a learner fits on it, or where the ratings
    # user answers on them (pre-training played with the study's user).
    train_needs = any(s.capabilities.fit_on_ratings for s in specs.values()) or (
        user.capabilities.ratings and not parse_source(config.pretrain_from).human
        and any(s.pretrained for s in specs.values()))
    need = sorted(set(test) | {b for ids in train_ids.values() for b in ids})
    feats = ds.read_table("features", need, columns=["task_id", "trajectory_id"]).to_pydict()
    candidates: dict[str, list[str]] = {t: [] for t in need}
    for t, i in zip(feats["task_id"], feats["trajectory_id"], strict=True):
        candidates[t].append(i)
    kept, trains = people.check_coverage(test, train_ids, candidates, train_needs=train_needs,
                                         skip=config.skip_unrated)
    return people, kept, trains


__all__ = ["CachedPreference", "ScaledFeaturizer", "StudyContext", "build_context",
           "labels_gains", "likert_gains", "make_model", "scale"]
