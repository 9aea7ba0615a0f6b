"""``coactive check learners NAME...`` / ``coactive check users NAME...``: run registered
learners and simulated users (a plugin's too) through coactive's contract checkers
(:func:`coactive.learners.checks.check_learner`, :func:`coactive.labeling.checks.check_user`
and :func:`~coactive.labeling.checks.check_determinism`) on synthetic candidate sets."""

from __future__ import annotations

import argparse

from coactive.errors import CoactiveError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "check", help="run learners or simulated users through the contract checkers",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="check_command", metavar="WHAT")
    lp = sub.add_parser("learners", help="check registered learners (default: all)")
    lp.add_argument("names", nargs="*", help="learner names (default: every registered one)")
    lp.set_defaults(func=_check_learners)
    up = sub.add_parser("users", help="check registered simulated users (default: all)")
    up.add_argument("names", nargs="*", help="user names (default: every registered one)")
    up.set_defaults(func=_check_users)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def check_learner_named(name: str, seed: int = 0) -> None:
    """The learner contract on synthetic candidate sets; raises ContractError if broken."""
    import numpy as np

    from coactive.learners.checks import check_learner, synthetic_candidate_sets
    from coactive.learners.registry import spec

    s = spec(name)
    rng = np.random.default_rng(seed)
    check_learner(s.make, synthetic_candidate_sets(rng), rng)


def check_user_named(name: str, seed: int = 0) -> list[str]:
    """The user contract (re-rank and alpha feedback, determinism) for every persona of a
    registered user on a synthetic candidate set; returns what was checked."""
    import numpy as np

    from coactive.labeling.checks import check_determinism, check_user, synthetic_candidate_set
    from coactive.labeling.feedback import SimulatedUser
    from coactive.labeling.registry import spec
    from coactive.simulation.catalogue import catalogue

    s = spec(name)
    personas = s.personas() or (None,)
    done = []
    for k, persona in enumerate(personas):
        rng = np.random.default_rng(seed + k)
        cs = synthetic_candidate_set(catalogue()[k % len(catalogue())], 10, rng)
        # a user answering with people's ratings is given some: 1-5 of the synthetic set
        ratings = ({t: float(r) for t, r in zip(cs.trajectory_ids, rng.integers(1, 6, cs.n),
                                                strict=True)}
                   if s.capabilities.ratings else None)
        # one preference model (a seeded user's w* from ``seed``); the checkers' seeds are the
        # simulated user's own randomness
        model = s.make(persona=persona, seed=seed, ratings=ratings)
        for mode, alpha in (("rerank", 1.0), ("alpha", 0.5)):
            def make(sd: int, mode=mode, alpha=alpha, model=model) -> SimulatedUser:
                return SimulatedUser(model, feedback=mode, alpha=alpha, seed=sd)

            check_user(make(seed), cs, rng)
            check_determinism(make, seed, cs)
            done.append(f"{persona or '-'}/{mode}")
    return done


def _run(names: list[str], check, what: str) -> int:
    failed = 0
    for name in names:
        try:
            extra = check(name)
        except CoactiveError as exc:
            failed += 1
            print(f"FAILED {name}: {exc}")
        else:
            detail = f" ({len(extra)} persona x feedback combinations)" if extra else ""
            print(f"ok     {name}: passes the {what} contract{detail}")
    return 1 if failed else 0


def _check_learners(args: argparse.Namespace) -> int:
    from coactive.learners.registry import names

    return _run(args.names or list(names()), check_learner_named, "learner")


def _check_users(args: argparse.Namespace) -> int:
    from coactive.labeling.registry import names

    return _run(args.names or list(names()), check_user_named, "user")


__all__ = ["check_learner_named", "check_user_named", "register"]
