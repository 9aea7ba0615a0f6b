"""MMP-online: both solvers against scipy's QP and each other, the duality gap, warm starts,
determinism, and the constraint sets of the ablation (all candidates, the top-k, the shown)."""

import copy

import numpy as np
import pytest
from scipy.optimize import minimize

from coactive.errors import ConfigError
from coactive.learners import MMPOnline, check_learner
from coactive.learners.mmp import C_GRID, CONSTRAINTS
from coactive.simulation.feature_layout import FEATURE_GROUPS, PHI_DIM
from tests.learners.conftest import random_sets

SOLVERS = ("bcfw", "working-set")


def _feedback_script(candidate_sets, rng):
    """Re-rank feedback on two sets and a zero-G-like edit (not a candidate) on the third."""
    out = []
    for t, cs in enumerate(candidate_sets[:3]):
        fb = cs.phi[2].copy() if t != 1 else cs.phi[1] + rng.normal(scale=0.3, size=PHI_DIM)
        out.append((cs, 0, fb))
    return out


def _reference_solve(examples, C, d):
    """The structural SVM's primal QP over (w, xi), solved by scipy's SLSQP."""
    k = len(examples)
    cons = [{"type": "ineq", "fun": lambda z: z[d:]}]
    for i, (Y, yb) in enumerate(examples):
        psi = yb[None] - Y
        delta = np.linalg.norm(psi, axis=1)
        cons.append(
            {
                "type": "ineq",
                "fun": lambda z, psi=psi, delta=delta, i=i: psi @ z[:d] + z[d + i] - delta,
            }
        )
    res = minimize(
        lambda z: 0.5 * z[:d] @ z[:d] + C * z[d:].sum(),
        np.zeros(d + k),
        constraints=cons,
        method="SLSQP",
        options={"ftol": 1e-12, "maxiter": 2000},
    )
    assert res.success
    return res



def _labels_seen(m: MMPOnline, cs, shown: int) -> np.ndarray:
    """The candidates a feedback's constraints are against, worked out here from the option
    (not read back from the learner): all, the learner's top k before it learns, or the shown."""
    if m.constraints == "all":
        return np.arange(cs.n)
    if m.constraints == "shown":
        return np.array([shown])
    top = list(np.argsort(-m.score(cs), kind="stable")[: m.top_k])
    return np.array(top if shown in top else [*top, shown])


@pytest.mark.parametrize("constraints", CONSTRAINTS)
@pytest.mark.parametrize("solver", SOLVERS)
def test_solves_the_structural_svm(solver, constraints, candidate_sets, rng):
    C, group = 0.5, "object-environment"
    sl = FEATURE_GROUPS[group]
    m = MMPOnline(
        C=C, features=group, max_passes=None, tol=1e-10, solver=solver,
        constraints=constraints, top_k=3,
    )
    examples = []
    for cs, shown, fb in _feedback_script(candidate_sets, rng):
        Y = cs.phi[_labels_seen(m, cs, shown)][:, sl]
        m.update(cs, shown, fb)
        examples.append((Y, fb[sl]))
    ref = _reference_solve(examples, C, sl.stop - sl.start)
    d = sl.stop - sl.start
    assert m.primal_ == pytest.approx(ref.fun, rel=1e-6)
    np.testing.assert_allclose(m.w_, ref.x[:d], rtol=1e-4, atol=1e-5)
    assert 0.0 <= m.duality_gap_ < 1e-6
    # Every margin constraint holds with the solver's own slacks.
    xi = m.slacks()
    for (Y, yb), x in zip(examples, xi, strict=True):
        psi = yb[None] - Y
        assert np.all(psi @ m.w_ + x >= np.linalg.norm(psi, axis=1) - 1e-9)


def _stream(rng, n_rounds: int, n_sets: int = 12, n_candidates: int = 25):
    """Feedback on random sets from a hidden linear user, with a zero-G-like edit every third."""
    sets = random_sets(rng, n_sets, n_candidates)
    w_star = rng.normal(size=PHI_DIM)
    out = []
    for t in range(n_rounds):
        cs = sets[t % n_sets]
        fb = cs.phi[int(np.argmax(cs.phi @ w_star + rng.normal(scale=2.0, size=cs.n)))]
        if t % 3 == 2:
            fb = fb + rng.normal(scale=0.3, size=PHI_DIM)
        out.append((cs, fb))
    return out


def _run(m: MMPOnline, stream) -> MMPOnline:
    for cs, fb in stream:
        m.update(cs, int(m.rank(cs)[0]), fb)
    return m


def _primal_dual(m: MMPOnline) -> tuple[float, float]:
    """The primal and dual recomputed here from the learner's examples and dual weights, after
    checking that the weights are on their simplices and that w - w0 = C sum alpha psi."""
    C, v = float(m.C), m.w_ - m.w0_
    primal = 0.5 * v @ v + C * m.slacks().sum()
    dual = -0.5 * v @ v
    v_dual = np.zeros_like(v)
    for b in m.blocks_:
        assert b.alpha.min() >= 0.0 and b.alpha.sum() == pytest.approx(1.0, abs=1e-9)
        dual += C * b.alpha @ b.loss
        v_dual += C * b.alpha @ b.psi
    np.testing.assert_allclose(v, v_dual, atol=1e-8 * max(1.0, np.abs(v).max()))
    return primal, dual


