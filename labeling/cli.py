"""``coactive label ...`` (simulated labelling; the web service for people comes from
:mod:`coactive.labeling.service_cli`) and ``coactive users`` (the registered simulated users).
Parse, call library functions, print."""

from __future__ import annotations

import argparse
import json

from coactive.labeling import service_cli


def register(subparsers: argparse._SubParsersAction) -> None:
    label = subparsers.add_parser(
        "label", help="label trajectories: simulated users or the web service"
    )
    label_sub = label.add_subparsers(dest="label_command", metavar="COMMAND")
    sim = label_sub.add_parser(
        "simulate",
        help="rate every candidate 1-5 with a simulated user",
        description=(
            "Rate every candidate trajectory of a dataset on a 1-5 Likert scale with a simulated "
            "user (the expert, judging geometry and attributes, with a persona; a linear user "
            "with hidden weights drawn from --seed; or a plugin's, see `coactive users list`) "
            "and append the ratings to the labels table."
        ),
    )
    sim.add_argument("--dataset", required=True, help="dataset directory")
    sim.add_argument("--user", default="expert",
                     help="a registered simulated user (default: expert)")
    sim.add_argument("--persona", default="default",
                     help="persona, for users that take one (default: default)")
    sim.add_argument("--seed", type=int, default=0, help="labeller seed (and w* for --user linear)")
    sim.add_argument(
        "--noise",
        type=float,
        default=0.1,
        help="rating noise, in units of the task's score spread (default 0.1)",
    )
    sim.add_argument("--bias", type=float, default=0.0, help="rating bias in points (default 0)")
    sim.add_argument("--tasks", default=None, help="ID,ID,... (default every task)")
    sim.set_defaults(func=_simulate)
    label.set_defaults(func=lambda args: (label.print_help(), 2)[1])
    service_cli.register_label(label_sub)
    service_cli.register(subparsers)

    users = subparsers.add_parser(
        "users", help="the simulated users a study can name (built-in and plugins)",
        description="List the registered simulated users with their capabilities and where "
                    "each comes from (built-in, or the installed package whose entry point "
                    "in the group coactive.users declares it).")
    users_sub = users.add_subparsers(dest="users_command", metavar="COMMAND")
    ls = users_sub.add_parser("list", help="the registered users (also the bare command)")
    ls.add_argument("--json", action="store_true", help="print JSON")
    ls.set_defaults(func=_users_list)
    users.set_defaults(func=_users_list, json=False)


def _simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from coactive.datasets import Dataset
    from coactive.errors import ConfigError
    from coactive.labeling.likert import label_dataset, rating_histogram
    from coactive.labeling.registry import spec

    user = spec(args.user)
    known = user.personas()
    if user.capabilities.personas and known and args.persona not in known:
        raise ConfigError(f"unknown persona {args.persona!r} of user {args.user!r}; known: "
                          f"{', '.join(known)}")
    ds = Dataset(args.dataset)
    tasks = None if args.tasks is None else [t for t in args.tasks.split(",") if t]
    table = label_dataset(
        ds,
        args.user,
        persona=args.persona,
        seed=args.seed,
        noise=args.noise,
        bias=args.bias,
        task_ids=tasks,
    )
    ratings = np.asarray(table.column("rating").to_numpy())
    n_tasks = len(set(table.column("task_id").to_pylist()))
    labeller = table.column("labeller")[0].as_py() if table.num_rows else "-"
    print(f"labelled {table.num_rows} trajectories of {n_tasks} tasks as {labeller}")
    hist = rating_histogram(ratings)
    for k in range(1, 6):
        print(f"  {k}: {hist[k]:6d}  {'#' * round(40 * hist[k] / max(1, table.num_rows))}")
    return 0


__all__ = ["register"]


_USER_FLAGS = (("realisable", "realisable"), ("true_scores", "true scores"),
               ("myopia", "myopia"), ("personas", "personas"), ("seeded", "seeded"),
               ("needs_trajectories", "trajectories"))


def _users_list(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table

    from coactive.labeling.registry import plugin_errors, specs

    rows = [s.describe() for s in specs()]
    errors = plugin_errors()
    if args.json:
        print(json.dumps({"users": rows, "errors": errors}, indent=2))
        return 0
    table = Table(title="simulated users")
    for col in ("name", "label", "capabilities", "source", "description"):
        table.add_column(col)
    for r in rows:
        caps = r["capabilities"]
        flags = [text for key, text in _USER_FLAGS if caps.get(key)]
        if caps.get("noise"):
            flags.append("noise " + ", ".join(f"{k}={v:g}" for k, v in caps["noise"].items()))
        table.add_row(r["name"], r["label"], ", ".join(flags) or "-", r["source"],
                      r["description"])
    console = Console()
    console.print(table)
    for name, why in errors.items():
        console.print(f"[red]plugin {name!r} could not be registered:[/red] {why}")
    return 0
