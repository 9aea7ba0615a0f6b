import numpy as np
import pytest

from coactive.learners import TPP
from coactive.learners.metrics import average_regret, regret
from coactive.simulation.feature_layout import FEATURE_GROUPS, PHI_DIM

from .conftest import random_sets


def test_update_is_the_papers_rule(candidate_sets, rng):
    cs = candidate_sets[0]
    for features in ("all", "robot-arm", "object-object"):
        sl = slice(0, PHI_DIM) if features == "all" else FEATURE_GROUPS[features]
        t = TPP(features=features)
        w = np.zeros(sl.stop - sl.start)
        for _ in range(5):
            shown = int(t.rank(cs)[0])
            fb = rng.normal(size=PHI_DIM)
            t.update(cs, shown, fb)
            w = w + (fb[sl] - cs.phi[shown, sl])
            np.testing.assert_array_equal(t.w_, w)
            np.testing.assert_allclose(t.score(cs), cs.phi[:, sl] @ w)
        assert t.n_updates_ == 5


def test_zero_weights_rank_in_candidate_order(candidate_sets):
    cs = candidate_sets[1]
    assert TPP().rank(cs).tolist() == list(range(cs.n))


def test_initial_weights_are_copied_and_sliced(candidate_sets):
    w0 = np.arange(PHI_DIM, dtype=float)
    t = TPP(features="robot-arm", initial_weights=w0)
    assert t.name == "tpp:robot-arm-pretrained"
    t.update(candidate_sets[0], 0, candidate_sets[0].phi[1])
    np.testing.assert_array_equal(w0, np.arange(PHI_DIM))  # the parameter is untouched
    sl = FEATURE_GROUPS["robot-arm"]
    np.testing.assert_allclose(
        t.w_, w0[sl] + candidate_sets[0].phi[1, sl] - candidate_sets[0].phi[0, sl]
    )


def test_fit_feedback_replays_history(candidate_sets):
    hist = [(cs, 0, cs.phi[2]) for cs in candidate_sets]
    a = TPP().fit_feedback(hist)
    b = TPP()
    for cs, shown, fb in hist:
        b.update(cs, shown, fb)
    np.testing.assert_array_equal(a.w_, b.w_)
    assert a.name == "tpp-pretrained" and b.name == "tpp"


def _linear_user_run(seed: int, rounds: int) -> np.ndarray:
    """A tiny linear user: s* = w*.phi, feedback = the best candidate (alpha = 1, no noise)."""
    rng = np.random.default_rng(seed)
    w_star = rng.normal(size=PHI_DIM)
    sets = random_sets(rng, n_sets=40, n_candidates=20)
    tpp, regrets = TPP(), []
    for _ in range(rounds):
        cs = sets[int(rng.integers(len(sets)))]
        s = cs.phi @ w_star
        shown = int(tpp.rank(cs)[0])
        regrets.append(regret(s, shown))
        tpp.update(cs, shown, cs.phi[int(np.argmax(s))])
    return average_regret(regrets)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_regret_falls_with_rounds_for_a_linear_user(seed):
    reg = _linear_user_run(seed, rounds=200)
    # REG_200 / REG_10, measured over seeds 0-49: TPP 0.16-0.48 (median 0.25; seed 2 gives
    # 0.48); a ranker that learns nothing (weights never updated) 0.74-1.59, and TPP with its
    # update's sign flipped 0.86-1.76 (their regret is stationary: the sets are drawn i.i.d.).
    # 0.6 sits between the two groups, 0.12 above TPP's worst seed and 0.14 below the
    # non-learners' best.
    assert reg[199] < 0.6 * reg[9]
    assert reg[199] < reg[99] < reg[49]


@pytest.mark.parametrize("features", ["all", "robot-arm"])
def test_moved_scores_equal_recomputed_ones(candidate_sets, rng, features):
    """The incrementally moved scores (Gram columns for in-set feedback, a matvec for zero-G
    feedback, a resync every RESYNC_EVERY updates) stay equal to phi @ w_ while updates hop
    between sets; a pickled copy scores the same."""
    import pickle

    from coactive.learners.tpp import RESYNC_EVERY

    sl = FEATURE_GROUPS.get(features, slice(0, PHI_DIM))
    tpp = TPP(features=features)
    a, b = candidate_sets[0], candidate_sets[1]
    for t in range(RESYNC_EVERY + 40):
        cs = a if (t // 7) % 3 else b
        shown = int(tpp.rank(cs)[0])
        if t % 5 == 0:  # a zero-G edit: a trajectory outside the set
            fb = cs.phi[int(rng.integers(cs.n))] + rng.normal(scale=0.1, size=PHI_DIM)
        else:
            fb = cs.phi[int(rng.integers(cs.n))]
        tpp.update(cs, shown, fb)
        for s in (a, b):
            np.testing.assert_allclose(tpp.score(s), s.phi[:, sl] @ tpp.w_, rtol=1e-9,
                                       atol=1e-9 * (1 + np.abs(tpp.w_).sum()))
    copy = pickle.loads(pickle.dumps(tpp))
    np.testing.assert_allclose(copy.score(a), tpp.score(a), rtol=1e-9, atol=1e-9)
