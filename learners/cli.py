"""``coactive learners``: the learners a study can name (built-in and plugins), with their
capabilities and where each comes from. Parse, call the registry, print."""

from __future__ import annotations

import argparse
import json

_FLAGS = (("online", "online"), ("needs_trajectories", "trajectories"),
          ("pretrain_from_feedback", "pre-trainable"), ("fit_on_ratings", "fit on ratings"),
          ("regret_bound", "regret bound"))


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "learners", help="the learners a study can name (built-in and plugins)",
        description="List the registered learners with their capabilities and where each "
                    "comes from (built-in, or the installed package whose entry point in the "
                    "group coactive.learners declares it). Every name works in `coactive study "
                    "--algorithms`, study configs and reports.")
    sub = p.add_subparsers(dest="learners_command", metavar="COMMAND")
    ls = sub.add_parser("list", help="the registered learners (also the bare command)")
    ls.add_argument("--json", action="store_true", help="print JSON")
    ls.set_defaults(func=_list)
    p.set_defaults(func=_list, json=False)


def _list(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table

    from coactive.learners.registry import plugin_errors, specs

    rows = [s.describe() for s in specs()]
    errors = plugin_errors()
    if args.json:
        print(json.dumps({"learners": rows, "errors": errors}, indent=2))
        return 0
    table = Table(title="learners")
    for col in ("name", "label", "capabilities", "source"):
        table.add_column(col)
    for r in rows:
        caps = r["capabilities"]
        flags = [text for key, text in _FLAGS if caps.get(key)]
        if not caps.get("online"):
            flags.insert(0, "static (fixed scores)")
        flags += [f"{k} in hindsight" for k in caps.get("hindsight") or {}]
        if r["pretrained"]:
            flags.append(f"pre-trained {r['untrained']}")
        table.add_row(r["name"], r["label"], ", ".join(flags), r["source"])
    console = Console()
    console.print(table)
    for name, why in errors.items():
        console.print(f"[red]plugin {name!r} could not be registered:[/red] {why}")
    return 0


__all__ = ["register"]
