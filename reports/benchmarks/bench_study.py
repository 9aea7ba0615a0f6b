"""Study throughput: cells per second with 1 and 2 Ray workers, and the ``table1`` preset at
paper scale (16 tasks, every algorithm and feature group, 20 rounds, 10 seeds).

The dataset is ``$COACTIVE_BENCH_DATASET`` when set (a real ``coactive generate`` output);
otherwise :func:`synthetic_dataset` writes one through the Dataset API: per task, candidate
arm motions made by bending the arm's natural pose along smooth random joint-space bumps, the
item's poses from Baxter's forward kinematics, and the project's real features
(:func:`coactive.simulation.features.featurize`). It is not the planner's output, but every stage
after the planner (users, learners, study, report) runs on it as on real data. The tests build their
tiny datasets with it too.

Targets: ``--workers 2`` >= 1.7x ``--workers 1``; ``table1`` at paper scale <= 60 s on 2 cores.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from coactive.seeding import derive_seed, np_random


def synthetic_dataset(
    out: str | Path,
    tasks: Sequence[str] = ("m01-cereal", "e01-eggs", "h01-knife"),
    per_task: int = 10,
    seed: int = 0,
    n_waypoints: int = 24,
) -> Path:
    """Write a small dataset of synthetic candidates for ``tasks`` to ``out``; returns ``out``."""
    from coactive.datasets import Dataset
    from coactive.simulation.catalogue import get_task
    from coactive.simulation.features import featurize
    from coactive.simulation.robot import BaxterArm
    from coactive.simulation.trajectory import Trajectory

    out = Path(out)
    ds = Dataset.create(out, {"synthetic": True, "seed": seed, "per_task": per_task})
    arms: dict[str, BaxterArm] = {}
    s = np.linspace(0.0, 1.0, n_waypoints)
    for task_id in tasks:
        task = get_task(task_id)
        arm = arms.setdefault(task.arm, BaxterArm(task.arm))
        rng, _ = np_random(derive_seed(seed, "synthetic", task_id))
        q_start = arm.natural + rng.normal(0.0, 0.15, 7)
        q_goal = arm.natural + rng.normal(0.0, 0.15, 7)
        trajs = []
        for k in range(per_task):
            # a different bump per joint: lifts, swings and wrist turns of varying size
            amp = rng.normal(0.0, 0.5, 7) * rng.uniform(0.2, 1.0)
            wiggle = rng.normal(0.0, 0.15, 7) * rng.uniform(0.0, 1.0)
            q = (q_start[None] + s[:, None] * (q_goal - q_start)[None]
                 + np.sin(np.pi * s)[:, None] * amp[None]
                 + np.sin(3 * np.pi * s)[:, None] * wiggle[None])
            q = np.clip(q, arm.lower + 1e-3, arm.upper - 1e-3)
            duration = float(rng.uniform(3.0, 6.0))
            trajs.append(Trajectory(
                trajectory_id=f"{task_id}/{k:03d}", task_id=task_id, arm=task.arm, waypoints=q,
                times=s * duration, item_poses=arm.item_poses(q, task), planner="synthetic",
                seed=derive_seed(seed, task_id, k), family="synthetic",
            ))
        ds.write_trajectories(task_id, trajs)
        ds.write_features(task_id, featurize(task, trajs, arm=arm))
    return out


def _cells_per_second(dataset: Path, workers: int, n_seeds: int) -> tuple[float, int]:
    """Cells per second of a table1-like grid (Ray's start-up excluded, its workers' warm-up
    included: that is what a study pays)."""
    from coactive.reports.study import load_config, run_study

    cfg = load_config("table1", overrides={"seeds": n_seeds,
                                            "algorithms": ("tpp", "tpp:robot-arm", "mmp-online",
                                                           "manual", "geometric")})
    with tempfile.TemporaryDirectory() as tmp:
        res = run_study(cfg, dataset, Path(tmp) / "run", workers=workers, record=False)
    return res.cells_run / res.seconds, res.cells_run


def run():
    from coactive.reports.bench import BenchResult

    results = []
    env = os.environ.get("COACTIVE_BENCH_DATASET")
    with tempfile.TemporaryDirectory() as tmp:
        if env:
            dataset = Path(env)
            note = f"dataset {dataset}"
        else:
            from coactive.simulation.catalogue import catalogue

            t0 = time.perf_counter()
            dataset = synthetic_dataset(Path(tmp) / "ds", [t.task_id for t in catalogue()],
                                        per_task=80)
            note = f"synthetic 16 x 80 dataset ({time.perf_counter() - t0:.0f} s to build)"
        one, n1 = _cells_per_second(dataset, 1, 6)
        two, n2 = _cells_per_second(dataset, 2, 6)
        results.append(BenchResult(
            name=f"study cells/s, workers 2 ({n2} cells)", value=two, unit="cells/s",
            baseline_name="workers 1", baseline_value=one, ratio=two / one,
            target="ratio >= 1.7", met=two / one >= 1.7, note=note,
        ))
        from coactive.reports.study import load_config, run_study

        cfg = load_config("table1")
        t0 = time.perf_counter()
        res = run_study(cfg, dataset, Path(tmp) / "table1", workers=2, record=False)
        wall = time.perf_counter() - t0
        results.append(BenchResult(
            name=f"table1 preset, paper scale ({res.cells_run} cells)", value=wall, unit="s",
            target="<= 60 s on 2 cores", met=wall <= 60.0,
            note=f"{res.seconds:.1f} s in cells, {res.ray_start_seconds:.1f} s starting Ray; "
                 f"{note}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores",
        ))
    return results


__all__ = ["run", "synthetic_dataset"]
