"""``coactive generate``: sample, featurise and (optionally) render the candidate set on Ray.

One Ray task per checkout task: it plans the candidates
(:func:`coactive.simulation.planner.sample_candidates`), computes their features
(:func:`coactive.simulation.features.featurize`) and, with ``render=True``, renders one video per
candidate (:class:`coactive.simulation.render.CheckoutRenderer`). It returns Arrow tables and video
bytes; the driver writes them (so a cluster needs no shared file system) and then records the
task as done in the manifest. Hence:

- **Resume**: a task is skipped when the manifest says done *and* its part files (and videos,
  when rendering) are there; anything else is rebuilt from scratch, which the per-task seed
  makes identical.
- **Determinism**: task ``t`` uses seed ``derive_seed(seed, t)``, wherever and in whatever order
  it runs.
- **Failures**: a failing Ray task is retried (``max_retries``, ``retry_exceptions=True``); if it
  still fails it is reported by name in :class:`GenerateReport` while the others complete.

Ray starts locally (``num_cpus=workers``, no dashboard, on 127.0.0.1) unless ``ray_address``
or ``RAY_ADDRESS`` names a cluster to join, or Ray is already initialised in this process; it
is shut down at the end only if this call started it (:mod:`coactive.parallel`, shared with
``coactive study``).

Test hook: ``COACTIVE_GENERATE_FAIL="task_id:always,other:once"`` makes those tasks raise inside
the Ray task (``once``: only the first attempt, recorded by a marker file in the output
directory), to exercise retries and failure reporting end to end.
"""

from __future__ import annotations

import importlib
import os
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from coactive.errors import ConfigError, DatasetError

DEFAULT_PER_TASK = 80
DEFAULT_SAMPLER = "coactive.simulation.planner:sample_candidates"
DEFAULT_FEATURIZER = "coactive.simulation.features:featurize"
DEFAULT_WIDTH, DEFAULT_HEIGHT = 320, 240
FAIL_ENV = "COACTIVE_GENERATE_FAIL"


@dataclass(frozen=True)
class GenerateReport:
    """What a :func:`generate` run did."""

    out: Path
    """The dataset directory."""
    done: tuple[str, ...]
    """Tasks built by this run."""
    skipped: tuple[str, ...]
    """Tasks already complete in the directory, left as they were."""
    failed: dict[str, str] = field(default_factory=dict)
    """Tasks that failed after their retries, with the error message."""
    wall_s: float = 0.0
    """Wall time of the whole call, Ray start included."""
    ray_start_s: float = 0.0
    """Of which starting or joining Ray (0 when Ray was not needed or already running)."""

    @property
    def ok(self) -> bool:
        return not self.failed

    def summary(self) -> str:
        lines = [
            f"{self.out}: {len(self.done)} tasks built, {len(self.skipped)} already there, "
            f"{len(self.failed)} failed, {self.wall_s:.1f} s"
        ]
        lines += [f"  FAILED {t}: {msg}" for t, msg in sorted(self.failed.items())]
        return "\n".join(lines)


def _load(spec: str) -> Callable[..., Any]:
    mod, _, name = spec.partition(":")
    if not mod or not name:
        raise ConfigError(f"expected 'module:function', got {spec!r}")
    return getattr(importlib.import_module(mod), name)


def _parse_fail_hook(value: str | None) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in (value or "").split(","):
        if item.strip():
            tid, _, mode = item.strip().partition(":")
            out[tid] = mode or "always"
    return out


