import numpy as np
import pytest
from scipy.optimize import minimize

from coactive.errors import ConfigError
from coactive.learners import MMPOnline
from coactive.learners.mmp import C_GRID
from coactive.simulation.feature_layout import FEATURE_GROUPS, PHI_DIM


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


def test_solves_the_structural_svm(candidate_sets, rng):
    C, group = 0.5, "object-environment"
    sl = FEATURE_GROUPS[group]
    m = MMPOnline(C=C, features=group, max_passes=5000, tol=1e-10)
    examples = []
    for cs, shown, fb in _feedback_script(candidate_sets, rng):
        m.update(cs, shown, fb)
        examples.append((cs.phi[:, sl], fb[sl]))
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


def test_rejects_bad_C(candidate_sets):
    with pytest.raises(ConfigError):
        MMPOnline(C=-1).update(candidate_sets[0], 0, candidate_sets[0].phi[1])
