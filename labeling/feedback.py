"""Simulated coactive feedback: what a user does when shown a ranked list of trajectories.

Three kinds, as the paper's users gave them (section 3) plus the analysis's idealisation:

- ``rerank``: scan down the list and pick the first trajectory perceived better than the top;
- ``zerog``: move the item at one waypoint of the top trajectory, or the arm around it while the
  item keeps its poses (raise the elbow, relax the arm, unwind the wrist), to raise s*, giving a
  new, collision-free, featurised trajectory (falls back to re-rank when no edit helps);
- ``alpha``: pick ybar among the candidates with s*(ybar) >= s*(y) + alpha (s*(y*) - s*(y)) - xi,
  for a requested alpha and slack xi drawn from an exponential distribution.

Noise knobs (:class:`NoiseModel`), after B-Pref's simulated teachers. They all act on scores
**normalised by the task's spread** (worst candidate 0, best 1,
:func:`coactive.labeling.base.normalised`), so "sigma 0.1" means a tenth of the worst-to-best
distance for every task and user (a temperature on an unscaled utility would make a user with large
scores nearly deterministic):

- ``sigma``: Gaussian perception noise added to each candidate's normalised score;
- ``beta``: rationality; a judgement "i is better than j" is drawn with probability
  sigmoid(beta (u_i - u_j)) (the two-way softmax of Bradley-Terry); ``inf`` is a rational user;
- ``mistake``: probability that a judgement is flipped;
- ``skip``: probability that the user gives no feedback at all this round;
- ``equal``: perceived differences below this count as "not better";
- ``gamma``: myopia, each time step's contribution discounted by gamma^(N-1-t), so later
  waypoints weigh more (only for preference models with per-step scores: the expert; a linear
  user has none and refuses gamma < 1 rather than ignore it silently).

Every event records what happened in the user's true scores: s*(y), s*(ybar), s*(y*), the
achieved alpha and the slack xi, so that the regret bound is evaluated on what happened. A round
without feedback (skipped, satisfied, nothing perceived better) counts as ybar = y.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from coactive.errors import CoactiveError, ConfigError
from coactive.labeling.base import FeedbackSource, PreferenceModel, normalised, spread
from coactive.seeding import derive_seed, np_random
from coactive.simulation.feature_layout import PHI_DIM
from coactive.simulation.trajectory import Trajectory

if TYPE_CHECKING:  # pragma: no cover
    from coactive.datasets.candidates import CandidateSet
    from coactive.simulation.tasks import Task

KINDS: tuple[str, ...] = ("rerank", "zerog", "alpha", "none")
"""Feedback kinds an event can carry (``none``: the user gave no feedback)."""
MODES: tuple[str, ...] = ("rerank", "zerog", "alpha")
"""Feedback a simulated user can be asked to give."""

_TINY = 1e-12


def achieved_alpha(s_shown: float, s_feedback: float, s_best: float) -> float:
    """(s*(ybar) - s*(y)) / (s*(y*) - s*(y)); 1.0 when y is already optimal."""
    gap = s_best - s_shown
    if gap <= _TINY * max(1.0, abs(s_best)):
        return 1.0
    return (s_feedback - s_shown) / gap


def slack(s_shown: float, s_feedback: float, s_best: float, alpha: float) -> float:
    """xi = max(0, s*(y) + alpha (s*(y*) - s*(y)) - s*(ybar))."""
    return max(0.0, s_shown + alpha * (s_best - s_shown) - s_feedback)


@dataclass(frozen=True, eq=False)
class FeedbackEvent:
    """One round's feedback on a ranked list, with the user's true scores recorded."""

    task_id: str
    """The task (context x)."""
    kind: str
    """What was given: ``rerank``, ``zerog``, ``alpha`` or ``none``."""
    shown_index: int
    """Index in the candidate set of the top-ranked trajectory y."""
    shown_id: str
    """Its trajectory id."""
    feedback_id: str | None
    """Id of ybar; None when no feedback was given (skipped, satisfied, nothing better)."""
    feedback_phi: np.ndarray | None
    """(219,) phi(x, ybar), or None without feedback."""
    s_shown: float
    """s*(x, y)."""
    s_feedback: float
    """s*(x, ybar); equal to ``s_shown`` when no feedback was given (ybar = y)."""
    s_best: float
    """s*(x, y*), y* the best of the task's candidates."""
    alpha_requested: float
    """The alpha the user was asked to achieve (1.0 for plain re-rank and zero-G users)."""
    alpha_achieved: float
    """(s_feedback - s_shown) / (s_best - s_shown); 1.0 when y is optimal."""
    xi: float
    """max(0, s_shown + alpha_requested (s_best - s_shown) - s_feedback)."""
    skipped: bool = False
    """The user skipped this round (skip probability)."""
    satisfied: bool = False
    """The top trajectory was within the satisfaction tolerance of the best."""
    feedback_index: int | None = None
    """Index of ybar in the candidate set; None for a zero-G trajectory or no feedback."""
    feedback_trajectory: Trajectory | None = None
    """The new trajectory of a zero-G edit, else None."""
    requested: str = "rerank"
    """The feedback mode the user was asked for; differs from ``kind`` after a fallback."""
    spread: float = 1.0
    """max - min of s* over the task's candidates: the unit of the noise knobs."""
    note: str = ""
    """Why no feedback or a fallback happened, for the record."""
    meta: dict = field(default_factory=dict)
    """Extra facts (the drawn slack, the edit made)."""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(f"feedback kind must be one of {KINDS}, got {self.kind!r}")
        if self.requested not in MODES:
            raise ConfigError(f"requested mode must be one of {MODES}, got {self.requested!r}")
        if (self.kind == "none") != (self.feedback_id is None):
            raise ConfigError(
                f"kind {self.kind!r} with feedback_id {self.feedback_id!r}: an id is given "
                "exactly when feedback is"
            )
        if self.feedback_phi is not None:
            phi = np.asarray(self.feedback_phi, dtype=np.float64)
            if phi.shape != (PHI_DIM,):
                raise ConfigError(f"feedback_phi must be ({PHI_DIM},), got {phi.shape}")
            object.__setattr__(self, "feedback_phi", phi)
        elif self.kind != "none":
            raise ConfigError(f"a {self.kind} event needs feedback_phi")
        if (self.kind == "zerog") != (self.feedback_trajectory is not None):
            raise ConfigError("feedback_trajectory is given exactly for zero-G feedback")
        if self.kind in ("rerank", "alpha") and self.feedback_index is None:
            raise ConfigError(f"a {self.kind} event needs feedback_index")
        if not 0.0 < self.alpha_requested <= 1.0:
            raise ConfigError(f"alpha_requested must be in (0, 1], got {self.alpha_requested}")
        for f in ("s_shown", "s_feedback", "s_best", "alpha_achieved", "xi", "spread"):
            if not math.isfinite(getattr(self, f)):
                raise ConfigError(f"{f} must be finite, got {getattr(self, f)}")
        if self.xi < 0:
            raise ConfigError(f"xi must be >= 0, got {self.xi}")

    @property
    def has_feedback(self) -> bool:
        return self.kind != "none"

    @property
    def regret(self) -> float:
        """s*(y*) - s*(y) of the shown trajectory."""
        return self.s_best - self.s_shown


