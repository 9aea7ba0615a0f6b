"""Who gets which unit of work next.

A *unit* is whatever one judgement is about: a trajectory (Likert ratings), a task (re-rank)
or a pair of trajectories (side by side). Each unit wants ``k`` judgements from distinct
labellers. Handing a unit out gives that labeller a *lease* on it that expires after
``lease_seconds``; a unit whose judgements plus live leases already reach ``k`` is not handed
to anyone else, so labellers working at the same time do not pile onto the same unit beyond
``k``. A labeller never gets a unit they have judged or skipped.

Units are handed out in their given order, filling one before moving on, so that complete
units (the ones agreement can be computed on) appear early. All methods are thread-safe.

:class:`Repeats` re-shows, unannounced, a small fraction of the trajectories a labeller has
already rated, so that each labeller's test-retest agreement can be measured; a repeat is
stored marked as one and never counts as a judgement here.
"""

from __future__ import annotations

import random
import threading
import time
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass

from coactive.errors import CoactiveError, ConfigError


class AssignmentError(CoactiveError):
    """A judgement the assignment rules refuse (already judged, unit full)."""

    def __init__(self, message: str, status: int = 409) -> None:
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class Progress:
    """How far one labeller is."""

    done: int
    """Units this labeller has judged."""
    total: int
    """``done`` plus the units still open to this labeller."""


