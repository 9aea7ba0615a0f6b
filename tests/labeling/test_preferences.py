"""Hidden preference models: the expert's judgements, personas, and the linear user."""

from __future__ import annotations

import numpy as np
import pytest

from coactive.datasets.candidates import CandidateSet
from coactive.errors import ConfigError
from coactive.labeling.checks import synthetic_candidate_set
from coactive.labeling.preferences import (
    PERSONAS,
    TERMS,
    USER_STUDY,
    ExpertUser,
    LinearUser,
    Persona,
    get_persona,
    make_user,
)
from coactive.simulation.catalogue import BASE_TASKS
from coactive.simulation.feature_layout import PHI_DIM
from coactive.simulation.trajectory import Trajectory

TASKS = {t.task_id: t for t in BASE_TASKS}
N = 40


def path_traj(task, waypoints_xyz, tilt=None, i=0, joints=None):
    """A trajectory whose item visits the given points (linearly interpolated to N steps)."""
    key = np.asarray(waypoints_xyz, dtype=float)
    s = np.linspace(0, 1, len(key))
    t = np.linspace(0, 1, N)
    pos = np.stack([np.interp(t, s, key[:, j]) for j in range(3)], axis=1)
    ang = np.zeros(N) if tilt is None else np.asarray(tilt) * np.sin(np.pi * t)
    quat = np.stack([np.cos(ang / 2), np.sin(ang / 2), np.zeros(N), np.zeros(N)], axis=1)
    q = np.tile([0.0, -0.5, 0.0, 1.2, 0.0, 0.6, 0.0], (N, 1)) if joints is None else joints
    return Trajectory(
        f"{task.task_id}/{i}",
        task.task_id,
        task.arm,
        q,
        t * 4.0,
        np.concatenate([pos, quat], axis=1),
        "synthetic",
        i,
    )


def endpoints(task, lift=0.1):
    a, b = np.array(task.start.position), np.array(task.goal.position)
    return a, b, (a + b) / 2 + [0, 0, lift]


@pytest.fixture
def expert():
    return ExpertUser(use_fk=False)


def test_sharp_item_far_from_person_is_better(expert):
    task = TASKS["h01-knife"]
    a, b, mid = endpoints(task)
    person = np.array(task.person.position[:2])
    toward = mid.copy()
    toward[:2] += 0.45 * (person - mid[:2]) / np.linalg.norm(person - mid[:2])
    away = mid.copy()
    away[0] -= 0.15
    s = expert.score_trajectories(
        task, [path_traj(task, [a, toward, b]), path_traj(task, [a, away, b], i=1)]
    )
    assert s[1] > s[0]
    c = expert.costs(task, [path_traj(task, [a, toward, b])])[0]
    assert c[TERMS.index("person")] > 0


def test_fragile_item_upright_and_low(expert):
    task = TASKS["e01-eggs"]  # egg carton
    a, b, mid = endpoints(task, lift=0.12)
    flat = path_traj(task, [a, mid, b])
    tilted = path_traj(task, [a, mid, b], tilt=0.8, i=1)
    high = path_traj(task, [a, mid + [0, 0, 0.4], b], i=2)
    s = expert.score_trajectories(task, [flat, tilted, high])
    assert s[0] > s[1]
    c = expert.costs(task, [flat, tilted, high])
    h, t = TERMS.index("height"), TERMS.index("tilt")
    assert c[2, h] > c[0, h] + 0.3 and c[1, t] > c[0, t] + 0.3
    # the cereal box (manipulation, no attributes) hardly minds the same tilt
    cereal = TASKS["m01-cereal"]
    ca, cb, cm = endpoints(cereal, lift=0.3)
    sc = expert.score_trajectories(
        cereal, [path_traj(cereal, [ca, cm, cb]), path_traj(cereal, [ca, cm, cb], tilt=0.8, i=1)]
    )
    assert (s[0] - s[1]) > 5 * abs(sc[0] - sc[1])