@dataclass(frozen=True)
class NoiseModel:
    """B-Pref-style noise knobs, all relative to the spread of s* over the task's candidates."""

    sigma: float = 0.0
    """Sd of Gaussian perception noise on normalised scores (0.1: a tenth of worst-to-best)."""
    beta: float = math.inf
    """Rationality of each judgement, P(i better) = sigmoid(beta (u_i - u_j)); inf: rational."""
    mistake: float = 0.0
    """Probability a judgement is flipped."""
    skip: float = 0.0
    """Probability of giving no feedback this round."""
    equal: float = 0.0
    """Perceived normalised differences up to this count as "not better"."""
    gamma: float = 1.0
    """Myopia discount per time step back from the end (1: none)."""

    def __post_init__(self) -> None:
        if not (self.sigma >= 0 and math.isfinite(self.sigma)):
            raise ConfigError(f"sigma must be finite and >= 0, got {self.sigma}")
        if not self.beta > 0:
            raise ConfigError(f"beta must be > 0 (inf for a rational user), got {self.beta}")
        for f in ("mistake", "skip"):
            if not 0.0 <= getattr(self, f) <= 1.0:
                raise ConfigError(f"{f} must be a probability in [0, 1], got {getattr(self, f)}")
        if not self.equal >= 0:
            raise ConfigError(f"equal must be >= 0, got {self.equal}")
        if not 0.0 < self.gamma <= 1.0:
            raise ConfigError(f"gamma must be in (0, 1], got {self.gamma}")

    @property
    def is_noiseless(self) -> bool:
        return (
            self.sigma == 0
            and math.isinf(self.beta)
            and self.mistake == 0
            and self.skip == 0
            and self.equal == 0
            and self.gamma == 1.0
        )


