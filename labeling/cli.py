"""``coactive label ...``: simulated labelling (and, from ``labeling.service_cli``, the web
service for people). Parse, call library functions, print."""

from __future__ import annotations

import argparse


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
            "user (the expert, judging geometry and attributes, with a persona; or a linear user "
            "with hidden weights drawn from --seed) and append the ratings to the labels table."
        ),
    )
    sim.add_argument("--dataset", required=True, help="dataset directory")
    sim.add_argument(
        "--user", choices=("expert", "linear"), default="expert", help="preference model"
    )
    sim.add_argument("--persona", default="default", help="expert persona (default: default)")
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
    try:
        from coactive.labeling import service_cli
    except ModuleNotFoundError as exc:
        if exc.name != "coactive.labeling.service_cli":
            raise
    else:
        service_cli.register_label(label_sub)
        service_cli.register(subparsers)


def _simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from coactive.datasets import Dataset
    from coactive.labeling.likert import label_dataset, rating_histogram
    from coactive.labeling.preferences import PERSONAS

    if args.user == "expert" and args.persona not in PERSONAS:
        print(f"unknown persona {args.persona!r}; known: {', '.join(PERSONAS)}")
        return 2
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