def build_task(
    task_id: str,
    n: int,
    seed: int,
    *,
    render: bool = False,
    width: int = DEFAULT_WIDTH,
    height: int = DEFAULT_HEIGHT,
    sampler: str = DEFAULT_SAMPLER,
    featurizer: str = DEFAULT_FEATURIZER,
    fail: str | None = None,
    marker_dir: str | None = None,
) -> dict[str, Any]:
    """Build one task's tables (the body of the Ray task; plain Python, usable without Ray).

    Returns ``{"task_id", "trajectories": Table, "features": Table, "renders": Table | None,
    "videos": {relative path: bytes}, "seconds"}``.
    """
    import pyarrow as pa

    from coactive.datasets.schemas import features_to_table, trajectories_to_table
    from coactive.seeding import derive_seed
    from coactive.simulation.catalogue import get_task

    start = time.perf_counter()
    if fail == "always" or (
        fail == "once" and marker_dir is not None and _first_attempt(Path(marker_dir), task_id)
    ):
        raise RuntimeError(f"injected failure for task {task_id} ({FAIL_ENV})")
    task = get_task(task_id)
    trajs = list(_load(sampler)(task, n, derive_seed(seed, task_id)))
    if not trajs:
        raise DatasetError(f"the planner returned no candidates for {task_id}")
    fs = _load(featurizer)(task, trajs)
    ids = list(fs.trajectory_ids)
    if ids != [t.trajectory_id for t in trajs]:
        raise DatasetError(f"{task_id}: features are not in the trajectories' order")
    out: dict[str, Any] = {
        "task_id": task_id,
        "trajectories": trajectories_to_table(trajs),
        "features": features_to_table(task_id, ids, fs.phi),
        "renders": None,
        "videos": {},
    }
    if render:
        from urllib.parse import quote

        from coactive.simulation.render import CheckoutRenderer

        renderer = CheckoutRenderer(task, width=width, height=height)
        rows = []
        with tempfile.TemporaryDirectory(prefix="coactive-render-") as tmp:
            for k, traj in enumerate(trajs):
                rel = f"videos/{quote(task_id, safe='-~.')}/{k:03d}.webm"
                local = Path(tmp) / f"{k:03d}.webm"
                info = renderer.render_video(traj, local)
                out["videos"][rel] = local.read_bytes()
                rows.append(
                    {
                        "trajectory_id": traj.trajectory_id,
                        "task_id": task_id,
                        "video_path": rel,
                        "width": int(_info(info, "width")),
                        "height": int(_info(info, "height")),
                        "fps": float(_info(info, "fps")),
                        "frame_count": int(_info(info, "frame_count")),
                        "codec": str(_info(info, "codec")),
                    }
                )
        close = getattr(renderer, "close", None)
        if callable(close):
            close()
        out["renders"] = pa.Table.from_pylist(rows)
    out["seconds"] = time.perf_counter() - start
    return out


def _info(info: Any, key: str) -> Any:
    return info[key] if isinstance(info, dict) else getattr(info, key)


def _first_attempt(marker_dir: Path, task_id: str) -> bool:
    from urllib.parse import quote

    marker = marker_dir / f".failed-once-{quote(task_id, safe='-~.')}"
    if marker.exists():
        return False
    marker.touch()
    return True


def _complete(ds: Any, task_id: str, render: bool) -> bool:
    """Whether ``task_id`` is finished in ``ds``: the manifest says so and the files agree."""
    entry = ds.task_status().get(task_id) or {}
    if entry.get("status") != "done":
        return False
    if not (ds.has_part("trajectories", task_id) and ds.has_part("features", task_id)):
        return False
    if render:
        if not (entry.get("rendered") and ds.has_part("renders", task_id)):
            return False
        paths = ds.read_renders([task_id]).column("video_path").to_pylist()
        if not all(ds.resolve_media(p).is_file() for p in paths):
            return False
    return True


def _store(ds: Any, result: dict[str, Any], render: bool) -> None:
    from coactive.datasets.io import atomic_write_bytes

    tid = result["task_id"]
    for rel, data in result["videos"].items():
        atomic_write_bytes(ds.resolve_media(rel), data)
    if result["renders"] is not None:
        ds.write_table("renders", tid, result["renders"])
    ds.write_table("trajectories", tid, result["trajectories"])
    ds.write_table("features", tid, result["features"])
    # Last: only now is the task done, so a crash anywhere above makes a re-run rebuild it.
    ds.mark_task(
        tid,
        status="done",
        n_candidates=result["features"].num_rows,
        rendered=bool(render and result["renders"] is not None),
        seconds=round(float(result["seconds"]), 3),
    )


