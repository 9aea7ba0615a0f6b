"""``coactive tasks`` and ``coactive sample``: the checkout catalogue and candidate trajectories.

Thin handlers: parse, call :mod:`coactive.simulation.catalogue` /
:mod:`coactive.simulation.planner`, print. Pinocchio, coal and OMPL are imported when a handler
first plans, so ``coactive --help`` stays fast. ``coactive render`` lives in
:mod:`coactive.simulation.render_cli` and is registered from here.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from coactive.errors import ConfigError
from coactive.simulation import render_cli
from coactive.simulation.catalogue import catalogue, get_task
from coactive.simulation.planner import sample_candidates
from coactive.simulation.rotations import tilt
from coactive.simulation.world import world_for


def register(subparsers) -> None:
    """Add ``tasks``, ``sample`` and ``render`` to the command line."""
    p = subparsers.add_parser(
        "tasks",
        help="print the checkout task catalogue",
        description="Print the checkout tasks: id, activity type, item and its attributes, "
        "the surrounding objects and theirs, and whether a person stands at the counter.",
    )
    p.add_argument(
        "--all",
        action="store_true",
        help="include the generalisation variants (~object, ~env, ~both)",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_tasks)

    s = subparsers.add_parser(
        "sample",
        help="sample candidate trajectories for a task and summarise them",
        description="Sample N diverse, collision-free candidate trajectories (OMPL, seeded) for a "
        "task and print one line per trajectory.",
    )
    s.add_argument("--task", required=True, help="task id, e.g. h01-knife (see `coactive tasks`)")
    s.add_argument("-n", type=int, default=8, help="number of trajectories (default 8)")
    s.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    s.add_argument(
        "--time-limit", type=float, default=1.0, help="planning seconds per candidate (default 1)"
    )
    s.add_argument("--json", action="store_true", help="print JSON instead of a table")
    s.set_defaults(func=_sample)

    render_cli.register(subparsers)


def _attrs(attributes) -> str:
    return ", ".join(attributes) if attributes else "-"


def task_rows(include_variants: bool) -> list[dict]:
    """The catalogue as plain records (what ``coactive tasks --json`` prints)."""
    rows = []
    for t in catalogue(include_variants=include_variants):
        rows.append(
            {
                "id": t.task_id,
                "activity": t.activity,
                "item": t.item.name,
                "item_attributes": list(t.item.attributes),
                "objects": [{"name": o.name, "attributes": list(o.attributes)} for o in t.objects],
                "person": t.person is not None,
                "variant_of": t.variant_of,
                "description": t.description,
            }
        )
    return rows


def _tasks(args: argparse.Namespace) -> int:
    rows = task_rows(args.all)
    if args.json:
        json.dump(rows, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"coactive checkout tasks ({len(rows)})")
    for col in (
        "id",
        "activity",
        "item (attributes)",
        "surrounding objects (attributes)",
        "person",
    ):
        table.add_column(col)
    for r in rows:
        objects = "; ".join(f"{o['name']} ({_attrs(o['attributes'])})" for o in r["objects"]) or "-"
        table.add_row(
            r["id"],
            r["activity"],
            f"{r['item']} ({_attrs(r['item_attributes'])})",
            objects,
            "yes" if r["person"] else "no",
        )
    Console(width=160).print(table)
    return 0


def _sample(args: argparse.Namespace) -> int:
    if args.n < 1:
        raise ConfigError(f"-n must be at least 1, got {args.n}")
    task = get_task(args.task)
    t0 = time.perf_counter()
    trajs = sample_candidates(task, args.n, args.seed, time_limit=args.time_limit)
    elapsed = time.perf_counter() - t0
    scene = world_for(task).scene
    rows = []
    for t in trajs:
        p = t.item_poses
        tilt_deg = np.degrees(tilt(p[:, 3:]))
        rows.append(
            {
                "id": t.trajectory_id,
                "family": t.family,
                "planner": t.planner,
                "seed": t.seed,
                "waypoints": t.n_waypoints,
                "duration_s": round(t.duration, 2),
                "max_tilt_deg": round(float(tilt_deg.max()), 1),
                "peak_height_m": round(float(p[:, 2].max() - task.counter.top_z), 3),
                "min_person_m": (
                    round(float(scene.person_distance(p).min()), 3) if task.person else None
                ),
                "over_objects": bool(scene.objects_below(p).any()) if task.objects else False,
                "planning_ms": round(1000 * t.meta.get("planning_time_s", 0.0), 1),
            }
        )
    if args.json:
        json.dump(rows, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(
        title=f"{task.task_id}: {len(trajs)} candidates, seed {args.seed}, {elapsed:.2f} s"
    )
    cols = (
        "id",
        "family",
        "planner",
        "waypoints",
        "duration_s",
        "max_tilt_deg",
        "peak_height_m",
        "min_person_m",
        "over_objects",
        "planning_ms",
    )
    for c in cols:
        table.add_column(c)
    for r in rows:
        table.add_row(*("-" if r[c] is None else str(r[c]) for c in cols))
    Console(width=160).print(table)
    return 0


__all__ = ["register", "task_rows"]
