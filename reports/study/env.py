"""The coactive interaction as an environment, in the Gymnasium style: the round loop of every
study cell, and the API for researchers who run their own loop (``coactive.env.make``).

Each round the environment offers a *context* -- a task and the candidate trajectories the
robot may choose from -- and takes the learner's ranking of them. The simulated user looks at
the top trajectory and answers (re-rank, zero-G edit, alpha-informative pick, or nothing);
:meth:`CoactiveEnv.step` returns the next round's context, minus the regret as reward,
``terminated`` (the user is satisfied, in until-satisfied mode), ``truncated`` (the round
limit) and an ``info`` dict with the :class:`~coactive.labeling.feedback.FeedbackEvent` and
the round's regret, nDCG@1 and nDCG@3 (on the user's 1-5 gains of the context's candidates),
achieved alpha and slack xi. The learner updates on the feedback itself; the environment never
sees the learner, and the learner never sees the user's scores::

    env = coactive.env.make("data/checkout", tasks=["m01-cereal"], user="expert",
                            feedback="rerank", noise=0.1, rounds=20, seed=s)
    learner = coactive.learners.make_learner("tpp")
    ctx, info = env.reset(seed=s)
    while True:
        ranking = learner.rank(ctx.candidates)
        nxt, reward, terminated, truncated, info = env.step(ranking)
        ev = info["feedback"]
        if ev.has_feedback:
            learner.update(ctx.candidates, ev.shown_index, ev.feedback_phi)
        if terminated or truncated:
            break
        ctx = nxt

With one task every round's context is that task (with ``subsample`` k > 0, k of its
candidates drawn afresh each round); with several, each round draws its task (seeded) from
them. ``coactive study`` plays every cell through this class, so a notebook loop and a study
give identical rows for the same seeds (the ``seed`` column is the seed to pass).

Seeds: with seed S (a cell's seed) and one task t, the user's randomness derives from S, t,
alpha, noise, persona and feedback but not from the learner, so learners are compared on the
same random user (common random numbers); the candidate subsamples from S and t.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from coactive.datasets.candidates import CandidateSet
from coactive.errors import ConfigError
from coactive.labeling.bound import measured_R
from coactive.labeling.feedback import FeedbackEvent, NoiseModel, SimulatedUser
from coactive.learners.metrics import ndcg_at_k
from coactive.reports.study.context import StudyContext, build_context
from coactive.reports.study.grid import Cell
from coactive.seeding import derive_seed, np_random
from coactive.simulation.tasks import Task


@dataclass(frozen=True, eq=False)
class Context:
    """One round's context: what the learner ranks."""

    round: int
    """The round, from 1."""
    candidates: CandidateSet
    """The candidate trajectories of this round (the whole task's, or a subsample)."""
    indices: np.ndarray
    """(n,) their indices in the task's full candidate set."""

    @property
    def task(self) -> Task:
        return self.candidates.task

    @property
    def task_id(self) -> str:
        return self.candidates.task_id


def answer(users: Mapping[str, SimulatedUser], kinds: Sequence[str], cs: CandidateSet,
           ranking: np.ndarray, rng: np.random.Generator) -> FeedbackEvent:
    """The user's answer to ``ranking`` of ``cs``; with ``rerank+zerog`` a re-ranking user who
    finds nothing better in the list turns to a zero-G edit."""
    ev = users[kinds[0]].feedback(cs, ranking, rng)
    if len(kinds) > 1 and ev.kind == "none" and not (ev.skipped or ev.satisfied):
        ev = users[kinds[1]].feedback(cs, ranking, rng)
    return ev


def subset(cs: CandidateSet, idx: np.ndarray) -> CandidateSet:
    """The candidates ``idx`` of ``cs``, in that order."""
    trajs = None if cs.trajectories is None else tuple(cs.trajectories[i] for i in idx)
    return CandidateSet(task=cs.task, trajectory_ids=tuple(cs.trajectory_ids[i] for i in idx),
                        phi=cs.phi[idx], trajectories=trajs)


