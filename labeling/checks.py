"""Contract checkers for simulated users, after Gymnasium's ``env_checker``.

- :func:`check_user`: run one feedback round through any
  :class:`~coactive.labeling.base.FeedbackSource` and check the event: ids belong to the set, the
  recorded alpha and xi agree with the recorded scores, the scores agree with the user's model, and
  skipped/satisfied mean what they say.
- :func:`check_determinism`: the same seed twice gives the same events, and other seeds give
  other events exactly when the user draws something (noise, slack, zero-G edits).
- :func:`synthetic_candidate_set`: a hand-made candidate set (straight-line-and-hump
  trajectories with random heights, tilts and detours, random phi) for checks and tests that
  must not need the planner.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from coactive.errors import CoactiveError
from coactive.labeling.base import FeedbackSource
from coactive.labeling.feedback import KINDS, FeedbackEvent, achieved_alpha, slack
from coactive.simulation.feature_layout import PHI_DIM
from coactive.simulation.tasks import Task
from coactive.simulation.trajectory import Trajectory


class ContractError(CoactiveError, AssertionError):
    """A simulated user broke the feedback contract."""


def _fail(msg: str) -> None:
    raise ContractError(msg)


def check_event(
    ev: FeedbackEvent, cs, ranking: np.ndarray, scores: np.ndarray | None = None
) -> None:
    """Check one event against the candidate set it answers (and the user's true scores)."""
    if not isinstance(ev, FeedbackEvent):
        _fail(f"feedback must return a FeedbackEvent, got {type(ev).__name__}")
    if ev.task_id != cs.task_id:
        _fail(f"event task {ev.task_id!r} != candidate set task {cs.task_id!r}")
    if ev.kind not in KINDS:
        _fail(f"kind {ev.kind!r} not in {KINDS}")
    if ev.shown_index != int(ranking[0]) or ev.shown_id != cs.trajectory_ids[ev.shown_index]:
        _fail(
            f"shown {ev.shown_index}/{ev.shown_id!r} is not the top of the ranking "
            f"({int(ranking[0])})"
        )
    if ev.kind in ("rerank", "alpha"):
        if ev.feedback_index is None or not 0 <= ev.feedback_index < cs.n:
            _fail(f"feedback_index {ev.feedback_index} is not a candidate index")
        if cs.trajectory_ids[ev.feedback_index] != ev.feedback_id:
            _fail(f"feedback_id {ev.feedback_id!r} does not match index {ev.feedback_index}")
        if ev.feedback_index == ev.shown_index:
            _fail("feedback repeats the shown trajectory")
        if not np.array_equal(ev.feedback_phi, cs.phi[ev.feedback_index]):
            _fail("feedback_phi is not the feedback candidate's phi")
    elif ev.kind == "zerog":
        if ev.feedback_trajectory is None or ev.feedback_trajectory.trajectory_id != ev.feedback_id:
            _fail("a zero-G event must carry its new trajectory under feedback_id")
        if ev.feedback_id in cs.trajectory_ids:
            _fail(f"zero-G trajectory id {ev.feedback_id!r} clashes with a candidate's")
        if ev.feedback_trajectory.task_id != cs.task_id:
            _fail("zero-G trajectory is for another task")
    else:
        if ev.feedback_id is not None or ev.feedback_phi is not None:
            _fail("an event without feedback must have no feedback_id and no feedback_phi")
        if ev.s_feedback != ev.s_shown:
            _fail("without feedback s_feedback must equal s_shown (ybar = y)")
    if ev.skipped and ev.kind != "none":
        _fail("a skipped round must carry no feedback")
    if ev.satisfied and ev.kind != "none":
        _fail("a satisfied user gives no feedback")
    if not math.isclose(
        ev.alpha_achieved,
        achieved_alpha(ev.s_shown, ev.s_feedback, ev.s_best),
        rel_tol=1e-9,
        abs_tol=1e-12,
    ):
        _fail(f"alpha_achieved {ev.alpha_achieved} disagrees with the recorded scores")
    if not math.isclose(
        ev.xi,
        slack(ev.s_shown, ev.s_feedback, ev.s_best, ev.alpha_requested),
        rel_tol=1e-9,
        abs_tol=1e-12,
    ):
        _fail(f"xi {ev.xi} disagrees with the recorded scores")
    if scores is not None:
        s = np.asarray(scores, dtype=np.float64)
        tol = 1e-9 * max(1.0, float(np.abs(s).max()))
        if abs(ev.s_shown - s[ev.shown_index]) > tol or abs(ev.s_best - s.max()) > tol:
            _fail("s_shown / s_best disagree with the user's scores")
        if ev.feedback_index is not None and abs(ev.s_feedback - s[ev.feedback_index]) > tol:
            _fail("s_feedback disagrees with the user's score of the feedback candidate")
        if ev.s_best < ev.s_shown - tol:
            _fail("s_best is below s_shown")


def check_user(
    user: FeedbackSource, cs, rng: np.random.Generator, *, rounds: int = 5
) -> list[FeedbackEvent]:
    """Run ``rounds`` feedback rounds on random rankings of ``cs`` and check every event.

    Users with a ``preference`` attribute also get their recorded scores checked against it.
    Returns the events.
    """
    events = []
    pref = getattr(user, "preference", None)
    scores = None if pref is None else pref.score(cs)
    rankings = [rng.permutation(cs.n) for _ in range(rounds)]
    if scores is not None:  # also the two edge cases: best on top, worst on top
        rankings += [np.argsort(-scores, kind="stable"), np.argsort(scores, kind="stable")]
    for ranking in rankings:
        ev = user.feedback(cs, ranking, rng)
        check_event(ev, cs, ranking, scores)
        events.append(ev)
    return events


def _event_key(ev: FeedbackEvent) -> tuple:
    phi = None if ev.feedback_phi is None else ev.feedback_phi.tobytes()
    return (
        ev.task_id,
        ev.kind,
        ev.shown_index,
        ev.feedback_id,
        phi,
        ev.s_shown,
        ev.s_feedback,
        ev.s_best,
        ev.alpha_achieved,
        ev.xi,
        ev.skipped,
        ev.satisfied,
        ev.feedback_index,
    )


def seed_matters(user: FeedbackSource) -> bool | None:
    """Whether a simulated user's events should depend on its seed: True when it perceives
    with noise, judges noisily, makes mistakes, skips or draws slack; False for a noiseless
    re-ranking or alpha user, which decides the same whatever its seed. None when that cannot
    be told: a noiseless zero-G user (it depends on whether its editor's draws change its
    edits) or a source that is not a :class:`~coactive.labeling.feedback.SimulatedUser`."""
    noise, mode = getattr(user, "noise", None), getattr(user, "mode", None)
    if noise is None or mode is None:
        return None
    if (not noise.is_noiseless) or getattr(user, "slack", 0.0) > 0:
        return True
    return None if mode == "zerog" else False


def check_determinism(
    factory: Callable[[int], FeedbackSource],
    seed: int,
    cs,
    *,
    rounds: int = 8,
    other_seeds: tuple[int, ...] | None = None,
    stochastic: bool | None = None,
) -> None:
    """Users built by ``factory(seed)``, each asked ``rounds`` times (with rankings drawn from
    ``seed``, the user's own generator), must give the same events twice; users built from
    ``other_seeds`` (default seed+1..seed+3), asked with the same rankings, must give different
    events (at least one of them) when the user is ``stochastic``, and the same events when it
    is not (a user that draws nothing must not depend on its seed, nor on hidden randomness).
    ``stochastic`` None: :func:`seed_matters` of the user; when that cannot tell, only the
    same-seed check runs."""
    order = np.random.default_rng(seed)
    rankings = [order.permutation(cs.n) for _ in range(rounds)]

    def run(user_seed: int) -> list[tuple]:
        user = factory(user_seed)
        return [_event_key(user.feedback(cs, ranking, None)) for ranking in rankings]

    a, b = run(seed), run(seed)
    for t, (x, y) in enumerate(zip(a, b, strict=True)):
        if x != y:
            _fail(f"seed {seed}: round {t} differs between two runs: {x[:4]} vs {y[:4]}")
    if stochastic is None:
        stochastic = seed_matters(factory(seed))
    if stochastic is None:
        return
    others = other_seeds if other_seeds is not None else (seed + 1, seed + 2, seed + 3)
    differ = [s for s in others if run(s) != a]
    if stochastic and not differ:
        _fail(f"seeds {seed} and {list(others)} gave the same {rounds} events: the user draws "
              "noise, slack or edits, but not from its seed")
    if not stochastic and differ:
        _fail(f"seed {differ[0]} changed the events of a user that draws nothing (seed {seed})")


def synthetic_candidate_set(task: Task, n: int, rng: np.random.Generator):
    """``n`` hand-made candidates for ``task``: the item goes from start to goal over a hump of
    random height, with random sideways detour, tilt and wiggle; phi is random normal.

    The trajectories are geometric only (no arm reaching them; joint paths are random smooth
    curves within the limits): enough for the expert's judgement and the checkers."""
    from coactive.datasets.candidates import CandidateSet
    from coactive.simulation.rotations import axis_angle_quat
    from coactive.simulation.world import world_for

    arm = world_for(task).arm  # its joint limits
    n_wp = 30
    t = np.linspace(0.0, 1.0, n_wp)
    start = np.array(task.start.position)
    goal = np.array(task.goal.position)
    trajs = []
    for i in range(n):
        hump = rng.uniform(0.02, 0.5)
        side = rng.uniform(-0.35, 0.35)
        tilt = rng.uniform(0.0, 1.2) * (rng.random() < 0.5)
        wiggle = rng.uniform(0.0, 0.08) * (rng.random() < 0.4)
        pos = start[None] + t[:, None] * (goal - start)[None]
        bump = np.sin(np.pi * t)
        pos[:, 0] += side * bump
        pos[:, 2] += hump * bump + wiggle * np.sin(6 * np.pi * t) * bump
        ang = tilt * bump
        axis = np.array([1.0, 0.0, 0.0]) if rng.random() < 0.5 else np.array([0.0, 1.0, 0.0])
        quat = axis_angle_quat(axis, ang)
        mid = rng.uniform(0.2, 0.8, size=7)
        amp = rng.uniform(0.0, 0.25, size=7)
        u = np.clip(
            mid[None] + amp[None] * np.sin(np.pi * t)[:, None] * rng.choice([-1, 1], 7), 0.0, 1.0
        )
        q = arm.lower + u * (arm.upper - arm.lower)
        trajs.append(
            Trajectory(
                trajectory_id=f"{task.task_id}/{i}",
                task_id=task.task_id,
                arm=task.arm,
                waypoints=q,
                times=t * rng.uniform(2.0, 6.0),
                item_poses=np.concatenate([pos, quat], axis=1),
                planner="synthetic",
                seed=int(i),
                family="synthetic",
            )
        )
    phi = rng.standard_normal((n, PHI_DIM))
    return CandidateSet(
        task=task,
        trajectory_ids=tuple(t.trajectory_id for t in trajs),
        phi=phi,
        trajectories=tuple(trajs),
    )


__all__ = [
    "ContractError",
    "check_determinism",
    "check_event",
    "check_user",
    "seed_matters",
    "synthetic_candidate_set",
]
