import numpy as np
import pytest

from coactive.errors import ConfigError, ContractError
from coactive.learners import LEARNER_NAMES, TPP, check_learner, make_learner
from coactive.learners.base import Learner
from coactive.learners.baselines import Geometric
from coactive.simulation.feature_layout import PHI_DIM


def _maker(name: str, rng: np.random.Generator):
    kw = {"initial_weights": rng.normal(size=PHI_DIM)} if name.endswith("-pretrained") else {}
    return lambda: make_learner(name, **kw)


@pytest.mark.parametrize("name", LEARNER_NAMES)
def test_every_registered_learner_passes_the_contract(name, candidate_sets, rng):
    check_learner(_maker(name, rng), candidate_sets, rng)
    assert (
        make_learner(
            name, **({"initial_weights": np.zeros(PHI_DIM)} if name.endswith("-pretrained") else {})
        ).name
        == name
    )


def test_pretrained_from_history(candidate_sets):
    hist = [(cs, 0, cs.phi[1]) for cs in candidate_sets]
    for name in ("tpp-pretrained", "mmp-online-pretrained", "tpp:robot-arm-pretrained"):
        learner = make_learner(name, history=hist)
        assert learner.name == name and learner.n_updates_ == len(hist)


def test_registry_errors(candidate_sets):
    with pytest.raises(ConfigError, match="unknown learner"):
        make_learner("tpp:elbows")
    with pytest.raises(ConfigError, match="prior"):
        make_learner("tpp-pretrained")
    with pytest.raises(ConfigError):
        make_learner("tpp", history=[])
    with pytest.raises(ConfigError):
        make_learner("tpp:robot-arm", features="all")


class _Unstable(TPP):
    """Breaks ties in reverse candidate order."""

    def rank(self, cs):
        return np.lexsort((-np.arange(cs.n), -self.score(cs)))


class _Mutating(TPP):
    def update(self, cs, shown, feedback_phi):
        feedback_phi *= 1.0001
        return super().update(cs, shown, feedback_phi)


class _Random(Learner):
    """Consistent within one instance, different between two made alike (fresh entropy)."""

    def __init__(self):
        pass

    def score(self, cs):
        if not hasattr(self, "_seed"):
            self._seed = int(np.random.SeedSequence().entropy % 2**32)
        return np.random.default_rng(self._seed).normal(size=cs.n)


class _KeepsState(TPP):
    def clone(self):
        return self.__class__().__dict__.update(self.__dict__) or self


class _NotSelf(TPP):
    def update(self, cs, shown, feedback_phi):
        super().update(cs, shown, feedback_phi)
        return None


@pytest.mark.parametrize(
    ("cls", "match"),
    [
        (_Unstable, "ties"),
        (_Mutating, "mutated"),
        (_Random, "deterministic"),
        (_KeepsState, "clone"),
        (_NotSelf, "return self"),
    ],
)
def test_checker_catches_broken_learners(cls, match, candidate_sets, rng):
    with pytest.raises(ContractError, match=match):
        check_learner(cls, candidate_sets, rng)


def test_the_tie_candidate_is_a_true_copy_of_the_first(candidate_sets):
    """The last candidate duplicates candidate 0 in phi and in geometry, so every learner's
    scores tie between two candidates that are not neighbours (0 and n-1): the checker's
    tie-order check then sees a real tie for the geometric learners (Geometric, Manual) too."""
    for cs in candidate_sets:
        a, b = cs.trajectories[0], cs.trajectories[-1]
        np.testing.assert_array_equal(cs.phi[0], cs.phi[-1])
        for f in ("waypoints", "times", "item_poses"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
        for name in ("geometric", "manual", "tpp"):
            learner = make_learner(name)
            s = learner.score(cs)
            assert s[0] == s[-1], name
            r = list(learner.rank(cs))
            assert r.index(0) < r.index(cs.n - 1), name


class _FarTiesLast(Geometric):
    """Breaks ties in candidate order only between neighbours: a tie across the set goes
    the wrong way (as a sort that is stable only within runs of adjacent equal keys would)."""

    def rank(self, cs):
        r = list(super().rank(cs))
        s = self.score(cs)
        for i in range(len(r) - 1):
            a, b = r[i], r[i + 1]
            if s[a] == s[b] and abs(a - b) > 1:
                r[i], r[i + 1] = b, a
        return np.array(r)


def test_checker_catches_a_far_tie_broken_out_of_order(candidate_sets, rng):
    with pytest.raises(ContractError, match="ties"):
        check_learner(_FarTiesLast, candidate_sets, rng)