def test_heavy_over_fragile_and_liquid_near_electronics(expert):
    task = TASKS["e03-milk"]  # heavy liquid jug; laptop and egg carton on the counter
    a, b, _ = endpoints(task)
    eggs = next(o for o in task.objects if o.name == "egg carton")
    laptop = next(o for o in task.objects if o.name == "laptop")
    top = eggs.pose.position[2] + eggs.shape.half_height + task.item.shape.half_height + 0.08
    over_eggs = path_traj(task, [a, [*eggs.pose.position[:2], top], b])
    c_over = expert.costs(task, [over_eggs])[0]
    assert c_over[TERMS.index("heavy_fragile")] > 0.5
    ltop = laptop.pose.position[2] + laptop.shape.half_height + task.item.shape.half_height + 0.05
    over_laptop = path_traj(task, [a, [*laptop.pose.position[:2], ltop], b], i=1)
    c_lap = expert.costs(task, [over_laptop])[0]
    assert c_lap[TERMS.index("liquid_electronic")] > c_over[TERMS.index("liquid_electronic")] * 0.5
    assert c_lap[TERMS.index("liquid_electronic")] > 1.0
    # a dry item is not judged on electronics at all
    dry = TASKS["m01-cereal"]
    assert (
        expert.costs(
            dry, [path_traj(dry, [np.array(dry.start.position), np.array(dry.goal.position)])]
        )[0][TERMS.index("liquid_electronic")]
        == 0
    )


def test_ups_and_downs_are_penalised(expert):
    task = TASKS["m02-tomatoes"]
    a, b, mid = endpoints(task, lift=0.15)
    one_hump = path_traj(task, [a, mid, b])
    q1, q3 = a + (b - a) * 0.25 + [0, 0, 0.15], a + (b - a) * 0.75 + [0, 0, 0.15]
    bumpy = path_traj(task, [a, q1, mid - [0, 0, 0.1], q3, b], i=1)
    c = expert.costs(task, [one_hump, bumpy])
    k = TERMS.index("smooth")
    assert c[1, k] > c[0, k] + 0.3
    assert c[0, k] == pytest.approx(0.0, abs=0.05)


