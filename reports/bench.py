"""``make bench``: every benchmark prints a ratio against a baseline run in the same process.

Benchmarks live in ``reports/benchmarks/bench_*.py``, each with a ``run()`` that returns a list
of :class:`BenchResult`. Absolute times on these shared machines are noisy; the ratio to a
baseline measured moments before, in the same process, is what is compared to a target.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import resource
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class BenchResult:
    """One benchmark line."""

    name: str
    """What was measured."""
    value: float
    """The measured figure, in ``unit``."""
    unit: str
    """For example ``traj/s`` or ``fps``."""
    baseline_name: str = ""
    """What the baseline is (empty when the line is an absolute figure)."""
    baseline_value: float | None = None
    """The baseline's figure, in the same unit."""
    ratio: float | None = None
    """value / baseline_value, or the ratio the target is stated in."""
    target: str = ""
    """The target in words, e.g. ``ratio >= 0.5``."""
    met: bool | None = None
    """Whether the target was met (None when there is no target)."""
    note: str = ""


def timeit(fn: Callable[[], object], *, min_time: float = 0.5, max_reps: int = 10_000) -> float:
    """Seconds per call of ``fn``, repeated until ``min_time`` has passed (at least once)."""
    reps, start = 0, time.perf_counter()
    while True:
        fn()
        reps += 1
        elapsed = time.perf_counter() - start
        if elapsed >= min_time or reps >= max_reps:
            return elapsed / reps


def peak_rss_mib() -> float:
    """Peak resident memory of this process (and waited-for children), MiB."""
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return max(own, kids) / 1024.0


def _modules(only: list[str] | None):
    import coactive.reports.benchmarks as pkg

    for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda m: m.name):
        if not info.name.startswith("bench_"):
            continue
        short = info.name.removeprefix("bench_")
        if only and short not in only:
            continue
        yield short, importlib.import_module(f"coactive.reports.benchmarks.{info.name}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m coactive.reports.bench", description=__doc__)
    parser.add_argument("only", nargs="*", help="benchmark modules to run (default: all)")
    args = parser.parse_args(argv)
    from rich.console import Console
    from rich.table import Table

    console = Console(width=max(140, Console().width))
    failed = False
    for short, mod in _modules(args.only):
        console.rule(f"[bold]{short}")
        try:
            results = mod.run()
        except Exception:  # one broken benchmark must not hide the others
            console.print(traceback.format_exc(), style="red")
            failed = True
            continue
        table = Table(show_lines=False)
        for col in ("benchmark", "value", "baseline", "ratio", "target", "met"):
            table.add_column(col)
        for r in results:
            base = (
                f"{r.baseline_name}: {r.baseline_value:.4g} {r.unit}"
                if r.baseline_value is not None
                else r.baseline_name
            )
            met = "" if r.met is None else ("[green]yes" if r.met else "[red]no")
            table.add_row(
                r.name + (f" ({r.note})" if r.note else ""),
                f"{r.value:.4g} {r.unit}",
                base,
                "" if r.ratio is None else f"{r.ratio:.3g}x",
                r.target,
                met,
            )
        console.print(table)
        console.print(f"peak memory so far: {peak_rss_mib():.0f} MiB")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
