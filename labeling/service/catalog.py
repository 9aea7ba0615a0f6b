"""What the labelling service offers: the rendered trajectories of a dataset, by task.

Read from the dataset's ``renders`` table (one row per trajectory with a video, in the
planner's order within each task); what a labeller is told about a task (the item and its
attributes, what stands around it, whether a person is near) comes from
:func:`coactive.simulation.catalogue.get_task`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from coactive.errors import DatasetError, UnknownTaskError


@dataclass(frozen=True)
class Clip:
    """One rendered trajectory."""

    trajectory_id: str
    """The trajectory's id (unique in the dataset)."""
    task_id: str
    """The task it belongs to."""
    video_path: str
    """The video, relative to the dataset directory."""
    rank: int
    """Its position (0-based) in the task's default ranking: the planner's order."""


def task_info(task_id: str) -> dict[str, Any]:
    """What the page shows about a task: item, attributes, surroundings, person."""
    from coactive.simulation.catalogue import get_task

    try:
        task = get_task(task_id)
    except UnknownTaskError:  # a dataset of tasks this version's catalogue does not know
        return {"task_id": task_id, "description": "", "activity": "", "item": task_id,
                "attributes": [], "objects": [], "person_near": False}
    return {
        "task_id": task_id,
        "description": task.description,
        "activity": task.activity,
        "item": task.item.name,
        "attributes": list(task.item.attributes),
        "objects": [{"name": o.name, "attributes": list(o.attributes)} for o in task.objects],
        "person_near": task.person is not None,
    }


class Catalog:
    """The clips of a dataset, by id and by task (tasks in catalogue order)."""

    def __init__(self, clips: list[Clip]):
        self.by_id: dict[str, Clip] = {}
        for c in clips:
            if c.trajectory_id in self.by_id:
                raise DatasetError(f"trajectory {c.trajectory_id!r} has two renders")
            self.by_id[c.trajectory_id] = c
        from coactive.simulation.catalogue import catalogue

        # Base tasks in catalogue order, each followed by its variants (``<base>~kind``).
        order = {t.task_id: i for i, t in enumerate(catalogue())}
        tasks: dict[str, list[Clip]] = {}
        for c in clips:
            tasks.setdefault(c.task_id, []).append(c)
        self.tasks: dict[str, list[Clip]] = {
            t: sorted(tasks[t], key=lambda c: c.rank)
            for t in sorted(tasks, key=lambda t: (order.get(t.split('~')[0], len(order)), t))
        }
        self._info: dict[str, dict[str, Any]] = {}

    @classmethod
    def from_dataset(cls, dataset_dir: str | os.PathLike[str]) -> Catalog:
        from coactive.datasets.dataset import Dataset

        renders = Dataset(Path(dataset_dir)).read_renders()
        ranks: dict[str, int] = {}
        clips = []
        for tid, task, path in zip(
            renders.column("trajectory_id").to_pylist(),
            renders.column("task_id").to_pylist(),
            renders.column("video_path").to_pylist(),
            strict=True,
        ):
            clips.append(Clip(tid, task, path, ranks.get(task, 0)))
            ranks[task] = ranks.get(task, 0) + 1
        return cls(clips)

    def info(self, task_id: str) -> dict[str, Any]:
        if task_id not in self._info:
            self._info[task_id] = task_info(task_id)
        return self._info[task_id]

    def trajectory_ids(self) -> list[str]:
        """Every clip, task by task in catalogue order, planner order within a task."""
        return [c.trajectory_id for clips in self.tasks.values() for c in clips]

    def pairs(self) -> list[tuple[str, str]]:
        """Every pair of clips of the same task, interleaved across tasks (first pair of every
        task, then the second, ...) so that consecutive pairs show different tasks."""
        per_task = []
        for clips in self.tasks.values():
            ids = [c.trajectory_id for c in clips]
            per_task.append([(a, b) for i, a in enumerate(ids) for b in ids[i + 1:]])
        out = []
        for k in range(max((len(p) for p in per_task), default=0)):
            out.extend(p[k] for p in per_task if k < len(p))
        return out


__all__ = ["Catalog", "Clip", "task_info"]