def test_contorted_arm_near_joint_limits(expert):
    task = TASKS["m01-cereal"]
    a, b, mid = endpoints(task, lift=0.2)
    q = np.tile([0.0, -0.5, 0.0, 1.2, 0.0, 0.6, 0.0], (N, 1))
    q_bad = q.copy()
    q_bad[N // 2 - 3 : N // 2 + 3, 3] = 2.6  # elbow at its limit
    c = expert.costs(
        task, [path_traj(task, [a, mid, b]), path_traj(task, [a, mid, b], i=1, joints=q_bad)]
    )
    assert c[1, TERMS.index("arm")] > c[0, TERMS.index("arm")] + 0.5


def test_personas_disagree_and_expert_ignores_phi():
    assert len(PERSONAS) >= 5 and "default" in PERSONAS
    rng = np.random.default_rng(0)
    rankings = {}
    for tid in ("m04-bread", "e05-coffee", "h03-soup"):
        cs = synthetic_candidate_set(TASKS[tid], 30, rng)
        for name in PERSONAS:
            s = ExpertUser(name, use_fk=False).score(cs)
            rankings.setdefault(name, []).append(np.argsort(-s))
        cs2 = CandidateSet(
            task=cs.task,
            trajectory_ids=cs.trajectory_ids,
            phi=rng.standard_normal(cs.phi.shape),
            trajectories=cs.trajectories,
        )
        assert np.array_equal(
            ExpertUser(use_fk=False).score(cs), ExpertUser(use_fk=False).score(cs2)
        )
    names = list(PERSONAS)
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            same = all(
                np.array_equal(x[:5], y[:5])
                for x, y in zip(rankings[names[i]], rankings[names[j]], strict=True)
            )
            assert not same, (names[i], names[j])
    with pytest.raises(ConfigError):
        get_persona("reckless")
    with pytest.raises(ConfigError):
        Persona("bad", {"nonsense": 1.0})
    with pytest.raises(ConfigError):
        ExpertUser(use_fk=False).score(
            CandidateSet(task=cs.task, trajectory_ids=cs.trajectory_ids, phi=cs.phi)
        )


def test_linear_user_is_seeded_and_linear():
    a, b, c = LinearUser(seed=3), LinearUser(seed=3), LinearUser(seed=4)
    assert np.array_equal(a.w_, b.w_) and not np.array_equal(a.w_, c.w_)
    assert a.norm_w_ == pytest.approx(1.0) and a.seed_ == 3
    w = np.arange(219.0)
    lu = LinearUser(w=w)
    assert lu.norm_w_ == pytest.approx(np.linalg.norm(w)) and lu.seed_ is None
    cs = synthetic_candidate_set(TASKS["m03-soda"], 6, np.random.default_rng(1))
    assert np.allclose(lu.score(cs), cs.phi @ w)
    assert np.allclose(lu.score_trajectories(cs.task, cs.trajectories, cs.phi), cs.phi @ w)
    with pytest.raises(ConfigError):
        LinearUser(w=np.ones(5))
    assert isinstance(make_user("linear", seed=2), LinearUser)
    assert make_user("expert", persona="smooth", use_fk=False).persona.name == "smooth"
    with pytest.raises(ConfigError):
        make_user("oracle")


def _sim_sets():
    from coactive.simulation.features import featurize
    from coactive.simulation.planner import sample_candidates

    out = []
    for tid in ("m01-cereal", "e01-eggs", "e03-milk", "h01-knife"):
        task = TASKS[tid]
        trajs = sample_candidates(task, 20, seed=0)
        fs = featurize(task, trajs)
        out.append(
            CandidateSet(
                task=task,
                trajectory_ids=tuple(fs.trajectory_ids),
                phi=fs.phi,
                trajectories=tuple(trajs),
            )
        )
    return out


@pytest.fixture(scope="module")
def sim_sets():
    return _sim_sets()


PER_TASK_LINEARITY = 140
"""Candidates per base task for the linearity test: 16 x 140 = 2240, over ten per dimension."""


@pytest.fixture(scope="module")
def many_sets():
    """Hand-made trajectories of every base task (random humps, detours, tilts, wiggles and
    joint paths: :func:`synthetic_candidate_set`) with the project's real features."""
    from coactive.simulation.features import featurize

    rng = np.random.default_rng(0)
    out = []
    for task in BASE_TASKS:
        cs = synthetic_candidate_set(task, PER_TASK_LINEARITY, rng)
        fs = featurize(task, cs.trajectories)
        out.append(CandidateSet(task=task, trajectory_ids=tuple(fs.trajectory_ids), phi=fs.phi,
                                trajectories=cs.trajectories))
    return out


def linear_fit_r2(model, sets) -> float:
    """Out-of-sample R^2 (5-fold CV) of a ridge fit of s* on phi, pooled over the sets, with
    phi and s* centred per task (a task's offset is not a preference: ratings are relative to
    the task) and each phi dimension scaled to unit spread. An exactly linear user scores 1."""
    from sklearn.linear_model import RidgeCV
    from sklearn.model_selection import KFold, cross_val_predict
    from threadpoolctl import threadpool_limits

    x = np.concatenate([cs.phi - cs.phi.mean(axis=0) for cs in sets])
    y = np.concatenate([(s := model.score(cs)) - s.mean() for cs in sets])
    sd = x.std(axis=0)
    x, y = x / np.where(sd > 1e-9, sd, 1.0), y / y.std()
    # one BLAS thread: on a loaded two-core machine OpenBLAS's threads made this 10x slower
    with threadpool_limits(1):
        pred = cross_val_predict(RidgeCV(alphas=np.logspace(-4, 3, 15)), x, y,
                                 cv=KFold(5, shuffle=True, random_state=0))
    return float(1 - np.sum((y - pred) ** 2) / np.sum((y - y.mean()) ** 2))


LINEARITY_LIMIT = 0.9


@pytest.mark.sim
def test_expert_is_not_linear_in_phi(many_sets):
    """The benchmark is not circular: a linear fit of the expert's scores on phi, over 16 tasks
    x 140 trajectories (10 samples per dimension of phi), explains at most 90% of their variance
    out of sample, while the same fit of an exactly linear user (the positive control) explains
    more than that, for the default persona and the user-study ones. Measured before the
    user-study personas were rewritten: 0.65 (default), 0.68 (cautious), 0.77 (smooth); the
    linear user 1.000 for seeds 0-4. (Scores standardised per task instead of
    centred would push even the linear user below 0.9 for some seeds: its per-task scale is not
    linear in phi.)"""
    n = sum(cs.n for cs in many_sets)
    assert n >= 10 * PHI_DIM
    for seed in (0, 2):
        r2 = linear_fit_r2(LinearUser(seed=seed), many_sets)
        assert r2 > LINEARITY_LIMIT, ("the linear control", seed, r2)
    for persona in ("default", *USER_STUDY):
        r2 = linear_fit_r2(ExpertUser(persona), many_sets)
        assert r2 < LINEARITY_LIMIT, (persona, r2)


@pytest.mark.sim
def test_expert_fk_term_runs_on_planned_trajectories(sim_sets):
    cs = sim_sets[0]
    with_fk = ExpertUser().costs(cs.task, cs.trajectories)
    without = ExpertUser(use_fk=False).costs(cs.task, cs.trajectories)
    k = TERMS.index("arm")
    assert np.all(with_fk[:, k] >= without[:, k])
    others = [i for i in range(len(TERMS)) if i != k]
    assert np.array_equal(with_fk[:, others], without[:, others])
    assert np.all(np.isfinite(ExpertUser().score(cs)))
