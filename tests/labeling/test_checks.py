"""Every simulated user x feedback kind through the user contract checker and the
determinism check (the same seed twice gives the same events; other seeds change them exactly
when the user draws something)."""

from __future__ import annotations

import numpy as np
import pytest

from coactive.labeling.checks import (
    ContractError,
    check_determinism,
    check_event,
    check_user,
    seed_matters,
    synthetic_candidate_set,
)
from coactive.labeling.feedback import FeedbackEvent, NoiseModel, SimulatedUser
from coactive.labeling.preferences import PERSONAS, ExpertUser, LinearUser
from coactive.simulation.catalogue import BASE_TASKS

from .test_feedback import ItemSpaceEditor, _phi_of

TASKS = {t.task_id: t for t in BASE_TASKS}
NOISES = {
    "clean": NoiseModel(),
    "noisy": NoiseModel(sigma=0.15, beta=10.0, mistake=0.1, skip=0.1, equal=0.02),
}


def _pref(kind: str):
    return LinearUser(seed=21) if kind == "linear" else ExpertUser(kind.split(":")[1], use_fk=False)


USERS = ["linear"] + [f"expert:{p}" for p in PERSONAS]


@pytest.fixture(scope="module")
def sets():
    rng = np.random.default_rng(11)
    return [
        synthetic_candidate_set(TASKS[t], 10, rng) for t in ("m05-pot", "e04-vase", "h02-scissors")
    ]


def _factory(user: str, mode: str, noise: str):
    def make(seed: int) -> SimulatedUser:
        return SimulatedUser(
            _pref(user),
            mode,
            alpha=0.5 if mode == "alpha" else 1.0,
            noise=NOISES[noise],
            slack=0.1 if noise == "noisy" else 0.0,
            seed=seed,
            editor=ItemSpaceEditor() if mode == "zerog" else None,
            featurizer=_phi_of,
        )

    return make


@pytest.mark.parametrize("noise", list(NOISES))
@pytest.mark.parametrize("mode", ["rerank", "zerog", "alpha"])
@pytest.mark.parametrize("user", USERS)
def test_user_contract_and_determinism(sets, user, mode, noise):
    make = _factory(user, mode, noise)
    # every user on one task per activity type, in turn (keeps the grid fast)
    k = (USERS.index(user) + ["rerank", "zerog", "alpha"].index(mode)) % len(sets)
    for cs in (sets[k],):
        evs = check_user(make(k), cs, np.random.default_rng(k), rounds=4)
        assert len(evs) == 6
        check_determinism(make, seed=100 + k, cs=cs, rounds=4)


def test_checker_catches_broken_events(sets):
    cs = sets[0]
    pref = LinearUser(seed=21)
    s = pref.score(cs)
    ranking = np.argsort(s)
    ev = SimulatedUser(pref, "rerank").feedback(cs, ranking, np.random.default_rng(0))
    check_event(ev, cs, ranking, s)
    fields = {f: getattr(ev, f) for f in FeedbackEvent.__dataclass_fields__}
    bad = [
        dict(fields, xi=ev.xi + 0.5),
        dict(fields, alpha_achieved=ev.alpha_achieved * 0.5 + 0.1),
        dict(fields, feedback_id=cs.trajectory_ids[(ev.feedback_index + 1) % cs.n]),
        dict(fields, shown_index=int(ranking[1]), shown_id=cs.trajectory_ids[ranking[1]]),
        dict(fields, s_best=ev.s_best + 1.0),
    ]
    for b in bad:
        with pytest.raises(ContractError):
            check_event(FeedbackEvent(**b), cs, ranking, s)

    class Flaky(SimulatedUser):
        def feedback(self, cs, ranking, rng=None):
            return super().feedback(cs, ranking, np.random.default_rng())  # ignores the seed

    with pytest.raises(ContractError):
        check_determinism(
            lambda seed: Flaky(pref, "rerank", noise=NoiseModel(sigma=0.5)), 0, cs, rounds=20
        )


def test_determinism_check_wants_other_seeds_to_matter_exactly_when_the_user_draws(sets):
    cs = sets[1]
    pref = LinearUser(seed=21)
    noisy = NoiseModel(sigma=0.3)

    class IgnoresSeed(SimulatedUser):
        """Draws its noise, but from a generator seeded the same whatever its seed."""

        def feedback(self, cs, ranking, rng=None):
            if rng is None:
                rng = self.__dict__.setdefault("_fixed", np.random.default_rng(0))
            return super().feedback(cs, ranking, rng)

    with pytest.raises(ContractError, match="not from its seed"):
        check_determinism(lambda seed: IgnoresSeed(pref, "rerank", noise=noisy, seed=seed), 3, cs)

    class PicksBySeed(SimulatedUser):
        """Noiseless, yet answers with a random better candidate drawn from its seed."""

        def feedback(self, cs, ranking, rng=None):
            ev = super().feedback(cs, ranking, rng)
            s = self.preference.score(cs)
            better = np.flatnonzero(s > s[ranking[0]])
            if ev.kind != "rerank" or better.size < 2:
                return ev
            i = int(np.random.default_rng(self.seed_).choice(better))
            fields = {f: getattr(ev, f) for f in FeedbackEvent.__dataclass_fields__}
            return FeedbackEvent(**dict(fields, feedback_index=i, feedback_id=cs.trajectory_ids[i],
                                        feedback_phi=cs.phi[i], s_feedback=float(s[i])))

    with pytest.raises(ContractError, match="draws nothing"):
        check_determinism(lambda seed: PicksBySeed(pref, "rerank", seed=seed), 3, cs)
    # the honest users pass both ways, and a source the checker cannot read is taken at its word
    check_determinism(lambda seed: SimulatedUser(pref, "rerank", noise=noisy, seed=seed), 3, cs)
    check_determinism(lambda seed: SimulatedUser(pref, "rerank", seed=seed), 3, cs)
    assert seed_matters(SimulatedUser(pref, "zerog", editor=ItemSpaceEditor())) is None
    with pytest.raises(ContractError, match="not from its seed"):
        check_determinism(lambda seed: SimulatedUser(pref, "rerank", seed=seed), 3, cs,
                          stochastic=True)