class CoactiveEnv:
    """Rounds of coactive feedback from one simulated user over a study's candidate sets.

    Built from a :class:`~coactive.reports.study.context.StudyContext` (the scaled candidate
    sets, the user and its precomputed scores) and one cell's setting; :func:`make` builds
    one from a dataset directory.
    """

    def __init__(self, context: StudyContext, *, task_ids: Sequence[str],
                 persona: str | None = None, alpha: float = 1.0, noise: float = 0.0,
                 feedback: str | None = None, rounds: int | None = None,
                 until_satisfied: bool | None = None, subsample: int | None = None,
                 train_ids: Sequence[str] = ()):
        cfg = context.config
        self.context = context
        self.task_ids = tuple(task_ids)
        if not self.task_ids:
            raise ConfigError("an environment needs at least one task")
        missing = [t for t in self.task_ids if t not in context.sets]
        if missing:
            raise ConfigError(f"tasks {missing} are not in the study's candidate sets")
        self.persona = persona
        self.alpha = float(alpha)
        self.noise = float(noise)
        self.feedback = cfg.feedback if feedback is None else feedback
        self.rounds = cfg.rounds if rounds is None else int(rounds)
        self.until_satisfied = cfg.until_satisfied if until_satisfied is None else until_satisfied
        self.subsample = cfg.subsample if subsample is None else int(subsample)
        self.train_ids = tuple(train_ids)
        self.kinds: tuple[str, ...] = (("rerank", "zerog") if self.feedback == "rerank+zerog"
                                       else (self.feedback,))
        self._seed: int | None = None

    # -- set-up ---------------------------------------------------------------------------

    @classmethod
    def for_cell(cls, context: StudyContext, cell: Cell) -> CoactiveEnv:
        """The environment a study cell plays (its task, with pre-training on its training
        tasks available through :meth:`answer_training`)."""
        return cls(context, task_ids=context.cell_tasks(cell), persona=cell.persona,
                   alpha=cell.alpha, noise=cell.noise, feedback=cell.feedback,
                   train_ids=context.train_ids.get(cell.task_id, ()))

    def _key(self) -> str:
        return self.task_ids[0] if len(self.task_ids) == 1 else "+".join(self.task_ids)

    def reset(self, *, seed: int) -> tuple[Context, dict[str, Any]]:
        """Start over with ``seed`` (a study cell's seed); returns the first round's context
        and an info dict."""
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
        self._seed = int(seed)
        ctx = self.context
        cfg = ctx.config
        key = self._key()
        self.user_seed = derive_seed(seed, "user", key, self.alpha, self.noise, self.persona,
                                     self.feedback)
        cell = Cell(algorithm="", user=ctx.user.name, persona=self.persona, alpha=self.alpha,
                    noise=self.noise, feedback=self.feedback, task_id=key, seed=int(seed))
        self.preference = ctx.preference(cell, [*self.task_ids, *self.train_ids])
        noise_model = NoiseModel(**{"sigma": self.noise, "mistake": cfg.mistake,
                                    **ctx.user.capabilities.noise})
        self.users = {
            k: SimulatedUser(self.preference, feedback=k, alpha=self.alpha, noise=noise_model,
                             slack=cfg.slack, satisfied_tol=cfg.satisfied_tol,
                             seed=derive_seed(self.user_seed, k), featurizer=ctx.featurizer,
                             depth=cfg.rerank_depth or None)
            for k in self.kinds}
        self._rng, _ = np_random(self.user_seed)
        self._ctx_rng, _ = np_random(derive_seed(seed, "context", key))
        self._task_rng, _ = np_random(derive_seed(seed, "tasks", key))
        self._scores: dict[str, np.ndarray] = {}
        self._ratings: dict[str, np.ndarray] = {}
        self._gains: dict[str, np.ndarray] = {}
        self._pools: dict[str, np.ndarray] = {}
        for t in self.task_ids:
            self._scores[t] = np.asarray(self.preference.score(ctx.sets[t]), dtype=np.float64)
            self._ratings[t], self._gains[t] = ctx.ratings_and_gains(cell, self.preference, t)
            # the candidates the task offers: all, or the better half by this user's s*
            s = self._scores[t]
            self._pools[t] = (np.arange(s.size) if cfg.pool == "all"
                              else np.flatnonzero(s >= np.median(s)))
        # R of the bound, on each context's features translated to their mean (labeling.bound)
        self._centers = {t: ctx.sets[t].phi.mean(axis=0) for t in self.task_ids}
        self.R_ = max(measured_R(ctx.sets[t].phi, self._centers[t]) for t in self.task_ids)
        self.t_ = 0
        self.counts_: dict[str, int] = {"rerank": 0, "zerog": 0, "alpha": 0, "none": 0}
        self.xis_: list[float] = []
        self.regrets_: list[float] = []
        self.satisfied_round_: int | None = None
        self._done = False
        self._context = self._draw()
        return self._context, {"round": 1, "task_id": self._context.task_id}

    def _draw(self) -> Context:
        t = self.t_ + 1
        task = (self.task_ids[0] if len(self.task_ids) == 1
                else self.task_ids[int(self._task_rng.integers(len(self.task_ids)))])
        full = self.context.sets[task]
        pool = self._pools[task]
        if self.subsample and self.subsample < pool.size:
            idx = np.sort(pool[self._ctx_rng.choice(pool.size, size=self.subsample,
                                                    replace=False)])
        elif pool.size < full.n:
            idx = pool
        else:
            return Context(t, full, np.arange(full.n))
        return Context(t, subset(full, idx), idx)

    # -- the interaction --------------------------------------------------------------------

    @property
    def norm_w(self) -> float | None:
        """||w*|| of a realisable user (None otherwise)."""
        if not self.context.user.capabilities.realisable:
            return None
        return float(self.preference.norm_w_)

    def true_scores(self, task_id: str) -> np.ndarray:
        """(n,) the user's s* of a task's full candidate set (for evaluation, never for the
        learner)."""
        return self._scores[task_id].copy()

    def ratings(self, task_id: str) -> np.ndarray:
        """(n,) the user's 1-5 ratings of a task's full candidate set."""
        return self._ratings[task_id]

    def gains(self, task_id: str) -> np.ndarray:
        """(n,) the nDCG gains of a task's full candidate set (ratings through the study's
        ``ndcg_gain``)."""
        return self._gains[task_id]

    def answer_training(self, cs: CandidateSet, ranking: np.ndarray) -> FeedbackEvent:
        """The user's answer on a training task, before round 1 (pre-trained learners are
        played through the same interaction on the other tasks first); its randomness is a
        stream of its own, so it does not shift the rounds'."""
        if self._seed is None:
            raise ConfigError("call reset(seed=...) first")
        if not hasattr(self, "_pre_rng"):
            self._pre_rng, _ = np_random(derive_seed(self.user_seed, "pretrain"))
        return answer(self.users, self.kinds, cs, np.asarray(ranking, dtype=np.int64),
                      self._pre_rng)

    def step(self, ranking: np.ndarray) -> tuple[Context | None, float, bool, bool,
                                                 dict[str, Any]]:
        """Show the top of ``ranking`` (indices into this round's candidates, best first) and
        let the user answer; returns (next context, -regret, terminated, truncated, info).
        The next context is None once the episode has ended."""
        if self._seed is None:
            raise ConfigError("call reset(seed=...) first")
        if self._done:
            raise ConfigError("the episode has ended: call reset(seed=...) to start another")
        c = self._context
        ranking = np.asarray(ranking, dtype=np.int64)
        s = self._scores[c.task_id][c.indices]
        gains = self._gains[c.task_id][c.indices]
        top = int(ranking[0])
        regret = float(s.max() - s[top])
        self.regrets_.append(regret)
        ev = answer(self.users, self.kinds, c.candidates, ranking, self._rng)
        used = str(ev.kind)
        self.counts_[used] = self.counts_.get(used, 0) + 1
        if ev.has_feedback:
            fb = np.asarray(ev.feedback_phi) - self._centers[c.task_id]
            self.R_ = max(self.R_, float(np.linalg.norm(fb)))
        xi = None if ev.xi is None else float(ev.xi)
        self.xis_.append(0.0 if xi is None else xi)
        self.t_ = c.round
        terminated = False
        if ev.satisfied and self.satisfied_round_ is None:
            self.satisfied_round_ = c.round
            terminated = bool(self.until_satisfied)
        truncated = not terminated and c.round >= self.rounds
        info = {
            "round": c.round, "task_id": c.task_id, "feedback": ev, "regret": regret,
            "ndcg1": float(ndcg_at_k(ranking, gains, 1)),
            "ndcg3": float(ndcg_at_k(ranking, gains, 3)),
            "alpha_achieved": None if ev.alpha_achieved is None else float(ev.alpha_achieved),
            "xi": xi, "top_index": top, "top_id": c.candidates.trajectory_ids[top],
        }
        self._done = terminated or truncated
        nxt = None if self._done else self._draw()
        if nxt is not None:
            self._context = nxt
        return nxt, -regret, terminated, truncated, info


