"""Frames rendered per second for the Baxter checkout scene at 320x240, against a near-empty scene.

All three scenes are built in this process for the same task: the near-empty baseline has the
floor, counter, objects and person but no robot; the others add Baxter with decimated visual
meshes (the default) or with the full DAE meshes. Each frame moves the arm to a new
configuration first, as rendering a trajectory does. The scenes are timed in interleaved
rounds and the median per scene is kept, because the machine is shared and its speed drifts.
Target (issue 2): decimated Baxter at >= 0.5x the near-empty scene's frame rate.
"""

from __future__ import annotations

import statistics

import numpy as np

from coactive.reports.bench import BenchResult, peak_rss_mib, timeit

TASK_ID = "e02-wine"
ROUNDS = 3
MIN_TIME = 1.0
TARGET = 0.5


def _task():
    from coactive.simulation.catalogue import catalogue

    return {t.task_id: t for t in catalogue()}[TASK_ID]


def run() -> list[BenchResult]:
    from coactive.simulation.meshes import triangle_count, visual_urdf
    from coactive.simulation.render import CheckoutRenderer

    task = _task()
    scenes = {
        "near-empty": CheckoutRenderer(task, robot=False),
        "decimated": CheckoutRenderer(task, decimate=True),
        "full": CheckoutRenderer(task, decimate=False),
    }
    rng = np.random.default_rng(0)
    lo = np.array([-0.8, -1.0, -1.0, 0.5, -1.0, 0.0, -1.0])
    hi = np.array([0.8, 0.3, 1.0, 2.0, 1.0, 1.5, 1.0])
    configs = lo + (hi - lo) * rng.random((64, 7))

    def frame_fn(r):
        state = {"i": 0}

        def step():
            r.set_arm(task.arm, configs[state["i"] % len(configs)])
            state["i"] += 1
            r.render()

        return step

    fns = {name: frame_fn(r) for name, r in scenes.items()}
    for fn in fns.values():  # the first picture of a process compiles the pipelines
        fn()
    fps: dict[str, list[float]] = {name: [] for name in scenes}
    for _ in range(ROUNDS):
        for name, fn in fns.items():
            fps[name].append(1.0 / timeit(fn, min_time=MIN_TIME))
    med = {name: statistics.median(v) for name, v in fps.items()}
    tris = {k: triangle_count(visual_urdf(k == "decimated")) for k in ("decimated", "full")}
    out = []
    for name in ("decimated", "full"):
        ratio = med[name] / med["near-empty"]
        out.append(BenchResult(
            name=f"Baxter scene 320x240, {name} meshes",
            value=med[name], unit="fps",
            baseline_name="near-empty scene", baseline_value=med["near-empty"], ratio=ratio,
            target=f"ratio >= {TARGET}" if name == "decimated" else "",
            met=(ratio >= TARGET) if name == "decimated" else None,
            note=f"{tris[name]} visual triangles; median of {ROUNDS} rounds",
        ))
    out.append(BenchResult(name="peak memory", value=peak_rss_mib(), unit="MiB"))
    return out


__all__ = ["run"]
