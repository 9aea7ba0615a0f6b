"""The task catalogue: 16 tasks in three activity types, their variants, and a layout that
leaves every task solvable (objects on the counter, apart, clear of the start and goal)."""

from __future__ import annotations

import numpy as np
import pytest

from coactive.simulation.catalogue import BASE_TASKS, OBJECT_SWAP, catalogue, get_task, select_tasks
from coactive.simulation.tasks import ACTIVITIES, ATTRIBUTES


def test_sixteen_base_tasks_in_the_three_activity_types():
    assert len(BASE_TASKS) == 16
    ids = [t.task_id for t in BASE_TASKS]
    assert len(set(ids)) == 16
    counts = {a: sum(t.activity == a for t in BASE_TASKS) for a in ACTIVITIES}
    assert counts == {"manipulation": 5, "environment": 6, "human": 5}
    for t in BASE_TASKS:
        assert (t.person is not None) == (t.activity == "human"), t.task_id
        assert t.objects, t.task_id
        assert set(t.item.attributes) <= set(ATTRIBUTES)


def test_variants_say_what_they_vary():
    allt = catalogue(include_variants=True)
    assert len(allt) == 64
    for base in BASE_TASKS:
        obj, env, both = (get_task(f"{base.task_id}~{k}") for k in ("object", "env", "both"))
        assert obj.item.name == OBJECT_SWAP[base.task_id] != base.item.name
        assert [o.pose for o in obj.objects] == [o.pose for o in base.objects]
        assert env.item == base.item
        assert [o.pose for o in env.objects] != [o.pose for o in base.objects]
        assert env.start != base.start
        assert both.item == obj.item and [o.pose for o in both.objects] == [
            o.pose for o in env.objects
        ]
        assert all(v.variant_of == base.task_id for v in (obj, env, both))
    assert select_tasks("all") == allt and select_tasks(None) == BASE_TASKS


def _footprint(shape, pos):
    hx = shape.size[0] / 2 if shape.kind == "box" else shape.size[0]
    hy = shape.size[1] / 2 if shape.kind == "box" else shape.size[0]
    return np.array([pos[0] - hx, pos[0] + hx, pos[1] - hy, pos[1] + hy])


@pytest.mark.parametrize("task", catalogue(include_variants=True), ids=lambda t: t.task_id)
def test_layout_leaves_room(task):
    c = task.counter
    x0, x1 = c.center[0] - c.size[0] / 2, c.center[0] + c.size[0] / 2
    boxes = []
    for o in task.objects:
        f = _footprint(o.shape, o.pose.position)
        assert x0 <= f[0] and f[1] <= x1, f"{o.name} hangs over the counter edge"
        assert abs(o.pose.position[2] - o.shape.half_height - c.top_z) < 1e-9, f"{o.name} floats"
        boxes.append(f)
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            a, b = boxes[i], boxes[j]
            overlap = (
                a[0] < b[1] + 0.015
                and b[0] < a[1] + 0.015
                and a[2] < b[3] + 0.015
                and b[2] < a[3] + 0.015
            )
            assert not overlap, f"objects {i} and {j} are closer than 1.5 cm"
    for pose in (task.start, task.goal):
        item = _footprint(task.item.shape, pose.position)
        for o, f in zip(task.objects, boxes, strict=True):
            clear = (
                item[1] + 0.02 <= f[0]
                or f[1] + 0.02 <= item[0]
                or item[3] + 0.02 <= f[2]
                or f[3] + 0.02 <= item[2]
            )
            assert clear, f"{o.name} within 2 cm of the item at {pose.position}"
        assert pose.position[2] - task.item.shape.half_height > c.top_z  # lifted off the counter