def make(
    dataset: str | Path,
    *,
    tasks: Sequence[str] | str,
    user: str = "expert",
    persona: str | None = None,
    alpha: float = 1.0,
    noise: float = 0.0,
    feedback: str = "rerank",
    rounds: int = 20,
    seed: int = 0,
    until_satisfied: bool = False,
    subsample: int = 0,
    **study: Any,
) -> CoactiveEnv:
    """An environment over a dataset's candidate sets (``tasks``: one task id, or several for
    a changing context), with simulated user ``user`` (and ``persona``), ``feedback``
    (``rerank``, ``zerog``, ``alpha``, ``rerank+zerog``), requested ``alpha``, perception
    ``noise``, at most ``rounds`` rounds; ``study`` takes other
    :class:`~coactive.reports.study.config.StudyConfig` fields (``slack``, ``satisfied_tol``,
    ``rerank_depth``). Features are scaled over the loaded tasks as a study on those tasks
    scales them. The environment is reset with ``seed``; pass ``reset(seed=...)`` again for
    another episode."""
    from coactive.reports.study.config import StudyConfig

    task_ids = (tasks,) if isinstance(tasks, str) else tuple(tasks)
    kw: dict[str, Any] = dict(
        algorithms=("tpp",), user=user, feedback=feedback, alphas=(alpha,), noises=(noise,),
        rounds=rounds, tasks=task_ids, until_satisfied=until_satisfied, subsample=subsample,
        **study)
    if persona is not None:
        kw["personas"] = (persona,)
    context, _ = build_context(StudyConfig(**kw), dataset)
    default = persona if persona is not None else (
        "default" if context.user.capabilities.personas else None)
    env = CoactiveEnv(context, task_ids=task_ids, persona=default, alpha=alpha, noise=noise)
    env.reset(seed=seed)
    return env


__all__ = ["CoactiveEnv", "Context", "answer", "make", "subset"]
