"""The personas: described, unchanged where they must be, and disagreeing the way people do.

Three claims: the paper's expert (``default``) scores exactly as before the user-study personas
were rewritten (reference values below were computed with the code of commit 6d2ab82 on the
same fixed trajectories); each user-study persona holds its stated preference where it
conflicts with another's (hand-built routes); and, measured without a learner by
:func:`coactive.labeling.personas.persona_agreement`, the five disagree (median pairwise rank
correlation at most 0.6 on a seeded synthetic candidate pool).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.stats import kendalltau, spearmanr

from coactive.errors import ConfigError
from coactive.labeling.checks import synthetic_candidate_set
from coactive.labeling.personas import PersonaAgreement, describe_personas, persona_agreement
from coactive.labeling.preferences import (
    OPT_IN_TERMS,
    PERSONAS,
    TERMS,
    USER_STUDY,
    ExpertUser,
    Persona,
)
from coactive.simulation.catalogue import BASE_TASKS
from coactive.simulation.trajectory import Trajectory

TASKS = {t.task_id: t for t in BASE_TASKS}

# Baxter's joint limits, written out so that these fixed trajectories never move with the code.
_LO = np.array([-1.70167993878, -2.147, -3.05417993878, -0.05, -3.059, -1.57079632679, -3.059])
_HI = np.array([1.70167993878, 1.047, 3.05417993878, 2.618, 3.059, 2.094, 3.059])


def fixed_trajectories(task, n=5, seed=11):
    """``n`` seeded geometric trajectories (humps, detours, tilts, wiggles, joint bumps)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, 32)
    start, goal = np.array(task.start.position), np.array(task.goal.position)
    bump = np.sin(np.pi * t)
    out = []
    for i in range(n):
        pos = start[None] + t[:, None] * (goal - start)[None]
        pos[:, 0] += rng.uniform(-0.4, 0.4) * bump
        pos[:, 2] += rng.uniform(0.0, 0.45) * bump + rng.uniform(0.0, 0.08) * np.sin(6 * np.pi * t)
        ang = rng.uniform(0.0, 1.2) * bump
        quat = np.stack([np.cos(ang / 2), np.sin(ang / 2), 0 * t, 0 * t], axis=1)
        u = np.clip(
            rng.uniform(0.1, 0.9, 7)[None] + rng.uniform(-0.3, 0.3, 7)[None] * bump[:, None],
            0.0,
            1.0,
        )
        out.append(
            Trajectory(
                f"{task.task_id}/fx{i}",
                task.task_id,
                task.arm,
                _LO + u * (_HI - _LO),
                t * rng.uniform(3.0, 6.0),
                np.concatenate([pos, quat], axis=1),
                "synthetic",
                i,
            )
        )
    return out


# (task, use_fk, gamma) -> the default persona's scores with the code of commit 6d2ab82
REFERENCE = {
    ("m04-bread", False, 1.0): [-7.941500628937908, -2.1026817051733135, -0.5073044244789613,
                                -7.647583706865829, -2.112484500939254],
    ("m04-bread", False, 0.9): [-5.344205285317984, -1.0980409684268444, -0.46974119942052817,
                                -5.424821034554083, -0.6496473017439173],
    ("m04-bread", True, 1.0): [-7.941500628937908, -2.3975785595429655, -1.4096397677794195,
                               -7.964096952921908, -2.429396257091536],
    ("e03-milk", False, 1.0): [-8.559591382744662, -7.956652316866779, -8.105061145786074,
                               -16.93115561862283, -5.592617401121495],
    ("e03-milk", False, 0.9): [-6.667165366032826, -4.356640008787894, -5.319704827918835,
                               -10.979072214242759, -3.9190992419716313],
    ("e03-milk", True, 1.0): [-8.559591382744662, -8.140962850847812, -8.66902073534886,
                              -17.12897639740788, -5.790687248716671],
    ("h01-knife", False, 1.0): [-5.3639754044862356, -4.545047493313057, -14.492141461613162,
                                -6.042744014762534, -3.695571734122703],
    ("h01-knife", True, 1.0): [-5.3639754044862356, -4.72935802729409, -15.056101051175949,
                               -6.240564793547583, -3.8936415817178793],
    ("h05-kettle", False, 1.0): [-6.404365653124746, -7.02848061487949, -12.297145338993863,
                                 -7.052036589817592, -4.991771884767453],
    ("h05-kettle", False, 0.9): [-5.1813508211271895, -3.238802683235549, -6.0554492300142595,
                                 -5.244099218320832, -2.744741027309725],
    ("h05-kettle", True, 1.0): [-6.404365653124746, -7.212791148860522, -12.86110492855665,
                                -7.249857368602641, -5.18984173236263],
    # a plain item (the cereal box) in the knife's scene, next to the customer
    ("h01-knife+cereal", False, 1.0): [-4.404252900934316, -0.5316417264672587,
                                       -1.6982276840495927, -7.0249960427546805,
                                       -0.8680904969905836],
}


