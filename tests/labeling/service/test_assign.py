"""Assignment: k distinct labellers per unit, never the same unit twice, leases that expire,
and no over-assignment when many labellers ask at once."""

from __future__ import annotations

import threading

import pytest

from coactive.errors import ConfigError
from coactive.labeling.service.assign import Assigner, AssignmentError


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def drain(a: Assigner, name: str) -> list[str]:
    got = []
    while (u := a.next_for(name)) is not None:
        a.reserve(name, u)
        a.confirm(name, u)
        got.append(u)
    return got


def test_each_unit_gets_k_distinct_labellers():
    a = Assigner([f"u{i}" for i in range(10)], k=3)
    seen = {n: drain(a, n) for n in ("a", "b", "c", "d", "e")}
    for n, units in seen.items():
        assert len(units) == len(set(units)), n
    counts = {}
    for units in seen.values():
        for u in units:
            counts[u] = counts.get(u, 0) + 1
    assert counts == {f"u{i}": 3 for i in range(10)}
    assert a.overall() == (30, 30)
    assert a.progress("a").done == len(seen["a"])


def test_leases_hold_and_expire():
    clock = Clock()
    a = Assigner(["u0", "u1"], k=1, lease_seconds=10, clock=clock)
    assert a.next_for("a") == "u0"
    assert a.next_for("b") == "u1"
    assert a.next_for("c") is None  # both leased
    with pytest.raises(AssignmentError):
        a.reserve("c", "u0")
    clock.t = 11
    assert a.next_for("c") == "u0"  # a's lease expired
    a.reserve("c", "u0")
    a.confirm("c", "u0")
    with pytest.raises(AssignmentError) as e:
        a.reserve("a", "u0")
    assert "1 of 1" in str(e.value)


def test_cancel_reopens_and_skip_hides():
    a = Assigner(["u0", "u1"], k=1)
    a.reserve("a", "u0")
    a.cancel("a", "u0")  # the write failed: the slot is free again
    assert a.judgements("u0") == 0
    a.skip("b", "u0")
    assert a.next_for("b") == "u1"
    assert a.progress("b").total == 1


def test_record_from_history_counts():
    a = Assigner(["u0", "u1"], k=2)
    a.record("a", "u0")
    a.record("a", "u0")  # read twice: still one judgement
    a.record("a", "ghost")  # not offered here: ignored
    assert a.judgements("u0") == 1 and a.next_for("a") == "u1"


def test_concurrent_labellers_never_exceed_k():
    a = Assigner([f"u{i}" for i in range(200)], k=2)
    results: dict[str, list[str]] = {}
    barrier = threading.Barrier(16)

    def work(name: str) -> None:
        barrier.wait()
        results[name] = drain(a, name)

    threads = [threading.Thread(target=work, args=(f"l{i}",)) for i in range(16)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    counts: dict[str, int] = {}
    for units in results.values():
        assert len(units) == len(set(units))
        for u in units:
            counts[u] = counts.get(u, 0) + 1
    assert max(counts.values()) <= 2
    assert sum(counts.values()) == 400


def test_bad_configuration():
    with pytest.raises(ConfigError):
        Assigner(["u"], k=0)
    with pytest.raises(ConfigError):
        Assigner(["u", "u"], k=1)


def test_progress_matches_a_brute_force_count(rng):
    units = [f"u{i}" for i in range(40)]
    a = Assigner(units, k=2)
    names = ["a", "b", "c", "d"]
    judged: dict[str, set[str]] = {u: set() for u in units}
    skipped: dict[str, set[str]] = {n: set() for n in names}
    for _ in range(150):
        n = names[int(rng.integers(len(names)))]
        u = a.next_for(n)
        if u is None:
            continue
        op = rng.random()
        if op < 0.15:
            a.skip(n, u)
            skipped[n].add(u)
        else:
            a.reserve(n, u)
            if op < 0.25:
                a.cancel(n, u)
            else:
                a.confirm(n, u)
                judged[u].add(n)
        for m in names:
            want_open = sum(1 for v in units
                            if len(judged[v]) < 2 and m not in judged[v] and v not in skipped[m])
            done = sum(1 for v in units if m in judged[v])
            assert a.progress(m).done == done
            assert a.progress(m).total == done + want_open