@pytest.mark.parametrize("solver", SOLVERS)
def test_uncapped_solve_reaches_the_tolerance(solver, rng):
    tol = 1e-4
    m = MMPOnline(C=1.0, max_passes=None, tol=tol, solver=solver)
    for cs, fb in _stream(rng, 30):
        m.update(cs, int(m.rank(cs)[0]), fb)
        # Every round, not only the last, is solved to the tolerance, and the gap reported is
        # the one recomputed from the learner's own examples and dual weights.
        primal, dual = _primal_dual(m)
        assert m.primal_ == pytest.approx(primal, rel=1e-9)
        assert m.duality_gap_ == pytest.approx(primal - dual, rel=1e-6, abs=1e-9)
        assert 0.0 <= m.duality_gap_ <= tol * m.primal_


def _cold(stream, **params) -> MMPOnline:
    """One solve of all the examples of ``stream`` from scratch."""
    m = MMPOnline(**params)
    for cs, fb in stream[:-1]:
        m._add_example(cs, 0, fb)  # with constraints="all" the shown index plays no part
    return m.update(stream[-1][0], 0, stream[-1][1])


def test_working_set_agrees_with_the_reference(rng):
    """Both solvers to a gap of 1e-6 of the primal: the primals agree within the gaps, and the
    weights within what the gaps allow (the primal is 1-strongly convex in w, so a gap g puts w
    within sqrt(2 g) of the optimum)."""
    stream = _stream(rng, 30)
    ref = _cold(stream, C=1.0, max_passes=None, tol=1e-6)
    new = _cold(stream, C=1.0, max_passes=None, tol=1e-6, solver="working-set")
    assert new.passes_ >= 1 and new.inner_passes_ >= 1 and ref.inner_passes_ == 0
    assert abs(new.primal_ - ref.primal_) <= max(new.duality_gap_, ref.duality_gap_)
    bound = np.sqrt(2 * new.duality_gap_) + np.sqrt(2 * ref.duality_gap_)
    assert np.linalg.norm(new.w_ - ref.w_) <= bound
    assert bound < 1e-2 * np.linalg.norm(ref.w_)  # and that bound says something


@pytest.mark.parametrize("solver", SOLVERS)
def test_warm_start_gives_the_cold_optimum(solver, rng):
    """Solving round after round from the previous round's state gives the optimum that one
    solve of all the examples from scratch gives."""
    stream = _stream(rng, 25)
    kw = dict(C=2.0, max_passes=None, tol=1e-9, solver=solver)
    warm = _run(MMPOnline(**kw), stream)
    cold = _cold(stream, **kw)
    assert cold.n_updates_ == warm.n_updates_
    assert abs(warm.primal_ - cold.primal_) <= max(warm.duality_gap_, cold.duality_gap_)
    bound = np.sqrt(2 * warm.duality_gap_) + np.sqrt(2 * cold.duality_gap_)
    assert np.linalg.norm(warm.w_ - cold.w_) <= bound < 1e-3 * np.linalg.norm(cold.w_)


@pytest.mark.parametrize("solver", SOLVERS)
def test_solves_are_deterministic(solver, rng):
    stream = _stream(rng, 20)
    runs = [
        _run(MMPOnline(solver=solver, max_passes=None, tol=1e-5), stream),
        _run(MMPOnline(solver=solver, max_passes=None, tol=1e-5), stream),
        _run(copy.deepcopy(MMPOnline(solver=solver, max_passes=None, tol=1e-5)), stream),
    ]
    for other in runs[1:]:
        assert np.array_equal(runs[0].w_, other.w_) and runs[0].primal_ == other.primal_
        assert (runs[0].passes_, runs[0].inner_passes_) == (other.passes_, other.inner_passes_)


@pytest.mark.parametrize(
    "params",
    [
        {"solver": "working-set"},
        {"solver": "working-set", "max_passes": None},
        {"max_passes": None},
        {"constraints": "shown"},
        {"constraints": "top-k", "top_k": 2},
        {"constraints": "top-k", "solver": "working-set"},
    ],
)
def test_every_option_passes_the_contract(params, candidate_sets, rng):
    check_learner(lambda: MMPOnline(**params), candidate_sets, rng)


def test_working_set_pass_cap(rng):
    m = _run(MMPOnline(solver="working-set", max_passes=2, tol=0.0), _stream(rng, 15))
    assert 1 <= m.passes_ <= 2 and m.duality_gap_ > 0.0
    primal, dual = _primal_dual(m)  # capped, the gap reported is still the exact one
    assert m.duality_gap_ == pytest.approx(primal - dual, rel=1e-6)