def _task(key: str):
    tid, _, item = key.partition("+")
    task = TASKS[tid]
    if item:
        task = dataclasses.replace(task, item=next(t.item for t in BASE_TASKS
                                                    if t.item.name.startswith(item)))
    return task


def _check_reference(use_fk: bool) -> None:
    for (tid, fk, gamma), want in REFERENCE.items():
        if fk != use_fk:
            continue
        task = _task(tid)
        got = ExpertUser("default", use_fk=fk).score_trajectories(
            task, fixed_trajectories(task), gamma=gamma
        )
        # equal to the last bits on the machine that made them; 1e-12 relative allows for a
        # different BLAS summing the nine terms in another order
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=0, err_msg=f"{tid} gamma={gamma}")


def test_default_persona_scores_as_before():
    _check_reference(use_fk=False)
    d = PERSONAS["default"]
    assert all(d.weight(a, t) == 0.0 for a in ("manipulation", "human") for t in OPT_IN_TERMS)


@pytest.mark.sim
def test_default_persona_scores_as_before_with_fk():
    _check_reference(use_fk=True)


def test_every_persona_is_described():
    for name, p in PERSONAS.items():
        assert len(p.description) >= 60, name
    text = describe_personas()
    for name in USER_STUDY:
        assert f"**{name}**" in text and PERSONAS[name].description in text
    from coactive.reports.presets import USER_STUDY_PERSONAS

    assert tuple(USER_STUDY_PERSONAS) == USER_STUDY


def test_persona_validation():
    with pytest.raises(ConfigError, match="detour_tolerance"):
        Persona("x", detour_tolerance=0.9)
    with pytest.raises(ConfigError, match="plain_item_danger"):
        Persona("x", plain_item_danger=1.5)
    with pytest.raises(ConfigError, match="spill_cost"):
        Persona("x", spill_cost=-1.0)
    assert set(OPT_IN_TERMS) <= set(TERMS)


# ------------------------------------------------------------------- hand-built routes
N = 40


def _path(task, keys, *, tilt=0.0, wiggle=0.0, i=0):
    key = np.asarray(keys, dtype=float)
    s, t = np.linspace(0, 1, len(key)), np.linspace(0, 1, N)
    pos = np.stack([np.interp(t, s, key[:, j]) for j in range(3)], axis=1)
    pos[:, 2] += wiggle * np.sin(6 * np.pi * t) * np.sin(np.pi * t)
    ang = tilt * np.sin(np.pi * t)
    quat = np.stack([np.cos(ang / 2), np.sin(ang / 2), 0 * t, 0 * t], axis=1)
    q = np.tile([0.0, -0.5, 0.0, 1.2, 0.0, 0.6, 0.0], (N, 1))
    return Trajectory(f"{task.task_id}/{i}", task.task_id, task.arm, q, t * 4.0,
                      np.concatenate([pos, quat], axis=1), "synthetic", i)


def routes(task):
    """Over the goods low (4 cm above the tallest) and high (28 cm), round them low on the
    robot's side (x = 0.30) and on the customer's (x = 0.95), and over-low tilted / bumpy."""
    a, b = np.array(task.start.position), np.array(task.goal.position)
    hh = task.item.shape.half_height
    tallest = max(o.pose.position[2] + o.shape.half_height for o in task.objects)
    low = task.counter.top_z + 0.05 + hh

    def over(cl):
        z = tallest + cl + hh
        return [a, [a[0], a[1] - 0.1, z], [b[0], b[1] + 0.1, z], b]

    def around(x):
        return [a, [x, a[1] - 0.15, low], [x, b[1] + 0.15, low], b]

    return {
        "over_low": _path(task, over(0.04)),
        "over_high": _path(task, over(0.28), i=1),
        "near_low": _path(task, around(0.30), i=2),
        "far_low": _path(task, around(0.95), i=3),
        "over_low_tilted": _path(task, over(0.04), tilt=0.6, i=4),
        "over_low_bumpy": _path(task, over(0.04), wiggle=0.06, i=5),
    }


def _scores(persona, task):
    r = routes(task)
    s = ExpertUser(persona, use_fk=False).score_trajectories(task, list(r.values()))
    return dict(zip(r, s, strict=True))


CONFLICT_TASKS = ("m01-cereal", "m04-bread", "e01-eggs", "h01-knife")


@pytest.mark.parametrize("tid", CONFLICT_TASKS)
def test_personas_hold_their_conflicting_preferences(tid):
    """Each persona's stated priority decides where it conflicts with another's."""
    task = TASKS[tid]
    s = {p: _scores(p, task) for p in USER_STUDY}
    # high vs low over the goods: the cautious lifts, the efficient keeps it short
    assert s["cautious"]["over_high"] > s["cautious"]["over_low"]
    assert s["efficient"]["over_low"] > s["efficient"]["over_high"]
    # over the goods vs round them on the robot's side
    assert s["safety-first"]["near_low"] > s["safety-first"]["over_low"]
    assert s["efficient"]["over_low"] > s["efficient"]["near_low"]
    # a 34 degree lean costs the level-minded user far more than the hurried one
    def drop(p, worse):
        return s[p]["over_low"] - s[p][worse]

    assert drop("upright", "over_low_tilted") > 1.0
    assert drop("upright", "over_low_tilted") > 3 * max(drop("efficient", "over_low_tilted"), 0.1)
    # bumps cost the one who watches the motion most
    others = [p for p in USER_STUDY if p != "smooth"]
    assert drop("smooth", "over_low_bumpy") > 1.5 * max(drop(p, "over_low_bumpy") for p in others)


