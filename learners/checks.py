"""The learner contract checker, after Gymnasium's ``utils/env_checker.py``.

:func:`check_learner` runs any learner through the interface's promises and raises
:class:`coactive.errors.ContractError` naming the first one broken:

- ``fit`` returns the learner itself; a fresh learner holds no learned (``_``) state;
- ``score`` gives (n,) finite floats; ``rank`` is a permutation of the candidates, in
  descending score with ties in candidate order (stable);
- ``update`` returns the learner itself and mutates neither the candidate set nor the
  feedback (nor array hyper-parameters such as ``initial_weights``); neither do score/rank;
- ``clone`` gives an unfitted copy with equal hyper-parameters, and ``get_params`` rebuilds
  an equal learner;
- determinism: two learners made alike and fed the same fit and updates score alike.

:func:`synthetic_candidate_sets` makes small candidate sets (catalogue tasks, random phi,
simple geometric trajectories, one duplicated candidate to create ties) to run it on.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from coactive.datasets.candidates import CandidateSet
from coactive.errors import ContractError
from coactive.learners.base import Learner, learned_attributes
from coactive.simulation.catalogue import catalogue
from coactive.simulation.feature_layout import PHI_DIM
from coactive.simulation.rotations import axis_angle_quat
from coactive.simulation.trajectory import Trajectory


def _fail(what: str, learner: object) -> None:
    raise ContractError(f"{type(learner).__name__}: {what}")


def _params_equal(a: dict, b: dict) -> bool:
    if a.keys() != b.keys():
        return False
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not np.array_equal(np.asarray(x), np.asarray(y)):
                return False
        elif x != y:
            return False
    return True


def _snapshot(params: dict) -> dict:
    return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in params.items()}


def _check_scores_and_rank(learner: Learner, cs: CandidateSet) -> np.ndarray:
    phi0 = cs.phi.copy()
    s = np.asarray(learner.score(cs))
    if s.shape != (cs.n,) or not np.issubdtype(s.dtype, np.floating) or not np.all(np.isfinite(s)):
        _fail(f"score must be ({cs.n},) finite floats, got {s.dtype} {s.shape}", learner)
    r = np.asarray(learner.rank(cs))
    if r.shape != (cs.n,) or not np.issubdtype(r.dtype, np.integer):
        _fail(f"rank must be ({cs.n},) integers, got {r.dtype} {r.shape}", learner)
    if not np.array_equal(np.sort(r), np.arange(cs.n)):
        _fail("rank is not a permutation of the candidates", learner)
    sr = s[r]
    if np.any(np.diff(sr) > 0):
        _fail("rank is not in descending score order", learner)
    tied = np.diff(sr) == 0
    if np.any(np.diff(r)[tied] < 0):
        _fail("rank breaks ties between equal scores out of candidate order", learner)
    if not np.array_equal(cs.phi, phi0):
        _fail("score/rank mutated the candidate set's phi", learner)
    return s


def check_learner(
    make: Callable[[], Learner],
    candidate_sets: Sequence[CandidateSet],
    rng: np.random.Generator,
    *,
    ratings: Sequence[np.ndarray] | None = None,
    n_updates: int = 12,
) -> None:
    """Run the learner made by ``make()`` through the contract; raise ContractError if broken.

    ``ratings`` (one (n_i,) array per set) are passed to ``fit``; when None, Likert ratings
    1-5 are drawn from ``rng``. Feedback alternates between a candidate of the set (a
    re-rank) and a perturbed candidate that is not in the set (a zero-G edit).
    """
    sets = list(candidate_sets)
    if not sets:
        raise ContractError("check_learner needs at least one candidate set")
    if ratings is None:
        ratings = [rng.integers(1, 6, cs.n).astype(np.float64) for cs in sets]
    # Draw the whole interaction script first, so that two learners can replay it.
    script = []
    for t in range(n_updates):
        i = int(rng.integers(len(sets)))
        j = int(rng.integers(sets[i].n))
        noise = rng.normal(scale=0.1, size=PHI_DIM) if t % 2 else np.zeros(PHI_DIM)
        script.append((i, j, noise))

    learner = make()
    if not isinstance(learner, Learner):
        raise ContractError(f"make() must return a Learner, got {type(learner).__name__}")
    if not isinstance(learner.name, str) or not learner.name:
        _fail(f"name must be a non-empty string, got {learner.name!r}", learner)
    params0 = _snapshot(learner.get_params())
    rebuilt = type(learner)(**learner.get_params())
    if not _params_equal(rebuilt.get_params(), params0):
        _fail("get_params does not rebuild an equal learner", learner)

    def run(lrn: Learner) -> list[np.ndarray]:
        if lrn.fit(sets, ratings) is not lrn:
            _fail("fit must return self", lrn)
        out = [_check_scores_and_rank(lrn, cs) for cs in sets]
        for i, j, noise in script:
            cs = sets[i]
            shown = int(lrn.rank(cs)[0])
            fb = cs.phi[j] + noise
            fb0, phi0 = fb.copy(), cs.phi.copy()
            if lrn.update(cs, shown, fb) is not lrn:
                _fail("update must return self", lrn)
            if not (np.array_equal(fb, fb0) and np.array_equal(cs.phi, phi0)):
                _fail("update mutated its inputs", lrn)
            out.append(_check_scores_and_rank(lrn, cs))
        return out

    first = run(learner)
    if not _params_equal(learner.get_params(), params0):
        _fail(
            "fit/update changed hyper-parameters (or mutated an array passed to __init__)", learner
        )

    twin = make()
    second = run(twin)
    for a, b in zip(first, second, strict=True):
        if not np.array_equal(a, b):
            _fail("not deterministic: the same inputs gave different scores", learner)

    copy = learner.clone()
    if type(copy) is not type(learner) or copy is learner:
        _fail("clone must return a new learner of the same type", learner)
    if not _params_equal(copy.get_params(), params0):
        _fail("clone changed hyper-parameters", learner)
    if learned_attributes(copy):
        _fail(f"clone kept learned state {learned_attributes(copy)}", learner)


def _quat_about_x(angle: float) -> tuple[float, float, float, float]:
    return tuple(float(v) for v in axis_angle_quat((1.0, 0.0, 0.0), angle))


def synthetic_candidate_sets(
    rng: np.random.Generator, n_sets: int = 4, n_candidates: int = 10, n_waypoints: int = 8
) -> list[CandidateSet]:
    """Small candidate sets on catalogue tasks with random phi and simple trajectories.

    Trajectories go from the task's start to its goal through a random carrying height and
    tilt; the last candidate duplicates the first (same phi and geometry), so the scores of
    every learner tie between two candidates that are not neighbours in candidate order.
    """
    tasks = catalogue()
    out = []
    for s in range(n_sets):
        task = tasks[s % len(tasks)]
        start, goal = np.array(task.start.position), np.array(task.goal.position)
        phi = rng.normal(size=(n_candidates, PHI_DIM))
        phi[-1] = phi[0]
        trajs = []
        u = np.linspace(0.0, 1.0, n_waypoints)
        shapes = []
        for k in range(n_candidates):
            if k == n_candidates - 1 and k > 0:  # the duplicate: candidate 0's geometry and phi
                lift, tilt, wp = shapes[0]
            else:
                lift, tilt = rng.uniform(0.0, 0.5), rng.uniform(0.0, 1.2)
                wp = np.cumsum(rng.normal(scale=0.1, size=(n_waypoints, 7)), axis=0)
                shapes.append((lift, tilt, wp))
            pos = start[None] + u[:, None] * (goal - start)[None]
            pos[:, 2] += lift * np.sin(np.pi * u)
            quats = np.array([_quat_about_x(tilt * np.sin(np.pi * x)) for x in u])
            trajs.append(
                Trajectory(
                    trajectory_id=f"{task.task_id}/{k}",
                    task_id=task.task_id,
                    arm=task.arm,
                    waypoints=wp,
                    times=np.linspace(0.0, 4.0, n_waypoints),
                    item_poses=np.hstack([pos, quats]),
                    planner="RRTConnect",
                    seed=k,
                )
            )
        out.append(
            CandidateSet(
                task=task,
                trajectory_ids=tuple(t.trajectory_id for t in trajs),
                phi=phi,
                trajectories=tuple(trajs),
            )
        )
    return out


__all__ = ["check_learner", "synthetic_candidate_sets"]