Featurizer = Callable[["Task", Sequence[Trajectory]], np.ndarray]
"""(task, trajectories) -> (m, 219) phi."""


def default_featurizer(task: Task, trajectories: Sequence[Trajectory]) -> np.ndarray:
    from coactive.simulation.features import featurize

    return featurize(task, list(trajectories)).phi


class SimulatedUser(FeedbackSource):
    """A simulated user: a hidden preference model plus a way of giving feedback and noise.

    Parameters
    ----------
    preference: the hidden s* (an :class:`~coactive.labeling.preferences.ExpertUser` or
        ``LinearUser``).
    feedback: ``rerank``, ``zerog`` or ``alpha``.
    alpha: the requested alpha in (0, 1] (recorded for every mode; the target for ``alpha``).
    noise: the noise knobs.
    slack: mean of the exponential slack xi, in units of the task's spread (``alpha`` mode).
    satisfied_tol: the user is satisfied, and gives no feedback, when
        s*(y*) - s*(y) <= satisfied_tol x spread; None: never satisfied (always tries).
    seed: seeds the generator used when ``feedback`` is called without one.
    editor: proposes zero-G edits of a trajectory (default :class:`ZeroGEditor`,
        needs the Baxter model and planner).
    featurizer: phi of new trajectories (default :func:`coactive.simulation.features.featurize`).
    depth: how many trajectories below the top a re-ranking user watches before giving up
        (None: the whole list). People watch a few videos, not eighty; with a depth, a
        ``rerank+zerog`` study falls back to zero-G when none of them is better.
    """

    def __init__(
        self,
        preference: PreferenceModel,
        feedback: str = "rerank",
        *,
        alpha: float = 1.0,
        noise: NoiseModel | None = None,
        slack: float = 0.0,
        satisfied_tol: float | None = 0.0,
        seed: int | None = 0,
        editor: ZeroGEditorLike | None = None,
        featurizer: Featurizer | None = None,
        depth: int | None = None,
    ) -> None:
        if depth is not None and (isinstance(depth, bool) or not isinstance(depth, int)
                                  or depth < 1):
            raise ConfigError(f"depth must be a positive integer or None, got {depth!r}")
        self.depth = depth
        if not isinstance(preference, PreferenceModel):
            raise ConfigError(
                f"preference must be a PreferenceModel, got {type(preference).__name__}"
            )
        if feedback not in MODES:
            raise ConfigError(f"feedback must be one of {MODES}, got {feedback!r}")
        if not 0.0 < alpha <= 1.0:
            raise ConfigError(f"alpha must be in (0, 1], got {alpha}")
        if not (slack >= 0 and math.isfinite(slack)):
            raise ConfigError(f"slack must be finite and >= 0, got {slack}")
        if satisfied_tol is not None and not satisfied_tol >= 0:
            raise ConfigError(f"satisfied_tol must be >= 0 or None, got {satisfied_tol}")
        self.preference = preference
        self.mode = feedback
        self.alpha = float(alpha)
        self.noise = noise if noise is not None else NoiseModel()
        if self.noise.gamma != 1.0 and not preference.supports_myopia:
            raise ConfigError(
                f"myopia (gamma={self.noise.gamma}) needs per-step scores; "
                f"{type(preference).__name__} has none"
            )
        self.slack = float(slack)
        self.satisfied_tol = satisfied_tol
        self.seed = seed
        self._rng, self.seed_ = np_random(seed)
        self.editor = editor
        self.featurizer = featurizer

    def __repr__(self) -> str:
        return (
            f"SimulatedUser({self.preference!r}, feedback={self.mode!r}, alpha={self.alpha}, "
            f"noise={self.noise!r}, slack={self.slack}, seed={self.seed_})"
        )

    # ------------------------------------------------------------------ judgements
    def _judge(self, d: float, rng: np.random.Generator, *, strict: bool) -> bool:
        """Is a perceived normalised advantage ``d`` judged positive? One draw per judgement
        (always taken, so the random stream does not depend on the outcome)."""
        nz = self.noise
        r_choice, r_mistake = rng.random(2)
        if nz.equal > 0 and abs(d) <= nz.equal:
            ok = False
        elif math.isinf(nz.beta):
            ok = d > 0 if strict else d >= 0
        else:
            ok = r_choice < 1.0 / (1.0 + math.exp(-min(max(nz.beta * d, -700.0), 700.0)))
        if r_mistake < nz.mistake:
            ok = not ok
        return ok

    def perceived(
        self, cs: CandidateSet, scores: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        """(n,) the normalised scores the user perceives: myopic, plus Gaussian noise."""
        base = (
            scores
            if self.noise.gamma == 1.0
            else self.preference.score_myopic(cs, self.noise.gamma)
        )
        u = normalised(base)
        if self.noise.sigma > 0:
            u = u + self.noise.sigma * rng.standard_normal(u.shape[0])
        return u

    # ------------------------------------------------------------------ the round
    def feedback(
        self, cs: CandidateSet, ranking: np.ndarray, rng: np.random.Generator | None = None
    ) -> FeedbackEvent:
        rng = self._rng if rng is None else rng
        ranking = _check_ranking(ranking, cs.n)
        s = np.asarray(self.preference.score(cs), dtype=np.float64)
        if s.shape != (cs.n,):
            raise CoactiveError(
                f"preference returned scores of shape {s.shape}, expected ({cs.n},)"
            )
        top = int(ranking[0])
        sp = spread(s)
        s_best = float(s.max())

        def event(
            kind: str,
            idx: int | None,
            *,
            s_fb: float | None = None,
            phi=None,
            traj=None,
            fid: str | None = None,
            note: str = "",
            skipped=False,
            satisfied=False,
            meta=None,
        ):
            if kind in ("rerank", "alpha"):
                s_fb, phi, fid = float(s[idx]), cs.phi[idx], cs.trajectory_ids[idx]
            elif kind == "none":
                s_fb = float(s[top])
            return FeedbackEvent(
                task_id=cs.task_id,
                kind=kind,
                shown_index=top,
                shown_id=cs.trajectory_ids[top],
                feedback_id=fid,
                feedback_phi=phi,
                s_shown=float(s[top]),
                s_feedback=float(s_fb),
                s_best=s_best,
                alpha_requested=self.alpha,
                alpha_achieved=achieved_alpha(float(s[top]), float(s_fb), s_best),
                xi=slack(float(s[top]), float(s_fb), s_best, self.alpha),
                skipped=skipped,
                satisfied=satisfied,
                feedback_index=idx,
                feedback_trajectory=traj,
                requested=self.mode,
                spread=sp,
                note=note,
                meta=dict(meta or {}),
            )

        satisfied = self.satisfied_tol is not None and (s_best - s[top]) <= self.satisfied_tol * sp
        if rng.random() < self.noise.skip:
            return event("none", None, note="skipped", skipped=True, satisfied=bool(satisfied))
        if satisfied:
            return event("none", None, note="satisfied", satisfied=True)
        u = self.perceived(cs, s, rng)

        if self.mode == "alpha":
            xi_u = float(rng.exponential(self.slack)) if self.slack > 0 else 0.0
            target = u[top] + self.alpha * (u.max() - u[top]) - xi_u
            meta = {"slack_drawn": xi_u * sp}
            # the least improvement that meets the target: feedback is informative by alpha,
            # not by more, so the alpha sweep means something
            order = [
                int(i) for i in np.argsort(u, kind="stable") if int(i) != top and u[i] > u[top]
            ]
            for i in order:
                if self._judge(float(u[i] - target), rng, strict=False):
                    return event("alpha", i, meta=meta)
            return event("none", None, note="nothing perceived to meet the alpha target", meta=meta)

        if self.mode == "zerog":
            ev = self._zerog(cs, s, top, rng, event)
            if ev is not None:
                return ev
            note = "zero-G found no improving edit; re-ranked instead"
        else:
            note = ""
        last = cs.n if self.depth is None else min(cs.n, self.depth + 1)
        for pos in range(1, last):
            i = int(ranking[pos])
            if self._judge(float(u[i] - u[top]), rng, strict=True):
                return event("rerank", i, note=note, meta={"position": pos})
        seen = "" if last == cs.n else f" in the {last - 1} watched"
        return event("none", None,
                     note=(note + "; " if note else "") + f"nothing perceived better{seen}")

    def _zerog(self, cs: CandidateSet, s: np.ndarray, top: int, rng: np.random.Generator, event):
        if cs.trajectories is None:
            raise ConfigError(f"task {cs.task_id}: zero-G feedback needs the trajectories loaded")
        editor = self.editor
        if editor is None:
            editor = self.editor = ZeroGEditor()
        y = cs.trajectories[top]
        edits = list(editor.propose(cs.task, y, rng))
        if not edits:
            return None
        featurizer = self.featurizer or default_featurizer
        phi = np.asarray(featurizer(cs.task, edits), dtype=np.float64)
        if phi.shape != (len(edits), PHI_DIM):
            raise CoactiveError(f"featurizer gave {phi.shape}, expected ({len(edits)}, {PHI_DIM})")
        s_new = np.asarray(
            self.preference.score_trajectories(cs.task, edits, phi), dtype=np.float64
        )
        sp = spread(s)
        # the user keeps the edit they perceive best, if it beats y by more than "equal"
        u_new = (s_new - s[top]) / sp
        if self.noise.sigma > 0:
            u_new = u_new + self.noise.sigma * rng.standard_normal(u_new.shape[0])
        j = int(np.argmax(u_new))
        if not self._judge(float(u_new[j]), rng, strict=True):
            return None
        return event(
            "zerog",
            None,
            s_fb=float(s_new[j]),
            phi=phi[j],
            traj=edits[j],
            fid=edits[j].trajectory_id,
            meta={"edit": edits[j].meta.get("edit", ""), "n_edits": len(edits)},
        )


class ZeroGEditorLike:
    """What :class:`SimulatedUser` needs of a zero-G editor (duck-typed)."""

    def propose(self, task: Task, y: Trajectory, rng: np.random.Generator) -> Sequence[Trajectory]:
        """Collision-free edited versions of ``y`` (may be empty)."""
        raise NotImplementedError


class ZeroGEditor(ZeroGEditorLike):
    """Zero-G edits as a person would make them with Baxter's arm in gravity compensation.

    **Item edits** (:data:`ITEM_EDITS`): grab the arm at one waypoint of the top trajectory,
    move the item (upright it, raise it, lower it towards the counter, or pull it away from the
    person or the nearest object), and let the robot re-plan the neighbourhood of that
    waypoint: a new item pose at waypoint m, inverse kinematics seeded with the old joint
    configuration (so the arm moves little), OMPL paths from waypoint m - k to the new
    configuration and on to waypoint m + k, resampled by arc length onto the same time stamps,
    a dense collision check, and forward kinematics for the item poses.

    **Arm edits** (:data:`ARM_EDITS`): push the arm itself while the item stays where it is,
    as the paper's users did on the robot. Baxter's arm has 7 joints for the item's 6-D pose,
    so the elbow can swing about the shoulder-wrist line (the null space) without moving the
    item: ``elbow-up`` swings it to the highest elbow the null space offers at waypoint m,
    ``relax-arm`` pulls the arm towards its natural reach (away from joint limits),
    ``unwind-wrist`` pulls the wrist's roll joints towards the straight joint-space line
    across the neighbourhood (less winding). The neighbourhood (waypoints m - h .. m + h) is
    re-planned in the null space: every waypoint keeps its item pose (damped least squares
    seeded with its old configuration, walking towards the edit's posture by a weight that
    rises smoothly from 0 at the ends of the neighbourhood to 1 at m), so the item's motion is
    unchanged and the arm eases into and out of the new posture. An arm edit is dropped when
    a waypoint's pose cannot be held, a step between waypoints exceeds ``max_joint_step``
    (the arm would jump to another branch), or the dense collision check fails.

    Edits that cannot be reached or planned are dropped. Needs the Baxter model and OMPL
    (``sim``).
    """

    ITEM_EDITS: tuple[str, ...] = ("upright", "raise", "lower", "away")
    """Edits that move the item (and re-plan the arm around the new pose)."""
    ARM_EDITS: tuple[str, ...] = ("elbow-up", "relax-arm", "unwind-wrist")
    """Edits that move the arm in the null space of the item's poses."""
    EDITS: tuple[str, ...] = ITEM_EDITS + ARM_EDITS

    def __init__(
        self,
        fractions: Sequence[float] = (0.35, 0.5, 0.65),
        *,
        raise_by: float = 0.10,
        lower_by: float = 0.08,
        away_by: float = 0.15,
        time_limit: float = 0.3,
        arm_edits: Sequence[str] = ARM_EDITS,
        arm_span: float = 0.3,
        max_joint_step: float = 0.4,
    ) -> None:
        if not fractions or any(not 0.0 < f < 1.0 for f in fractions):
            raise ConfigError(f"fractions must lie in (0, 1), got {tuple(fractions)}")
        self.fractions = tuple(float(f) for f in fractions)
        self.raise_by, self.lower_by, self.away_by = (
            float(raise_by),
            float(lower_by),
            float(away_by),
        )
        self.time_limit = float(time_limit)
        unknown = [e for e in arm_edits if e not in self.ARM_EDITS]
        if unknown:
            raise ConfigError(f"unknown arm edits {unknown}; known: {list(self.ARM_EDITS)}")
        self.arm_edits = tuple(arm_edits)
        """The arm edits proposed (empty: item edits only)."""
        if not 0.0 < arm_span <= 0.5:
            raise ConfigError(f"arm_span must be in (0, 0.5], got {arm_span}")
        self.arm_span = float(arm_span)
        """Half-width of an arm edit's neighbourhood, as a fraction of the waypoints."""
        if not max_joint_step > 0:
            raise ConfigError(f"max_joint_step must be > 0 radians, got {max_joint_step}")
        self.max_joint_step = float(max_joint_step)
        """Radians: the largest joint change between waypoints an arm edit may make."""

    def _targets(self, task: Task, pose: np.ndarray) -> list[tuple[str, np.ndarray]]:
        up = pose.copy()
        up[3:] = (1.0, 0.0, 0.0, 0.0)
        out = [("upright", up)]
        hi = up.copy()
        hi[2] += self.raise_by
        out.append(("raise", hi))
        lo = up.copy()
        lo[2] = max(task.counter.top_z + task.item.shape.half_height + 0.03, lo[2] - self.lower_by)
        if lo[2] < up[2] - 1e-3:
            out.append(("lower", lo))
        if task.person is not None:
            away_from = np.array(task.person.position[:2])
        elif task.objects:
            c = np.array([o.pose.position[:2] for o in task.objects])
            away_from = c[np.argmin(np.linalg.norm(c - up[:2], axis=1))]
        else:
            away_from = None
        if away_from is not None:
            d = up[:2] - away_from
            if np.linalg.norm(d) > 1e-6:
                aw = up.copy()
                aw[:2] += self.away_by * d / np.linalg.norm(d)
                out.append(("away", aw))
        return out

    def propose(self, task: Task, y: Trajectory, rng: np.random.Generator) -> list[Trajectory]:
        from coactive.errors import PlanningError, UnreachablePoseError
        from coactive.simulation.planner import (
            first_collision,
            plan_between,
            trajectory_from_waypoints,
        )
        from coactive.simulation.world import world_for

        world = world_for(task)
        arm, scene = world.arm, world.scene
        n = y.n_waypoints
        if n < 5:
            return []
        k = max(2, n // 6)
        base = y.trajectory_id.rsplit("/", 1)[-1]
        tag = f"{int(rng.integers(16**6)):06x}"
        out: list[Trajectory] = []

        def emit(q: np.ndarray, m: int, name: str, **meta) -> None:
            out.append(
                trajectory_from_waypoints(
                    task,
                    q,
                    y.times,
                    arm=arm,
                    trajectory_id=f"{task.task_id}/zg-{base}-{tag}-{m}-{name}",
                    planner="zerog",
                    seed=y.seed,
                    family=y.family,
                    meta={"edit": name, "waypoint": m, "base": y.trajectory_id, **meta},
                )
            )

        for frac in self.fractions:
            m = int(np.clip(round(frac * (n - 1)), 1, n - 2))
            a, b = max(0, m - k), min(n - 1, m + k)
            for name, target in self._targets(task, y.item_poses[m]):
                try:
                    q_new = arm.ik(
                        target, task, rng, seeds=[y.waypoints[m]], restarts=2, scene=scene
                    )
                    p1 = plan_between(
                        task,
                        y.waypoints[a],
                        q_new,
                        int(rng.integers(2**31)),
                        time_limit=self.time_limit,
                        arm=arm,
                        scene=scene,
                    )
                    p2 = plan_between(
                        task,
                        q_new,
                        y.waypoints[b],
                        int(rng.integers(2**31)),
                        time_limit=self.time_limit,
                        arm=arm,
                        scene=scene,
                    )
                except (UnreachablePoseError, PlanningError):
                    continue
                seg = _resample_by_arc(np.concatenate([p1, p2[1:]]), b - a + 1)
                if first_collision(scene, seg) is not None:
                    continue
                emit(np.concatenate([y.waypoints[:a], seg, y.waypoints[b + 1 :]]), m, name)
            for name, q in self._arm_edits(task, y, m, arm, scene):
                if first_collision(scene, q) is None:
                    emit(q, m, name, kind="arm")
        return out

    # ------------------------------------------------------------------ arm edits
    def _arm_edits(self, task: Task, y: Trajectory, m: int, arm, scene):
        """(name, (n, 7) joint path) for each feasible arm edit at waypoint ``m``; the item's
        poses are held at every waypoint (collisions are checked by the caller)."""
        if not self.arm_edits:
            return []
        from coactive.errors import UnreachablePoseError

        n = y.n_waypoints
        h = max(2, int(round(self.arm_span * (n - 1))))
        a, b = max(0, m - h), min(n - 1, m + h)
        q_old = y.waypoints
        # the weight of the edit along the neighbourhood: 0 at its ends, 1 at m, smooth between
        idx = np.arange(a, b + 1)
        u = np.where(idx <= m, (idx - a) / max(m - a, 1), (b - idx) / max(b - m, 1))
        ramp = u * u * (3.0 - 2.0 * u)
        chord = q_old[a] + (idx - a)[:, None] / max(b - a, 1) * (q_old[b] - q_old[a])[None]
        out = []
        for name in self.arm_edits:
            if name == "elbow-up":
                posture = self._elbow_up_posture(task, y, m, arm, scene)
                if posture is None:
                    continue
                postures = np.repeat(posture[None], len(idx), axis=0)
            elif name == "relax-arm":
                postures = np.repeat(arm.natural[None], len(idx), axis=0)
            else:  # unwind-wrist: the roll joints w0 and w2 along the straight joint-space line
                postures = q_old[a : b + 1].copy()
                postures[:, [4, 6]] = chord[:, [4, 6]]
            q = q_old.copy()
            try:
                for j, i in enumerate(idx):
                    if ramp[j] <= 0.0:
                        continue
                    goal = q_old[i] + ramp[j] * (postures[j] - q_old[i])
                    q[i] = self._hold(task, y.item_poses[i], q_old[i], goal, arm, scene)
            except UnreachablePoseError:
                continue
            if np.max(np.abs(np.diff(q, axis=0))) > self.max_joint_step:
                continue  # the arm would jump to another IK branch: not a motion a person makes
            if np.max(np.abs(q - q_old)) < 1e-3:
                continue  # the null space offered nothing here
            out.append((name, q))
        return out

    @staticmethod
    def _hold(task: Task, pose: np.ndarray, q0: np.ndarray, posture: np.ndarray, arm, scene):
        """A configuration holding the item at ``pose``, from ``q0`` walked towards ``posture``
        in the null space (raises UnreachablePoseError when the pose cannot be held)."""
        return arm.ik(
            pose,
            task,
            None,
            seeds=[q0],
            posture=posture,
            restarts=0,
            scene=scene,
            iters=60,
            posture_gain=0.3,
            posture_iters=30,
        )

    def _elbow_up_posture(self, task: Task, y: Trajectory, m: int, arm, scene):
        """The posture, among swings of the upper arm's roll and the shoulder, whose null-space
        walk at waypoint ``m`` lifts the elbow highest above the wrist; None when none lifts it
        by at least 2 cm."""
        from coactive.errors import UnreachablePoseError

        q0 = y.waypoints[m]

        def lift(q: np.ndarray) -> float:
            fr = arm.fk(q)
            return float(fr.elbow[0, 2] - fr.wrist[0, 2])

        best, best_lift = None, lift(q0) + 0.02
        for joint, delta in ((2, 1.2), (2, -1.2), (0, 0.8), (0, -0.8)):
            posture = q0.copy()
            posture[joint] += delta
            posture = np.clip(posture, arm.lower, arm.upper)
            try:
                q = self._hold(task, y.item_poses[m], q0, posture, arm, scene)
            except UnreachablePoseError:
                continue
            if (v := lift(q)) > best_lift:
                best, best_lift = q, v
        return best


def _resample_by_arc(path: np.ndarray, n: int) -> np.ndarray:
    """``n`` points equally spaced by arc length along a joint polyline (ends kept)."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    if arc[-1] <= 0:
        return np.repeat(path[:1], n, axis=0)
    s = np.linspace(0.0, arc[-1], n)
    q = np.stack([np.interp(s, arc, path[:, j]) for j in range(path.shape[1])], axis=1)
    q[0], q[-1] = path[0], path[-1]
    return q


def _check_ranking(ranking: np.ndarray, n: int) -> np.ndarray:
    r = np.asarray(ranking)
    if r.ndim != 1 or r.size == 0 or not np.issubdtype(r.dtype, np.integer):
        raise ConfigError(f"ranking must be a non-empty 1-D integer array, got {r.dtype} {r.shape}")
    if r.min() < 0 or r.max() >= n or len(np.unique(r)) != r.size:
        raise ConfigError(
            f"ranking must hold distinct candidate indices in [0, {n}), got {r.tolist()[:10]}..."
        )
    return r


def user_seed(seed: int, *keys: object) -> int:
    """A child seed for one user in a study cell (see :func:`coactive.seeding.derive_seed`)."""
    return derive_seed(seed, "user", *keys)


__all__ = [
    "KINDS",
    "MODES",
    "FeedbackEvent",
    "NoiseModel",
    "SimulatedUser",
    "ZeroGEditor",
    "ZeroGEditorLike",
    "achieved_alpha",
    "default_featurizer",
    "slack",
    "user_seed",
]