class Assigner:
    """k-distinct-judgements assignment with expiring leases over a fixed list of units."""

    def __init__(
        self,
        units: Sequence[Hashable],
        k: int,
        *,
        lease_seconds: float = 600.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if k < 1:
            raise ConfigError(f"judgements per unit must be >= 1, got {k}")
        if lease_seconds <= 0:
            raise ConfigError(f"lease_seconds must be > 0, got {lease_seconds}")
        self.units = list(units)
        if len(set(self.units)) != len(self.units):
            raise ConfigError("units must be distinct")
        self.k = k
        self.lease_seconds = lease_seconds
        self._clock = clock
        self._lock = threading.Lock()
        self._judged: dict[Hashable, set[str]] = {u: set() for u in self.units}
        self._leases: dict[Hashable, dict[str, float]] = {}
        self._held: dict[str, Hashable] = {}  # labeller -> unit currently leased
        self._skipped: dict[str, set[Hashable]] = {}
        self._done: dict[str, int] = {}
        self._full_upto = 0  # units before this index have k judgements (they never reopen)
        self._n_open = len(self.units)  # units with fewer than k judgements
        self._mine: dict[str, set[Hashable]] = {}  # labeller -> units they judged

    def __contains__(self, unit: Hashable) -> bool:
        return unit in self._judged

    def record(self, labeller: str, unit: Hashable) -> None:
        """Note a judgement made earlier (read back from the tables at start-up). Units not in
        this assigner's list are ignored; judgements beyond ``k`` are kept as they are."""
        with self._lock:
            judged = self._judged.get(unit)
            if judged is not None and labeller not in judged:
                self._add(labeller, unit, judged)
                self._done[labeller] = self._done.get(labeller, 0) + 1

    def _add(self, labeller: str, unit: Hashable, judged: set[str]) -> None:
        judged.add(labeller)
        self._mine.setdefault(labeller, set()).add(unit)
        if len(judged) == self.k:
            self._n_open -= 1

    def _live_leases(self, unit: Hashable, now: float, *, besides: str | None = None) -> int:
        leases = self._leases.get(unit)
        if not leases:
            return 0
        for who in [w for w, exp in leases.items() if exp <= now]:
            del leases[who]
            if self._held.get(who) == unit:
                del self._held[who]
        return sum(1 for w in leases if w != besides)

    def _release(self, labeller: str) -> None:
        unit = self._held.pop(labeller, None)
        if unit is not None:
            self._leases.get(unit, {}).pop(labeller, None)

    def next_for(self, labeller: str) -> Hashable | None:
        """The unit this labeller should judge next (leased to them), or None if none is left.
        Asking again before judging returns the same unit and renews its lease."""
        with self._lock:
            now = self._clock()
            held = self._held.get(labeller)
            if held is not None:
                exp = self._leases.get(held, {}).get(labeller, 0.0)
                if exp > now and labeller not in self._judged[held]:
                    self._leases[held][labeller] = now + self.lease_seconds
                    return held
                self._release(labeller)
            while (
                self._full_upto < len(self.units)
                and len(self._judged[self.units[self._full_upto]]) >= self.k
            ):
                self._full_upto += 1
            skipped = self._skipped.get(labeller, ())
            for i in range(self._full_upto, len(self.units)):
                unit = self.units[i]
                judged = self._judged[unit]
                if labeller in judged or unit in skipped or len(judged) >= self.k:
                    continue
                if len(judged) + self._live_leases(unit, now) < self.k:
                    self._leases.setdefault(unit, {})[labeller] = now + self.lease_seconds
                    self._held[labeller] = unit
                    return unit
            return None

    def reserve(self, labeller: str, unit: Hashable) -> None:
        """Claim the judgement of ``unit`` by ``labeller`` before it is stored; raises
        :class:`AssignmentError` if they judged it already or it has its ``k`` judgements (or
        leases held by others). Follow with :meth:`confirm` or :meth:`cancel`."""
        with self._lock:
            judged = self._judged.get(unit)
            if judged is None:
                raise AssignmentError(f"unknown unit {unit!r}", status=404)
            if labeller in judged:
                raise AssignmentError(f"you have already judged {unit!r}")
            now = self._clock()
            others = self._live_leases(unit, now, besides=labeller)
            if len(judged) + others >= self.k:
                raise AssignmentError(
                    f"{unit!r} already has {len(judged)} of {self.k} judgements and "
                    f"{others} handed out to other labellers"
                )
            self._add(labeller, unit, judged)  # a concurrent duplicate now fails the check above
            if self._held.get(labeller) == unit:
                self._release(labeller)
            else:
                self._leases.get(unit, {}).pop(labeller, None)

    def confirm(self, labeller: str, unit: Hashable) -> None:
        """The reserved judgement is stored."""
        with self._lock:
            self._done[labeller] = self._done.get(labeller, 0) + 1

    def cancel(self, labeller: str, unit: Hashable) -> None:
        """The reserved judgement could not be stored: undo :meth:`reserve`."""
        with self._lock:
            judged = self._judged.get(unit)
            if judged is not None and labeller in judged:
                if len(judged) == self.k:
                    self._n_open += 1
                judged.discard(labeller)
                self._mine.get(labeller, set()).discard(unit)

    def skip(self, labeller: str, unit: Hashable) -> None:
        """``labeller`` does not want to judge ``unit``: never offer it to them again."""
        with self._lock:
            if unit not in self._judged:
                raise AssignmentError(f"unknown unit {unit!r}", status=404)
            self._skipped.setdefault(labeller, set()).add(unit)
            if self._held.get(labeller) == unit:
                self._release(labeller)

    def judgements(self, unit: Hashable) -> int:
        """How many judgements ``unit`` has (stored or being stored)."""
        with self._lock:
            return len(self._judged[unit])

    def progress(self, labeller: str) -> Progress:
        """Units judged by ``labeller`` and the number still open to them."""
        with self._lock:
            # Open units minus those closed to this labeller (judged or skipped by them):
            # proportional to what the labeller did, not to the number of units.
            closed_to_them = self._mine.get(labeller, set()) | self._skipped.get(labeller, set())
            open_ = self._n_open - sum(
                1 for u in closed_to_them if len(self._judged[u]) < self.k
            )
            done = self._done.get(labeller, 0)
            return Progress(done=done, total=done + open_)

    def overall(self) -> tuple[int, int]:
        """(judgements made, judgements wanted) over all units."""
        with self._lock:
            made = sum(min(len(j), self.k) for j in self._judged.values())
            return made, self.k * len(self.units)


class Repeats:
    """Which already rated unit a labeller is shown again, unannounced, and when.

    Each time the assigner hands a labeller a *new* unit, with probability ``fraction`` they
    are shown instead one of the units they rated earlier (not one of their last
    :attr:`MIN_GAP`, and each unit at most once per labeller); the new unit stays leased to
    them and comes next. Asking again before answering shows the same repeat.
    """

    MIN_GAP = 3
    """A repeat is never one of the labeller's last this many rated units (too easy to
    recognise)."""

    def __init__(self, fraction: float = 0.05, *, seed: int | None = None) -> None:
        if not (isinstance(fraction, (int, float)) and 0.0 <= fraction <= 1.0):
            raise ConfigError(f"repeat fraction must be in [0, 1], got {fraction!r}")
        self.fraction = float(fraction)
        self._rng = random.Random(seed)
        self._lock = threading.Lock()
        self._rated: dict[str, list[Hashable]] = {}
        self._repeated: dict[str, set[Hashable]] = {}
        self._pending: dict[str, Hashable] = {}
        self._shown: dict[str, Hashable] = {}  # the new unit last handed out (asked again?)

    def record_rating(self, labeller: str, unit: Hashable) -> None:
        """``labeller`` rated ``unit`` (an original rating, stored or read back at start-up)."""
        with self._lock:
            rated = self._rated.setdefault(labeller, [])
            if unit not in rated:
                rated.append(unit)

    def record_repeat(self, labeller: str, unit: Hashable) -> None:
        """``labeller`` answered a repeat of ``unit`` (read back at start-up)."""
        with self._lock:
            self._repeated.setdefault(labeller, set()).add(unit)

    def choose(self, labeller: str, new_unit: Hashable) -> Hashable | None:
        """The repeat to show instead of ``new_unit`` (just handed out by the assigner), or
        None to show ``new_unit``."""
        with self._lock:
            pending = self._pending.get(labeller)
            if pending is not None:
                return pending
            if self._shown.get(labeller) == new_unit:  # asked again: no new draw
                return None
            self._shown[labeller] = new_unit
            done = self._repeated.get(labeller, set())
            rated = self._rated.get(labeller, [])
            pool = [u for u in rated[: max(0, len(rated) - self.MIN_GAP)] if u not in done]
            if pool and self.fraction > 0 and self._rng.random() < self.fraction:
                unit = pool[self._rng.randrange(len(pool))]
                self._pending[labeller] = unit
                return unit
            return None

    def take(self, labeller: str, unit: Hashable) -> bool:
        """Whether a rating of ``unit`` by ``labeller`` answers the repeat they were shown (it
        is then no longer pending; :meth:`untake` if it could not be stored)."""
        with self._lock:
            if self._pending.get(labeller) != unit:
                return False
            del self._pending[labeller]
            self._repeated.setdefault(labeller, set()).add(unit)
            return True

    def untake(self, labeller: str, unit: Hashable) -> None:
        """Undo :meth:`take` (the repeat's rating was not stored)."""
        with self._lock:
            self._repeated.get(labeller, set()).discard(unit)
            self._pending[labeller] = unit

    def drop(self, labeller: str, unit: Hashable) -> bool:
        """``labeller`` skipped ``unit``: if it was their pending repeat, forget it (it is not
        shown again) and return True."""
        with self._lock:
            if self._pending.get(labeller) != unit:
                return False
            del self._pending[labeller]
            self._repeated.setdefault(labeller, set()).add(unit)
            return True


__all__ = ["AssignmentError", "Assigner", "Progress", "Repeats"]
