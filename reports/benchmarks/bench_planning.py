"""Planning throughput: candidate trajectories sampled per second on one core, and the cost of
the task's obstacles (the same planning queries among them vs in free space; target: within 5x).

The free-space baseline plans exactly the same queries: the same seeds give the same families
and key poses (computed from the real task), only the collision scene lacks the surrounding
objects and the person (the counter stays: the item starts and ends on it).
"""

from __future__ import annotations

import time
from dataclasses import replace

from coactive.reports.bench import BenchResult, peak_rss_mib

TASKS = ("m01-cereal", "e01-eggs", "e03-milk", "h01-knife", "h05-kettle")
PER_TASK = 12
SEED = 99


def _plan_all(pairs, seeds) -> tuple[float, int, int]:
    """CPU seconds, successes and validity checks for planning each seed on each (task, world)."""
    from coactive.errors import PlanningError, UnreachablePoseError
    from coactive.simulation.planner import _sample_one, default_arm, endpoint_configs

    ok = checks = 0
    t0 = time.process_time()
    for task, world in pairs:
        q_start, q_goal = endpoint_configs(task, default_arm(task))
        scene = world.scene
        c0 = scene.n_checks
        for s in seeds:
            try:
                _sample_one(task, world, q_start, q_goal, s, 1.0)
                ok += 1
            except (PlanningError, UnreachablePoseError):
                pass
        checks += scene.n_checks - c0
    return time.process_time() - t0, ok, checks


def run() -> list[BenchResult]:
    from coactive.seeding import derive_seed
    from coactive.simulation.catalogue import get_task
    from coactive.simulation.planner import default_arm, endpoint_configs, sample_candidates
    from coactive.simulation.world import World

    tasks = [get_task(t) for t in TASKS]
    for t in tasks:  # warm caches: model, scenes, start/goal IK
        endpoint_configs(t, default_arm(t))
        sample_candidates(t, 1, SEED + 1)

    # CPU time of this process (one core): the machines these run on are shared, and wall
    # time there measures the neighbours as much as the planner
    t0, c0 = time.perf_counter(), time.process_time()
    n = 0
    for t in tasks:
        n += len(sample_candidates(t, PER_TASK, SEED))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rate = n / cpu

    seeds = [derive_seed(SEED, "bench", i) for i in range(PER_TASK)]
    real = [(t, World(t, default_arm(t))) for t in tasks]
    free = [(t, World(replace(t, objects=(), person=None), default_arm(t))) for t in tasks]
    for _, w in real + free:
        _ = w.scene  # built before the clock starts, as in a dataset build
    # interleaved, best of two, to damp noise from other processes
    runs_free, runs_real = [], []
    for _ in range(2):
        runs_free.append(_plan_all(free, seeds))
        runs_real.append(_plan_all(real, seeds))
    t_free, ok_free, c_free = min(runs_free)
    t_real, ok_real, c_real = min(runs_real)
    ratio = t_real / t_free
    return [
        BenchResult(
            name=f"candidates sampled, {len(tasks)} tasks x {PER_TASK}, one core",
            value=rate,
            unit="traj/s",
            note=f"{1000 / rate:.1f} ms CPU each incl. retries; wall {1000 * wall / n:.1f} ms",
        ),
        BenchResult(
            name="planning among the task's obstacles vs free space (same queries)",
            value=t_real,
            unit="CPU s",
            baseline_name="free space",
            baseline_value=t_free,
            ratio=ratio,
            target="ratio <= 5",
            met=ratio <= 5.0,
            note=f"{ok_real}/{ok_free} succeeded, {c_real}/{c_free} validity checks",
        ),
        BenchResult(name="peak memory", value=peak_rss_mib(), unit="MiB"),
    ]


if __name__ == "__main__":  # pragma: no cover
    for r in run():
        print(r)
