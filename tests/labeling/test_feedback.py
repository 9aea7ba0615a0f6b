"""Simulated feedback: re-rank, alpha-informative, zero-G (with an item-space editor), noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coactive.datasets.candidates import CandidateSet
from coactive.errors import ConfigError
from coactive.labeling.checks import synthetic_candidate_set
from coactive.labeling.feedback import (
    FeedbackEvent,
    NoiseModel,
    SimulatedUser,
    achieved_alpha,
    slack,
)
from coactive.labeling.preferences import ExpertUser, LinearUser
from coactive.simulation.catalogue import get_task
from coactive.simulation.trajectory import Trajectory


@pytest.fixture(scope="module")
def cs() -> CandidateSet:
    return synthetic_candidate_set(get_task("e01-eggs"), 25, np.random.default_rng(7))


def test_alpha_and_slack_formulas():
    assert achieved_alpha(1.0, 3.0, 5.0) == pytest.approx(0.5)
    assert achieved_alpha(5.0, 5.0, 5.0) == 1.0
    assert slack(1.0, 2.0, 5.0, 0.5) == pytest.approx(1.0)  # 1 + 0.5*4 - 2
    assert slack(1.0, 4.0, 5.0, 0.5) == 0.0


def test_rerank_noiseless_picks_first_better_in_list(cs):
    user = LinearUser(seed=3)
    s = user.score(cs)
    sim = SimulatedUser(user, "rerank", satisfied_tol=None)
    rng = np.random.default_rng(0)
    for _ in range(20):
        ranking = rng.permutation(cs.n)
        ev = sim.feedback(cs, ranking, rng)
        better = [int(i) for i in ranking[1:] if s[i] > s[ranking[0]]]
        if better:
            assert ev.kind == "rerank" and ev.feedback_index == better[0]
            assert ev.s_feedback > ev.s_shown
        else:
            assert ev.kind == "none" and ev.feedback_id is None


@pytest.mark.parametrize("alpha", [0.1, 0.3, 0.6, 1.0])
def test_alpha_informative_noiseless_never_below_requested(cs, alpha):
    for pref in (LinearUser(seed=5), ExpertUser("cautious", use_fk=False)):
        sim = SimulatedUser(pref, "alpha", alpha=alpha)
        s = pref.score(cs)
        rng = np.random.default_rng(1)
        n_fb = 0
        for _ in range(30):
            ranking = rng.permutation(cs.n)
            ev = sim.feedback(cs, ranking, rng)
            assert ev.alpha_achieved >= alpha - 1e-12
            assert ev.xi <= 1e-12 * ev.spread
            if ev.kind == "alpha":
                n_fb += 1
                # the least improvement meeting the target: no candidate between y and ybar
                # also meets it
                target = s[ranking[0]] + alpha * (s.max() - s[ranking[0]])
                meets = s[(s >= target - 1e-12) & (np.arange(cs.n) != ranking[0])]
                assert ev.s_feedback == pytest.approx(meets.min())
        assert n_fb > 0
    # alpha = 1: the feedback is the best candidate, whatever is on top (short of the best)
    pref = LinearUser(seed=5)
    s = pref.score(cs)
    best = int(np.argmax(s))
    sim = SimulatedUser(pref, "alpha", alpha=1.0)
    for top in (int(np.argmin(s)), int(np.argsort(s)[cs.n // 2]), int(np.argsort(s)[-2])):
        ranking = np.concatenate([[top], np.setdiff1d(np.arange(cs.n), [top])])
        ev = sim.feedback(cs, ranking, np.random.default_rng(0))
        assert ev.kind == "alpha" and ev.feedback_index == best, (top, ev.kind, ev.note)
        assert ev.s_feedback == s.max() and ev.alpha_achieved == pytest.approx(1.0)


def test_alpha_with_slack_records_violations(cs):
    pref = LinearUser(seed=2)
    sim = SimulatedUser(pref, "alpha", alpha=0.8, slack=0.3)
    rng = np.random.default_rng(4)
    evs = [sim.feedback(cs, rng.permutation(cs.n), rng) for _ in range(60)]
    xis = np.array([e.xi for e in evs])
    assert np.any(xis > 0), "a slack of 0.3 spreads should sometimes violate alpha"
    for e in evs:
        assert e.xi == pytest.approx(
            max(0.0, e.s_shown + 0.8 * (e.s_best - e.s_shown) - e.s_feedback)
        )
        # achieved + slack reaches the target (within the drawn slack)
        if e.kind == "alpha":
            assert e.meta["slack_drawn"] >= 0
            assert e.xi <= e.meta["slack_drawn"] + 1e-9


def test_satisfied_and_skip(cs):
    pref = LinearUser(seed=8)
    s = pref.score(cs)
    best_first = np.argsort(-s)
    ev = SimulatedUser(pref, "rerank").feedback(cs, best_first, np.random.default_rng(0))
    assert ev.satisfied and ev.kind == "none" and ev.alpha_achieved == 1.0 and ev.xi == 0.0
    sim = SimulatedUser(pref, "rerank", noise=NoiseModel(skip=1.0))
    ev = sim.feedback(cs, np.argsort(s), np.random.default_rng(0))
    assert ev.skipped and ev.kind == "none" and ev.s_feedback == ev.s_shown
    assert ev.alpha_achieved == 0.0 and ev.xi == pytest.approx(ev.s_best - ev.s_shown)
    # a tolerance of half the spread: satisfied with a middling top
    mid = np.argsort(s)[cs.n // 2 + 3 :][::-1]
    ranking = np.concatenate([mid[-1:], np.setdiff1d(np.arange(cs.n), mid[-1:])])
    ev = SimulatedUser(pref, "rerank", satisfied_tol=0.5).feedback(
        cs, ranking, np.random.default_rng(0)
    )
    assert ev.satisfied == bool(s.max() - s[ranking[0]] <= 0.5 * (s.max() - s.min()))


def _choice_stats(cs, pref, noise, seed, rounds=300):
    sim = SimulatedUser(pref, "rerank", noise=noise, satisfied_tol=None)
    rng = np.random.default_rng(seed)
    worst_first = np.argsort(pref.score(cs))
    pos = []
    for _ in range(rounds):
        ev = sim.feedback(cs, worst_first, rng)
        pos.append(
            -1
            if ev.feedback_index is None
            else int(np.where(worst_first == ev.feedback_index)[0][0])
        )
    return np.array(pos)


def test_noise_is_relative_to_spread(cs):
    """The same noise on a user with scores 1000x larger (and on another task's set whose
    scores differ in scale) gives the same choices: noise is measured in spreads."""
    noise = NoiseModel(sigma=0.1, beta=20.0, mistake=0.05, equal=0.02)
    w = LinearUser(seed=11).w_
    a = _choice_stats(cs, LinearUser(w=w), noise, seed=3)
    b = _choice_stats(cs, LinearUser(w=1000.0 * w), noise, seed=3)
    assert np.array_equal(a, b)
    # another task, phi rescaled by 50: scores 50x larger, same normalised scores up to an
    # affine map, so the same choices
    cs2 = CandidateSet(
        task=get_task("h01-knife"), trajectory_ids=cs.trajectory_ids, phi=50.0 * cs.phi + 3.0
    )
    c = _choice_stats(cs2, LinearUser(w=w), noise, seed=3)
    agree = np.mean(a == c)
    assert agree > 0.95, agree
    # and the noise matters: a noiseless user picks otherwise more often
    d = _choice_stats(cs, LinearUser(w=w), NoiseModel(), seed=3)
    assert np.mean(a != d) > 0.1


def test_noise_knobs_change_choice_statistics(cs):
    pref = LinearUser(seed=12)
    s = pref.score(cs)
    clean = _choice_stats(cs, pref, NoiseModel(), seed=0, rounds=100)
    assert np.all(clean == clean[0])  # rational and deterministic
    mistakes = _choice_stats(cs, pref, NoiseModel(mistake=0.5), seed=0, rounds=200)
    assert len(np.unique(mistakes)) > 1
    # with a huge "equal" threshold nothing is perceived better
    eq = _choice_stats(cs, pref, NoiseModel(equal=2.0), seed=0, rounds=20)
    assert np.all(eq == -1)
    # low rationality: the user often passes over the better trajectory right below the top
    ranking = np.argsort(-s)[[5, *range(0, 5), *range(6, cs.n)]]
    for beta, lo, hi in ((math.inf, 0.0, 0.0), (0.5, 0.3, 0.7)):
        sim = SimulatedUser(pref, "rerank", noise=NoiseModel(beta=beta), satisfied_tol=None)
        rng = np.random.default_rng(0)
        evs = [sim.feedback(cs, ranking, rng) for _ in range(200)]
        passed_over = np.mean([e.feedback_index != ranking[1] for e in evs])
        assert lo <= passed_over <= hi, (beta, passed_over)


def test_myopia_weighs_later_waypoints():
    """Two trajectories with the same tilt, one early and one late: a myopic expert minds the
    late one more; a non-myopic one minds them equally."""
    task = get_task("e02-wine")  # fragile liquid
    base = synthetic_candidate_set(task, 1, np.random.default_rng(0)).trajectories[0]
    n = base.n_waypoints
    poses = base.item_poses.copy()
    poses[:, 3:] = [1.0, 0.0, 0.0, 0.0]
    ang = np.zeros(n)
    early, late = ang.copy(), ang.copy()
    early[3:8] = 0.5
    late[n - 8 : n - 3] = 0.5

    def tilted(a, i):
        p = poses.copy()
        p[:, 3] = np.cos(a / 2)
        p[:, 4] = np.sin(a / 2)
        return Trajectory(
            f"{task.task_id}/{i}",
            task.task_id,
            task.arm,
            base.waypoints,
            base.times,
            p,
            "synthetic",
            i,
        )

    trajs = [tilted(early, 0), tilted(late, 1)]
    e = ExpertUser(use_fk=False)
    full = e.score_trajectories(task, trajs)
    assert full[0] == pytest.approx(full[1])
    myo = e.score_trajectories(task, trajs, gamma=0.8)
    assert myo[0] > myo[1] + 0.1
    with pytest.raises(ConfigError):
        SimulatedUser(LinearUser(seed=0), "rerank", noise=NoiseModel(gamma=0.9))
    cs = CandidateSet(
        task=task,
        trajectory_ids=("e02-wine/0", "e02-wine/1"),
        phi=np.zeros((2, 219)),
        trajectories=tuple(trajs),
    )
    ev = SimulatedUser(e, "rerank", noise=NoiseModel(gamma=0.8), satisfied_tol=None).feedback(
        cs, np.array([1, 0]), np.random.default_rng(0)
    )
    assert ev.kind == "rerank" and ev.feedback_index == 0  # perceived better, truly equal
    assert ev.alpha_achieved == 1.0  # y was already optimal (a tie)


class ItemSpaceEditor:
    """A zero-G editor for tests without the planner: lowers and straightens the item along the
    middle third of the trajectory (item poses only; the expert judges item poses)."""

    def __init__(self, lower_to: float | None = None):
        self.lower_to = lower_to

    def propose(self, task, y, rng):
        n = y.n_waypoints
        out = []
        for k, h in enumerate((0.02, 0.05, 0.1)):
            p = y.item_poses.copy()
            sl = slice(n // 3, 2 * n // 3)
            p[sl, 3:] = [1.0, 0.0, 0.0, 0.0]
            floor = task.counter.top_z + task.item.shape.half_height + h
            p[sl, 2] = np.minimum(p[sl, 2], floor + 0.02 * rng.random())
            out.append(
                Trajectory(
                    f"{y.trajectory_id}/zg-{k}",
                    task.task_id,
                    task.arm,
                    y.waypoints,
                    y.times,
                    p,
                    "zerog",
                    y.seed,
                    meta={"edit": f"lower-{h}"},
                )
            )
        return out


def _phi_of(task, trajs):
    # a real (if crude) feature map for the test: item height and tilt statistics, padded
    out = np.zeros((len(trajs), 219))
    for i, t in enumerate(trajs):
        out[i, 0] = t.item_poses[:, 2].mean()
        out[i, 1] = np.abs(t.item_poses[:, 4:6]).mean()
    return out


def test_zerog_improves_top_and_falls_back(cs):
    e = ExpertUser(use_fk=False)
    s = e.score(cs)
    sim = SimulatedUser(
        e, "zerog", editor=ItemSpaceEditor(), featurizer=_phi_of, satisfied_tol=None
    )
    rng = np.random.default_rng(0)
    worst_first = np.argsort(s)
    ev = sim.feedback(cs, worst_first, rng)
    assert ev.kind == "zerog" and ev.feedback_trajectory is not None
    assert ev.s_feedback > ev.s_shown
    assert ev.feedback_id.startswith(cs.trajectory_ids[worst_first[0]] + "/zg-")
    assert np.array_equal(ev.feedback_phi, _phi_of(cs.task, [ev.feedback_trajectory])[0])
    assert ev.s_feedback == pytest.approx(
        e.score_trajectories(cs.task, [ev.feedback_trajectory])[0]
    )

    class Nothing:
        def propose(self, task, y, rng):
            return []

    ev2 = SimulatedUser(e, "zerog", editor=Nothing(), satisfied_tol=None).feedback(
        cs, worst_first, rng
    )
    assert ev2.kind == "rerank" and ev2.requested == "zerog" and "re-ranked" in ev2.note


def test_event_validation():
    with pytest.raises(ConfigError):
        FeedbackEvent("t", "rerank", 0, "t/0", None, None, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0)
    with pytest.raises(ConfigError):
        FeedbackEvent("t", "sideways", 0, "t/0", None, None, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0)
    with pytest.raises(ConfigError):
        FeedbackEvent(
            "t",
            "rerank",
            0,
            "t/0",
            "t/1",
            np.zeros(5),
            0.0,
            1.0,
            1.0,
            1.0,
            1.0,
            0.0,
            feedback_index=1,
        )
    with pytest.raises(ConfigError):
        FeedbackEvent("t", "none", 0, "t/0", None, None, 0.0, 0.0, 1.0, 0.0, 0.0, math.nan)
    with pytest.raises(ConfigError):
        SimulatedUser(LinearUser(seed=0), "alpha", alpha=0.0)
    with pytest.raises(ConfigError):
        SimulatedUser(LinearUser(seed=0), "rerank").feedback(
            synthetic_candidate_set(get_task("m01-cereal"), 3, np.random.default_rng(0)),
            np.array([0, 0, 1]),
        )


@pytest.fixture(scope="module")
def sim_set():
    from coactive.simulation.features import featurize
    from coactive.simulation.planner import sample_candidates

    task = get_task("e01-eggs")
    trajs = sample_candidates(task, 8, seed=1)
    fs = featurize(task, trajs)
    return CandidateSet(
        task=task, trajectory_ids=tuple(fs.trajectory_ids), phi=fs.phi, trajectories=tuple(trajs)
    )


@pytest.mark.sim
@pytest.mark.parametrize("kind", ["expert", "linear"])
def test_zerog_on_the_planner_gives_new_collision_free_featurised_trajectory(sim_set, kind):
    from coactive.labeling.checks import check_determinism, check_event
    from coactive.simulation.features import featurize
    from coactive.simulation.planner import first_collision
    from coactive.simulation.world import world_for

    cs = sim_set
    pref = ExpertUser() if kind == "expert" else LinearUser(seed=2)
    s = pref.score(cs)
    ranking = np.argsort(s)  # the worst on top: room to improve
    sim = SimulatedUser(pref, "zerog", satisfied_tol=None, seed=0)
    ev = sim.feedback(cs, ranking, np.random.default_rng(0))
    check_event(ev, cs, ranking, s)
    assert ev.kind == "zerog", ev.note
    y, ybar = cs.trajectories[ranking[0]], ev.feedback_trajectory
    assert ybar.planner == "zerog" and ybar.trajectory_id not in cs.trajectory_ids
    assert ev.s_feedback > ev.s_shown
    assert np.allclose(ev.feedback_phi, featurize(cs.task, [ybar]).phi[0])
    assert first_collision(world_for(cs.task).scene, ybar.waypoints) is None
    changed = np.any(np.abs(ybar.waypoints - y.waypoints) > 1e-9, axis=1)
    assert changed.any() and not changed[0] and not changed[-1]  # same start and goal
    # the planner's editor draws its edits (and tags their ids) from the user's generator
    check_determinism(
        lambda seed: SimulatedUser(pref, "zerog", satisfied_tol=None, seed=seed), 5, cs, rounds=2,
        stochastic=True,
    )


def test_rerank_depth_limits_what_the_user_watches():
    """A user who watches only `depth` trajectories below the top picks among them, and finds
    nothing better when the only better one is further down the list."""
    cs = synthetic_candidate_set(get_task("m01-cereal"), 20, np.random.default_rng(3))
    pref = LinearUser(seed=1)
    order = np.argsort(-pref.score(cs))  # best first
    best, second, rest = order[0], order[1], order[2:]
    # the second best on top, then four worse ones, then the best (position 5)
    ranking = np.concatenate([[second], rest[:4], [best], rest[4:]])
    kw = dict(satisfied_tol=None, seed=0)
    deep = SimulatedUser(pref, "rerank", **kw).feedback(cs, ranking, np.random.default_rng(0))
    assert deep.kind == "rerank" and deep.feedback_index == best and deep.meta["position"] == 5
    shallow = SimulatedUser(pref, "rerank", depth=3, **kw)
    ev = shallow.feedback(cs, ranking, np.random.default_rng(0))
    assert ev.kind == "none" and "nothing perceived better in the 3 watched" in ev.note
    near = np.concatenate([[second], rest[:1], [best], rest[1:]])  # the best at position 2
    ev2 = shallow.feedback(cs, near, np.random.default_rng(0))
    assert ev2.kind == "rerank" and ev2.feedback_index == best and ev2.meta["position"] == 2
    with pytest.raises(ConfigError):
        SimulatedUser(pref, "rerank", depth=0)


def test_zerog_editor_validation():
    from coactive.labeling.feedback import ZeroGEditor

    assert set(ZeroGEditor.ARM_EDITS) <= set(ZeroGEditor.EDITS)
    assert set(ZeroGEditor.ITEM_EDITS) <= set(ZeroGEditor.EDITS)
    assert ZeroGEditor(arm_edits=()).arm_edits == ()
    with pytest.raises(ConfigError, match="arm edits"):
        ZeroGEditor(arm_edits=("wave",))
    with pytest.raises(ConfigError, match="arm_span"):
        ZeroGEditor(arm_span=0.0)
    with pytest.raises(ConfigError, match="max_joint_step"):
        ZeroGEditor(max_joint_step=0.0)


def _contort(task, y, posture, span=0.35):
    """``y`` with its arm swung towards ``posture`` in the null space of the item's poses over
    the middle ``2 span`` of its waypoints (smoothly in and out): the same item motion, a
    different arm."""
    from coactive.simulation.world import world_for

    world = world_for(task)
    arm, scene = world.arm, world.scene
    n = y.n_waypoints
    m, h = n // 2, int(span * (n - 1))
    q = y.waypoints.copy()
    for i in range(m - h, m + h + 1):
        u = 1.0 - abs(i - m) / h
        r = u * u * (3.0 - 2.0 * u)
        if r > 0:
            q[i] = arm.ik(y.item_poses[i], task, None, seeds=[q[i]],
                          posture=y.waypoints[i] + r * (posture - y.waypoints[i]), restarts=0,
                          scene=scene, iters=60, posture_gain=0.3, posture_iters=30)
    return q


@pytest.mark.sim
def test_zerog_moves_the_arm_when_the_arm_is_what_is_wrong():
    """A planned, natural trajectory whose arm is swung into an elbow-down posture while the
    item's motion stays exactly the same: the expert's ``arm`` term is what got worse. The
    zero-G user then keeps an arm edit (the item is held where it was, the elbow is lifted,
    s* recovers to the natural trajectory's), and does better than with item edits alone."""
    from coactive.labeling.checks import check_event
    from coactive.labeling.feedback import ZeroGEditor
    from coactive.labeling.preferences import TERMS
    from coactive.simulation.features import featurize
    from coactive.simulation.planner import (
        default_arm,
        first_collision,
        sample_candidates,
        trajectory_from_waypoints,
    )
    from coactive.simulation.world import world_for

    task = get_task("m01-cereal")
    arm = default_arm(task)
    pool = sample_candidates(task, 8, seed=3)
    good = next(t for t in pool if t.family == "over-high-upright")
    posture = good.waypoints[good.n_waypoints // 2].copy()
    posture[0], posture[2] = 1.0, -2.5  # shoulder swung out, upper arm rolled: elbow down
    bad = trajectory_from_waypoints(task, _contort(task, good, posture), good.times, arm=arm,
                                    trajectory_id="m01-cereal/elbow-down", planner="test")
    expert = ExpertUser()
    k = TERMS.index("arm")
    c_good, c_bad = expert.costs(task, [good, bad])
    # the premise: same item motion, a worse arm (the elbow below the wrist), nothing else
    assert np.abs(bad.item_poses[:, :3] - good.item_poses[:, :3]).max() < 1e-3
    assert c_bad[k] > c_good[k] + 0.5
    others = [i for i in range(len(TERMS)) if i != k]
    assert np.allclose(c_bad[others], c_good[others], atol=0.02)
    mid = bad.n_waypoints // 2
    fr_bad, fr_good = arm.fk(bad.waypoints[mid]), arm.fk(good.waypoints[mid])
    assert fr_bad.elbow[0, 2] < fr_good.elbow[0, 2] - 0.03

    trajs = [bad] + [t for t in pool if t is not good]
    fs = featurize(task, trajs)
    cs = CandidateSet(task=task, trajectory_ids=tuple(fs.trajectory_ids), phi=fs.phi,
                      trajectories=tuple(trajs))
    s = expert.score(cs)
    ranking = np.arange(cs.n)  # the elbow-down trajectory on top
    s_good = expert.score_trajectories(task, [good])[0]

    ev = SimulatedUser(expert, "zerog", satisfied_tol=None, editor=ZeroGEditor()).feedback(
        cs, ranking, np.random.default_rng(0))
    check_event(ev, cs, ranking, s)
    assert ev.kind == "zerog" and ev.meta["edit"] in ZeroGEditor.ARM_EDITS, ev.meta
    ybar = ev.feedback_trajectory
    assert ybar.meta["kind"] == "arm"
    assert np.abs(ybar.item_poses[:, :3] - bad.item_poses[:, :3]).max() < 1e-3  # item held
    assert first_collision(world_for(task).scene, ybar.waypoints) is None
    # the arm eases into and out of its new posture: no joint moves faster than it did before
    def max_step(q):
        return np.abs(np.diff(q, axis=0)).max()

    assert max_step(ybar.waypoints) <= 1.2 * max_step(bad.waypoints)
    assert ev.s_feedback > ev.s_shown + 0.4 and ev.s_feedback >= s_good - 0.05
    assert expert.costs(task, [ybar])[0][k] < c_bad[k] - 0.4
    # achieved alpha on the true s* of the candidates
    assert ev.alpha_achieved == pytest.approx((ev.s_feedback - s[0]) / (s.max() - s[0]))

    items_only = SimulatedUser(expert, "zerog", satisfied_tol=None,
                               editor=ZeroGEditor(arm_edits=())).feedback(
        cs, ranking, np.random.default_rng(0))
    assert items_only.kind != "zerog" or items_only.meta["edit"] in ZeroGEditor.ITEM_EDITS
    assert items_only.s_feedback < ev.s_feedback