def generate(
    out: str | Path,
    tasks: str | list[str] | tuple[str, ...] | None = None,
    per_task: int = DEFAULT_PER_TASK,
    seed: int = 0,
    render: bool = False,
    workers: int | None = None,
    ray_address: str | None = None,
    progress: bool = True,
    *,
    width: int = DEFAULT_WIDTH,
    height: int = DEFAULT_HEIGHT,
    max_retries: int = 2,
    sampler: str = DEFAULT_SAMPLER,
    featurizer: str = DEFAULT_FEATURIZER,
) -> GenerateReport:
    """Build (or resume building) the dataset at ``out``; see the module docstring.

    ``tasks``: None or ``"base"`` (the 16), ``"all"`` (with variants), a comma-separated string
    or a list of ids. ``workers``: CPUs of the local Ray instance (default all), and on a cluster
    the most tasks in flight at once. ``sampler``/``featurizer``: ``module:function`` of the
    planner and feature code (the defaults are the project's own).
    """
    from coactive.datasets.dataset import Dataset
    from coactive.simulation.catalogue import select_tasks

    t0 = time.perf_counter()
    if per_task < 1:
        raise ConfigError(f"per_task must be at least 1, got {per_task}")
    if workers is not None and workers < 1:
        raise ConfigError(f"workers must be at least 1, got {workers}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
    spec = ",".join(tasks) if isinstance(tasks, (list, tuple)) else tasks
    task_ids = [t.task_id for t in select_tasks(spec)]
    if len(set(task_ids)) != len(task_ids):
        raise ConfigError(f"task list names a task twice: {task_ids}")

    # What makes the data: a directory built by other code or parameters refuses to mix.
    generation = {"seed": seed, "per_task": per_task, "sampler": sampler, "featurizer": featurizer}
    ds = Dataset.create(out, generation=generation)
    skipped = tuple(t for t in task_ids if _complete(ds, t, render))
    todo = [t for t in task_ids if t not in skipped]
    done: list[str] = []
    failed: dict[str, str] = {}
    ray_start_s = 0.0
    if todo:
        from coactive.parallel import error_message, ray_map, ray_session

        with ray_session(workers, ray_address) as session:
            ray_start_s = session.start_seconds
            fail_hook = _parse_fail_hook(os.environ.get(FAIL_ENV))
            jobs = (
                (tid, (tid, per_task, seed), dict(
                    render=render, width=width, height=height, sampler=sampler,
                    featurizer=featurizer, fail=fail_hook.get(tid), marker_dir=str(ds.path)))
                for tid in todo
            )
            # On a cluster, at most `workers` tasks in flight; a local instance has that many
            # CPUs already, so Ray's own scheduling limits it.
            in_flight = workers if (workers and not session.started) else None
            bar = _progress_bar(len(todo), progress)
            for res in ray_map(build_task, jobs, max_in_flight=in_flight,
                               max_retries=max_retries):
                if res.ok:
                    _store(ds, res.value, render)
                    done.append(res.key)
                else:
                    failed[res.key] = error_message(res.error)
                bar.update(1)
                bar.set_postfix_str(f"{res.key} {'done' if res.ok else 'FAILED'}")
            bar.close()
    order = {t: i for i, t in enumerate(task_ids)}
    return GenerateReport(
        out=ds.path,
        done=tuple(sorted(done, key=order.get)),
        skipped=skipped,
        failed=failed,
        wall_s=time.perf_counter() - t0,
        ray_start_s=ray_start_s,
    )


def _progress_bar(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(
        total=total,
        desc="generate",
        unit="task",
        disable=not enabled,
        file=sys.stderr,
        dynamic_ncols=True,
    )


__all__ = ["DEFAULT_PER_TASK", "FAIL_ENV", "GenerateReport", "build_task", "generate"]