def test_constraint_sets_pick_their_labels(rng):
    """Each block holds the chosen candidates and then ybar: the shown one only; the learner's
    top k at update time, with the shown one added when it is not among them; or all."""
    (cs,) = random_sets(rng, 1, 12)
    fb = cs.phi[4] + 0.1
    for constraints, shown, want in (("all", 0, np.arange(12)), ("shown", 5, np.array([5]))):
        m = MMPOnline(constraints=constraints, top_k=3).update(cs, shown, fb)
        np.testing.assert_array_equal(m.blocks_.block(0).psi[:-1], fb - cs.phi[want])
    m = MMPOnline(constraints="top-k", top_k=3).update(cs, 0, fb)
    # Before any feedback the weights are 0: every score ties, the ranking is the planner's.
    np.testing.assert_array_equal(m.blocks_.block(0).psi[:-1], fb - cs.phi[[0, 1, 2]])
    top = np.argsort(-m.score(cs), kind="stable")
    outside = int(top[-1])
    m.update(cs, outside, fb)  # shown below the top 3: the top 3 and the shown one
    np.testing.assert_array_equal(m.blocks_.block(1).psi[:-1], fb - cs.phi[[*top[:3], outside]])
    assert [len(b.loss) for b in m.blocks_] == [4, 5]
    np.testing.assert_array_equal(m.blocks_.block(1).psi[-1], 0.0)


def test_fewer_constraints_relax_the_problem(rng):
    """Constraints against a subset of the labels relax the problem, so on the same feedback
    (and the same shown trajectories) the optimum can only fall: shown <= top-k <= all."""
    stream = _stream(rng, 20)
    shown = [int(np.argmax(cs.phi @ rng.normal(size=PHI_DIM))) for cs, _ in stream]
    bounds = {}
    for constraints in ("shown", "top-k", "all"):
        m = MMPOnline(max_passes=None, tol=1e-8, solver="working-set", constraints=constraints)
        for (cs, fb), s in zip(stream, shown, strict=True):
            m._add_example(cs, s, fb)
        m._solve()
        bounds[constraints] = (m.primal_ - m.duality_gap_, m.primal_)  # the optimum is inside
    assert bounds["shown"][1] <= bounds["top-k"][0] + 1e-9
    assert bounds["top-k"][1] <= bounds["all"][0] + 1e-9
    assert bounds["shown"][1] < 0.9 * bounds["all"][0]  # and it does relax


def test_warm_start_keeps_old_examples_and_limits_passes(candidate_sets, rng):
    m = MMPOnline(C=1.0, max_passes=3)
    for cs, shown, fb in _feedback_script(candidate_sets, rng):
        m.update(cs, shown, fb)
        assert m.passes_ <= 3
    assert m.n_updates_ == 3 and len(m.blocks_) == 3
    # Each block's dual weights stay on the simplex.
    for b in m.blocks_:
        assert b.alpha.min() >= 0 and b.alpha.sum() == pytest.approx(1.0)
        np.testing.assert_allclose(b.v, m.C * b.alpha @ b.psi, atol=1e-10)


def test_initial_weights_are_the_prior(candidate_sets, rng):
    w0 = rng.normal(size=PHI_DIM)
    m = MMPOnline(initial_weights=w0)
    assert m.name == "mmp-online-pretrained"
    np.testing.assert_allclose(m.score(candidate_sets[0]), candidate_sets[0].phi @ w0)
    # A huge-margin prior already satisfies the constraints: feedback keeps w at w0.
    cs = candidate_sets[0]
    best = int(np.argmax(cs.phi @ w0))
    strong = MMPOnline(initial_weights=1e3 * w0).update(cs, 0, cs.phi[best])
    np.testing.assert_allclose(strong.w_, 1e3 * w0)


def test_select_C_in_hindsight():
    best, table = MMPOnline.select_C_in_hindsight(
        [0.1, 1, 10, 100], lambda c: -abs(np.log10(c) - 1)
    )
    assert best == 10.0 and set(table) == {0.1, 1.0, 10.0, 100.0}
    best, table = MMPOnline.select_C_in_hindsight(None, lambda c: 1.0)  # ties: the smallest C
    assert best == min(C_GRID) and len(table) == len(C_GRID)
    with pytest.raises(ConfigError):
        MMPOnline.select_C_in_hindsight([0.0], lambda c: 0.0)


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"C": -1}, "C must be"),
        ({"max_passes": 0}, "max_passes"),
        ({"max_passes": 2.5}, "max_passes"),
        ({"max_passes": None, "tol": 0.0}, "tol must be > 0"),
        ({"tol": -1e-3}, "tol"),
        ({"solver": "cvxopt"}, "solver must be one of"),
        ({"constraints": "some"}, "constraints must be one of"),
        ({"constraints": "top-k", "top_k": 0}, "top_k"),
    ],
)
def test_rejects_bad_hyper_parameters(params, match, candidate_sets):
    m = MMPOnline(**params)  # stored as given (scikit-learn): checked when data arrives
    with pytest.raises(ConfigError, match=match):
        m.update(candidate_sets[0], 0, candidate_sets[0].phi[1])
