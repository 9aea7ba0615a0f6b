"""Dataset benchmarks: Parquet write throughput and the ``coactive generate`` speed-up.

- Rows written per second through :func:`coactive.datasets.io.write_table` (schema conformance,
  zstd, fsync, atomic rename) against a plain ``pyarrow.parquet.write_table`` of the same table, in
  the same run.
- ``generate`` with ``workers=2`` against ``workers=1`` on a reduced task set (real planner and
  features, fresh output directories, each run starting its own local Ray), and the paper-scale
  build (16 tasks x 80 candidates, features, no renders) when the reduced runs predict it fits in
  a minute.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from coactive.reports.bench import BenchResult

# Half the paper's tasks at half its candidates: large enough that the work, not Ray's start
# or each worker's one-off robot-model load (several seconds), dominates the wall time.
REDUCED_TASKS = (
    "m01-cereal", "m02-tomatoes", "m03-soda", "e01-eggs", "e02-wine", "e03-milk", "h01-knife",
    "h02-scissors",
)
REDUCED_PER_TASK = 40


def _trajectories(n: int, rng: np.random.Generator):
    from coactive.simulation.trajectory import Trajectory

    out = []
    for i in range(n):
        m = 100
        q = rng.normal(size=(m, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        out.append(
            Trajectory(
                trajectory_id=f"m01-cereal/{i:04d}",
                task_id="m01-cereal",
                arm="left",
                waypoints=rng.normal(size=(m, 7)),
                times=np.linspace(0, 5, m),
                item_poses=np.hstack([rng.normal(size=(m, 3)), q]),
                planner="RRTConnect",
                seed=i,
                family="over-high",
                meta={"planning_time_s": 0.01},
            )
        )
    return out


def _parquet_results() -> list[BenchResult]:
    import pyarrow.parquet as pq

    from coactive.datasets import io
    from coactive.datasets.schemas import features_to_table, trajectories_to_table
    from coactive.simulation.feature_layout import PHI_DIM

    rng = np.random.default_rng(0)
    n = 1280  # the paper-scale candidate count
    tables = {
        "trajectories": trajectories_to_table(_trajectories(n, rng)),
        "features": features_to_table(
            "m01-cereal", [f"m01-cereal/{i:04d}" for i in range(n)], rng.normal(size=(n, PHI_DIM))
        ),
    }
    out = []
    with tempfile.TemporaryDirectory(prefix="bench-parquet-") as tmp:
        for name, table in tables.items():

            def ours(name=name, table=table):
                io.write_table(Path(tmp) / name, "part", table, name)

            def plain(table=table):
                pq.write_table(table, Path(tmp) / "plain.parquet")

            reps = 5
            t_ours = min(_time(ours) for _ in range(reps))
            t_plain = min(_time(plain) for _ in range(reps))
            ratio = (n / t_ours) / (n / t_plain)
            out.append(
                BenchResult(
                    name=f"parquet rows written/s ({name}, {n} rows)",
                    value=n / t_ours,
                    unit="rows/s",
                    baseline_name="plain pq.write_table",
                    baseline_value=n / t_plain,
                    ratio=ratio,
                    target="ratio >= 0.5 (atomicity and fsync cost at most 2x)",
                    met=ratio >= 0.5,
                )
            )
    return out


def _time(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def _generate_results() -> list[BenchResult]:
    """The paper-scale build (16 tasks x 80, features, no renders) with --workers 1 and 2.

    Measured at paper scale rather than on a reduced set: each Ray worker pays a fixed warm-up
    (imports, the Baxter model) that a small build cannot amortise, so a reduced build would
    measure that start-up rather than the pipeline's scaling."""
    from coactive.datasets.build import generate

    walls, reports = {}, {}
    with tempfile.TemporaryDirectory(prefix="bench-generate-") as tmp:
        for w in (1, 2):
            r = generate(Path(tmp) / f"w{w}", per_task=80, seed=0, workers=w, progress=False)
            if not r.ok:
                raise RuntimeError(r.summary())
            walls[w], reports[w] = r.wall_s, r
    speedup = walls[1] / walls[2]
    # Other work on the machine caps any speed-up; say how busy it was.
    busy = f"load avg {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    compute = {w: reports[w].wall_s - reports[w].ray_start_s for w in (1, 2)}
    return [
        BenchResult(
            name="generate paper scale (16 x 80, features, no renders, --workers 2)",
            value=walls[2],
            unit="s",
            target="<= 30 s on 2 cores",
            met=walls[2] <= 30,
        ),
        BenchResult(
            name="generate --workers 2 vs 1 (16 x 80, wall incl. Ray start)",
            value=walls[2],
            unit="s",
            baseline_name="--workers 1",
            baseline_value=walls[1],
            ratio=speedup,
            target="speed-up >= 1.7x",
            met=speedup >= 1.7,
            note=busy,
        ),
        BenchResult(
            name="generate --workers 2 vs 1 (16 x 80, after Ray start)",
            value=compute[2],
            unit="s",
            baseline_name="--workers 1",
            baseline_value=compute[1],
            ratio=compute[1] / compute[2],
            note=f"Ray start {reports[2].ray_start_s:.1f} s",
        ),
    ]


def run() -> list[BenchResult]:
    return _parquet_results() + _generate_results()


if __name__ == "__main__":
    for r in run():
        print(r)
