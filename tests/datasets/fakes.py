"""Hand-made, deterministic candidate trajectories for dataset and pipeline tests.

``sample_candidates`` has the planner's signature but draws random smooth paths from a seeded
Generator (no planning), so tests of storage and of the pipeline's plumbing (resume, retries,
clusters) do not depend on OMPL. ``featurize`` is a deterministic stand-in with the real
FeatureSet's interface, for pipeline tests that must not load the robot model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coactive.seeding import np_random
from coactive.simulation.feature_layout import PHI_DIM
from coactive.simulation.tasks import Task
from coactive.simulation.trajectory import Trajectory


def make_trajectory(
    rng: np.random.Generator, task_id: str, index: int, n: int | None = None, seed: int = 0
) -> Trajectory:
    n = int(n if n is not None else rng.integers(5, 30))
    times = np.cumsum(np.r_[0.0, rng.uniform(0.05, 0.2, n - 1)])
    wp = np.cumsum(rng.normal(0, 0.05, (n, 7)), axis=0)
    pos = np.cumsum(rng.normal(0, 0.01, (n, 3)), axis=0) + [0.6, 0.4, 0.1]
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return Trajectory(
        trajectory_id=f"{task_id}/{index}",
        task_id=task_id,
        arm="left",
        waypoints=wp,
        times=times,
        item_poses=np.hstack([pos, q]),
        planner=("RRT", "RRTConnect")[index % 2],
        seed=seed,
        family=f"fam{index % 3}",
        meta={"plan_s": float(rng.uniform()), "checks": int(rng.integers(100)), "tags": ["a", "b"]},
    )


def sample_candidates(task: Task, n: int, seed: int) -> list[Trajectory]:
    rng, _ = np_random(seed)
    return [make_trajectory(rng, task.task_id, i, seed=seed) for i in range(n)]


@dataclass(frozen=True, eq=False)
class FakeFeatureSet:
    task_id: str
    trajectory_ids: tuple[str, ...]
    phi: np.ndarray


def featurize(task: Task, trajectories) -> FakeFeatureSet:
    rows = []
    for t in trajectories:
        v = np.resize(np.r_[t.waypoints.mean(0), t.item_poses.std(0), t.times[-1]], PHI_DIM)
        rows.append(v)
    return FakeFeatureSet(
        task.task_id, tuple(t.trajectory_id for t in trajectories), np.array(rows)
    )


def slow_sample_candidates(task: Task, n: int, seed: int) -> list[Trajectory]:
    """The real planner after a pause, so that a test can kill a run between two tasks."""
    import time

    from coactive.simulation.planner import sample_candidates as plan

    time.sleep(2.0)
    return plan(task, n, seed)