def test_everyone_minds_the_disasters():
    """Plausible people, all of them: a blade swung at the customer and a spilled drink are
    worse for every persona than the same motion done safely."""
    knife = TASKS["h01-knife"]
    for p in USER_STUDY:
        s = _scores(p, knife)
        assert s["far_low"] < min(s["near_low"], s["over_low"]), p
    soda = TASKS["m03-soda"]  # a liquid
    r = routes(soda)
    spilled = _path(soda, [np.array(soda.start.position), np.array(soda.goal.position)], tilt=1.1)
    level = _path(soda, [np.array(soda.start.position), np.array(soda.goal.position)], i=1)
    for p in USER_STUDY:
        s = ExpertUser(p, use_fk=False).score_trajectories(soda, [spilled, level, r["over_low"]])
        assert s[0] < s[1] - 0.5, p


# ------------------------------------------------------------------- agreement measure
@pytest.fixture(scope="module")
def tiny_sets(tmp_path_factory):
    """A tiny dataset of synthetic candidates (as in tests/reports/conftest.py): 3 tasks x 10."""
    from coactive.datasets import Dataset
    from coactive.reports.benchmarks.bench_study import synthetic_dataset

    out = synthetic_dataset(tmp_path_factory.mktemp("personas") / "ds",
                            ("m01-cereal", "e01-eggs", "h01-knife"), per_task=10, seed=7)
    return Dataset(out).candidate_sets(with_trajectories=True)


@pytest.mark.parametrize("method", ["spearman", "kendall"])
def test_agreement_is_the_median_of_per_task_rank_correlations(tiny_sets, method):
    a = persona_agreement(tiny_sets, method=method)
    assert isinstance(a, PersonaAgreement) and a.personas == USER_STUDY
    assert a.task_ids == tuple(cs.task_id for cs in tiny_sets)
    f = spearmanr if method == "spearman" else kendalltau
    scores = {p: [ExpertUser(p).score(cs) for cs in tiny_sets] for p in USER_STUDY}
    for i, pa in enumerate(USER_STUDY):
        for j, pb in enumerate(USER_STUDY):
            want = np.median([f(x, y).statistic for x, y in zip(scores[pa], scores[pb],
                                                                strict=True)])
            differ = np.mean([np.argmax(x) != np.argmax(y)
                              for x, y in zip(scores[pa], scores[pb], strict=True)])
            assert a.correlation[i, j] == pytest.approx(want, abs=1e-12), (pa, pb)
            assert a.best_differ[i, j] == differ
    assert np.allclose(a.correlation, a.correlation.T) and np.all(np.diag(a.correlation) == 1)
    c = a.correlation[np.triu_indices(len(USER_STUDY), 1)]
    assert a.median_pairwise == pytest.approx(float(np.median(c)))
    md = a.to_markdown()
    assert all(p in md for p in USER_STUDY) and "target <= 0.6" in md


def test_identical_personas_agree_fully():
    rng = np.random.default_rng(3)
    sets = [synthetic_candidate_set(TASKS[t], 12, rng) for t in ("m02-tomatoes", "h03-soup")]
    twin = Persona("twin", dict(PERSONAS["cautious"].scale), clearance=0.20, safe_distance=0.7,
                   plain_item_danger=0.5, spill_cost=6.0)
    a = persona_agreement(sets, ["cautious", twin], use_fk=False)
    assert a.correlation[0, 1] == pytest.approx(1.0, abs=1e-12) and a.best_differ[0, 1] == 0.0
    with pytest.raises(ConfigError, match="at least two"):
        persona_agreement(sets, ["cautious"])
    with pytest.raises(ConfigError, match="twice"):
        persona_agreement(sets, ["cautious", "cautious"])
    with pytest.raises(ConfigError, match="method"):
        persona_agreement(sets, method="pearson")
    with pytest.raises(ConfigError, match="at least one"):
        persona_agreement([])


def test_user_study_personas_disagree_like_people():
    """The issue's target, on a seeded synthetic pool (16 tasks x 30 hand-made candidates:
    humps, detours, tilts, wiggles): median pairwise Spearman at most 0.6, every pair's best
    candidates different on at least a quarter of the tasks. (On the paper-scale dataset of
    16 x 80 planned candidates the median is 0.56; see the lead's report.)"""
    rng = np.random.default_rng(0)
    sets = [synthetic_candidate_set(t, 30, rng) for t in BASE_TASKS]
    a = persona_agreement(sets, use_fk=False)
    assert a.median_pairwise <= 0.6, a.to_markdown()
    assert min(d for *_, d in a.pairs()) >= 0.25, a.to_markdown()
