"""``coactive label ...`` (simulated labelling; the web service for people comes from
:mod:`coactive.labeling.service_cli`) and ``coactive users`` (the registered simulated users).
Parse, call library functions, print."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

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
    sim.add_argument("--persona", default=None,
                     help="persona, for users that take one: built in, or fitted to a person "
                          "(DIR/personas/NAME.json, `coactive users fit`) (default: default)")
    sim.add_argument("--persona-file", default=None, type=Path,
                     help="a persona file (`coactive users fit` of another dataset); its "
                          "persona is used unless --persona names another")
    sim.add_argument("--seed", type=int, default=0, help="labeller seed (and w* for --user linear)")
    sim.add_argument(
        "--noise",
        type=float,
        default=None,
        help="rating noise, in units of the task's score spread (default: a fitted persona's, "
             "else 0.1)",
    )
    sim.add_argument("--bias", type=float, default=None,
                     help="rating bias in points (default: a fitted persona's, else 0)")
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
    cmp_ = users_sub.add_parser(
        "compare", help="how well each simulated user and persona orders what people rated",
        description="For every registered simulated user and persona (built in, and the "
                    "dataset's own persona files), Kendall's tau and Spearman's rho between its "
                    "scores and each person's ratings, per task and overall with 95% intervals "
                    "over tasks, and Krippendorff's alpha of its Likert ratings with theirs. "
                    "One line per person names the closest persona. Writes a table and a plot.")
    cmp_.add_argument("--dataset", required=True, type=Path, help="dataset directory")
    cmp_.add_argument("--with", dest="with_", default="human", metavar="SOURCE",
                      help="human (each person, and their mean) or human:NAME (default human)")
    cmp_.add_argument("--persona-file", dest="persona_files", action="append", default=[],
                      type=Path, metavar="FILE", help="compare this persona file too")
    cmp_.add_argument("--out", type=Path, default=None,
                      help="where users-compare.json and .png go (default DIR/reports)")
    cmp_.add_argument("--json", action="store_true", help="print JSON")
    cmp_.set_defaults(func=_users_compare)
    fit = users_sub.add_parser(
        "fit", help="fit a persona of the simulated expert to a person's ratings",
        description="Fit the expert's term weights (and thresholds where the ratings pin them "
                    "down) and the Likert labeller's noise and thresholds to a person's ratings, "
                    "check it on held-out tasks against the default persona, and save it as "
                    "DIR/personas/NAME.json: then `coactive study --user expert --persona NAME` "
                    "and `coactive label simulate --persona NAME` use it.")
    fit.add_argument("--dataset", required=True, type=Path, help="dataset directory")
    fit.add_argument("--from", dest="from_", required=True, metavar="SOURCE",
                     help="human:NAME (one person) or human (everyone's mean)")
    fit.add_argument("--name", required=True, help="the new persona's name")
    fit.add_argument("--held-out", type=float, default=0.3,
                     help="share of the person's tasks kept out of the fit to check it (0.3)")
    fit.add_argument("--seed", type=int, default=0, help="seed of the held-out split (0)")
    fit.add_argument("--overwrite", action="store_true", help="replace an existing persona file")
    fit.add_argument("--out", type=Path, default=None,
                     help="write the persona file here instead of DIR/personas/NAME.json")
    fit.set_defaults(func=_users_fit)
    users.set_defaults(func=_users_list, json=False)


def _simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from coactive.datasets import Dataset
    from coactive.errors import ConfigError
    from coactive.labeling.likert import label_dataset, rating_histogram
    from coactive.labeling.persona_files import find_persona, load_persona_file
    from coactive.labeling.registry import spec

    user = spec(args.user)
    ds = Dataset(args.dataset)
    files = [args.persona_file] if args.persona_file is not None else []
    persona = args.persona
    if persona is None:
        persona = load_persona_file(args.persona_file).name if files else "default"
    fitted = find_persona(persona, [ds.path, *files]) if user.capabilities.personas else None
    known = user.personas()
    if user.capabilities.personas and known and persona not in known and fitted is None:
        raise ConfigError(f"unknown persona {persona!r} of user {args.user!r}; known: "
                          f"{', '.join(known)}, or a persona file in {ds.path}/personas")
    profile = fitted.likert if fitted is not None else None
    noise = args.noise if args.noise is not None else (
        profile.noise if profile is not None else 0.1)
    bias = args.bias if args.bias is not None else (profile.bias if profile is not None else 0.0)
    tasks = None if args.tasks is None else [t for t in args.tasks.split(",") if t]
    table = label_dataset(
        ds,
        args.user,
        persona=persona,
        seed=args.seed,
        noise=noise,
        bias=bias,
        task_ids=tasks,
        thresholds=None if profile is None else profile.thresholds,
        persona_files=files,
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
               ("needs_trajectories", "trajectories"), ("ratings", "people's ratings"))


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
        if not caps.get("edits", True):
            flags.append("no zero-G edits")
        if caps.get("noise"):
            flags.append("noise " + ", ".join(f"{k}={v:g}" for k, v in caps["noise"].items()))
        table.add_row(r["name"], r["label"], ", ".join(flags) or "-", r["source"],
                      r["description"])
    console = Console()
    console.print(table)
    for name, why in errors.items():
        console.print(f"[red]plugin {name!r} could not be registered:[/red] {why}")
    return 0


def _users_compare(args: argparse.Namespace) -> int:
    import sys

    from rich.console import Console
    from rich.table import Table

    from coactive.atomic import atomic_write_json
    from coactive.datasets import Dataset
    from coactive.labeling.personas_fit import compare_users, plot_compare

    ds = Dataset(args.dataset)
    res = compare_users(ds.path, args.with_, search=args.persona_files,
                        progress=lambda text: print(text, file=sys.stderr, flush=True))
    out = args.out if args.out is not None else ds.path / "reports"
    data = {"with": args.with_, "rows": [r.as_dict() for r in res.rows],
            "closest": {p: r.candidate.label for p, r in res.closest.items()},
            "skipped": dict(res.skipped)}
    atomic_write_json(out / "users-compare.json", data)
    plot = plot_compare(res, out / "users-compare.png")
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    console = Console()
    for person, best in res.closest.items():
        table = Table(title=f"{person}: {best.ratings} ratings in {best.tasks} tasks")
        for col in ("user:persona", "Kendall tau (95% CI)", "Spearman rho (95% CI)", "alpha"):
            table.add_column(col)
        mine = sorted((r for r in res.rows if r.person == person), key=lambda r: -r.tau[0])
        for r in mine:
            table.add_row(r.candidate.label, f"{r.tau[0]:.2f} [{r.tau[1]:.2f}, {r.tau[2]:.2f}]",
                          f"{r.rho[0]:.2f} [{r.rho[1]:.2f}, {r.rho[2]:.2f}]",
                          "-" if r.alpha is None else f"{r.alpha:.2f}")
        console.print(table)
    for person, best in res.closest.items():
        print(f"{person}: closest persona: {best.candidate.label} (Kendall tau "
              f"{best.tau[0]:.2f}, Spearman rho {best.rho[0]:.2f})")
    for what, why in res.skipped.items():
        print(f"not compared: {what}: {why}")
    print(f"wrote {out / 'users-compare.json'} and {plot}")
    return 0


def _users_fit(args: argparse.Namespace) -> int:
    import sys

    from coactive.datasets import Dataset
    from coactive.errors import ConfigError
    from coactive.labeling.persona_files import persona_path, save_persona
    from coactive.labeling.personas_fit import fit_persona

    ds = Dataset(args.dataset)
    path = args.out if args.out is not None else persona_path(ds.path, args.name)
    if path.exists() and not args.overwrite:  # before the work, not after
        raise ConfigError(f"{path} exists; choose another --name or pass --overwrite")
    res = fit_persona(ds.path, args.from_, args.name, held_out=args.held_out, seed=args.seed,
                      progress=lambda text: print(text, file=sys.stderr, flush=True))
    save_persona(path, res.persona_file, overwrite=args.overwrite)
    p = res.persona_file.persona
    lk = res.persona_file.likert
    print(f"persona {p.name!r} fitted to {res.persona_file.fit['source']} on "
          f"{len(res.train_tasks)} tasks: " + ", ".join(
              f"{k} {v:.2f}" for k, v in dict(p.scale).items()))
    for name, note in res.thresholds.items():
        print(f"  {name}: {note}")
    if lk is not None:
        print(f"  Likert: noise {lk.noise:.3f}, thresholds "
              + ", ".join(f"{x:.2f}" for x in lk.thresholds or ()))
    if res.held_out:
        f, d = res.held_out["fitted"], res.held_out["default"]
        print(f"held-out tasks ({', '.join(res.held_out_tasks)}): Kendall tau {f['tau']:.2f} "
              f"(default persona {d['tau']:.2f}), Spearman rho {f['rho']:.2f} "
              f"(default {d['rho']:.2f})")
    print(f"wrote {path}; use it with `coactive study --user expert --persona {p.name}` or "
          f"`coactive label simulate --persona {p.name}`")
    return 0
