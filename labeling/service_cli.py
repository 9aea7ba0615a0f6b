"""Command line of the labelling service.

- ``coactive label serve --dataset DIR [--host 127.0.0.1] [--port 8000]
  [--ratings-per-trajectory K] [--admin-token TOKEN]``
- ``coactive labellers add NAME --dataset DIR [--admin]`` (prints the new token)
- ``coactive labels stats --dataset DIR [--json]``
- ``coactive labels export --dataset DIR --out FILE.csv|FILE.parquet``

``labeling.cli`` calls :func:`register_label` (for ``serve`` under ``coactive label``) and
:func:`register` (for ``labellers`` and ``labels``). ``python -m coactive.labeling.service_cli``
runs the same commands without the rest of the CLI.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def register_label(label_subparsers: argparse._SubParsersAction) -> None:
    """Add ``serve`` to the sub-commands of ``coactive label``."""
    p = label_subparsers.add_parser(
        "serve", help="run the labelling web service for a dataset",
        description="Serve the labelling page and its HTTP API for the dataset's rendered "
                    "trajectories; human labels land in DIR/labels and DIR/feedback.",
    )
    p.add_argument("--dataset", required=True, type=Path, help="dataset directory")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    p.add_argument("--ratings-per-trajectory", type=int, default=3, metavar="K",
                   help="distinct labellers wanted per trajectory, task or pair (default 3)")
    p.add_argument("--admin-token", default=None,
                   help="an extra token that may read /api/stats (it cannot label)")
    p.add_argument("--lease-seconds", type=float, default=600.0,
                   help="how long a handed-out item stays reserved for its labeller (600)")
    p.add_argument("--flush-interval", type=float, default=5.0, metavar="SECONDS",
                   help="how often the label log becomes Parquet part files (5)")
    p.add_argument("--flush-rows", type=int, default=5000,
                   help="or after this many rows, whichever comes first (5000)")
    p.add_argument("--compact-parts", type=int, default=32,
                   help="merge the service's part files once there are this many (32)")
    p.set_defaults(func=_serve)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``labellers`` and ``labels`` to the top-level ``coactive`` jobs."""
    lab = subparsers.add_parser("labellers", help="manage the labellers of a dataset")
    lab_sub = lab.add_subparsers(dest="labellers_command", metavar="COMMAND")
    add = lab_sub.add_parser("add", help="add a labeller and print their token")
    add.add_argument("name", help="the name labels are attributed to")
    add.add_argument("--dataset", required=True, type=Path, help="dataset directory")
    add.add_argument("--admin", action="store_true", help="may read progress and agreement")
    add.set_defaults(func=_add_labeller)
    lab.set_defaults(func=lambda args: (lab.print_help(), 2)[1])

    labels = subparsers.add_parser("labels", help="label statistics and export")
    labels_sub = labels.add_subparsers(dest="labels_command", metavar="COMMAND")
    st = labels_sub.add_parser("stats", help="counts per labeller and source, ordinal alpha")
    st.add_argument("--dataset", required=True, type=Path, help="dataset directory")
    st.add_argument("--json", action="store_true", help="print JSON instead of a table")
    st.set_defaults(func=_stats)
    ex = labels_sub.add_parser("export", help="write the labels table to CSV or Parquet")
    ex.add_argument("--dataset", required=True, type=Path, help="dataset directory")
    ex.add_argument("--out", required=True, type=Path, help="FILE.csv or FILE.parquet")
    ex.add_argument("--table", choices=("labels", "feedback"), default="labels",
                    help="which table (default labels)")
    ex.set_defaults(func=_export)
    labels.set_defaults(func=lambda args: (labels.print_help(), 2)[1])


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from coactive.labeling.service.app import create_app

    app = create_app(
        args.dataset, ratings_per_trajectory=args.ratings_per_trajectory,
        admin_token=args.admin_token, lease_seconds=args.lease_seconds,
        flush_rows=args.flush_rows, flush_interval_s=args.flush_interval,
        compact_parts=args.compact_parts,
    )
    print(f"labelling service for {args.dataset} on http://{args.host}:{args.port}/", flush=True)
    uvicorn.run(app, host=args.host, port=args.port, log_level="warning", access_log=False)
    return 0


def _add_labeller(args: argparse.Namespace) -> int:
    from coactive.labeling.service.auth import add_labeller

    token = add_labeller(args.dataset, args.name, admin=args.admin)
    print(token)
    return 0


def _stats(args: argparse.Namespace) -> int:
    from coactive.labeling.service.agreement import label_stats
    from coactive.labeling.service.store import read_snapshot

    stats = label_stats(read_snapshot(args.dataset, "labels"),
                        read_snapshot(args.dataset, "feedback"))
    if args.json:
        print(json.dumps(stats, indent=2))
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"labels in {args.dataset}")
    for col in ("labeller", "source", "ratings", "mean rating", "rerank", "pairwise"):
        table.add_column(col)
    for r in stats["labellers"]:
        table.add_row(r["labeller"], r["source"], str(r["ratings"]),
                      "" if r["mean_rating"] is None else f"{r['mean_rating']:.2f}",
                      str(r["rerank"]), str(r["pairwise"]))
    console = Console()
    console.print(table)

    def a(x: float | None) -> str:
        return "undefined (no trajectory rated twice)" if x is None else f"{x:.3f}"

    console.print(f"ratings: {stats['ratings']}, feedback events: {stats['feedback_events']}")
    console.print(f"Krippendorff's alpha (ordinal), all labels: {a(stats['alpha_ordinal'])}")
    for src, s in stats["sources"].items():
        console.print(f"  {src}: {s['ratings']} ratings, alpha {a(s['alpha_ordinal'])}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from coactive.datasets.io import atomic_write_bytes, write_parquet_atomic
    from coactive.errors import ConfigError
    from coactive.labeling.service.store import read_snapshot

    suffix = args.out.suffix.lower()
    if suffix not in (".csv", ".parquet"):
        raise ConfigError(f"--out must end in .csv or .parquet, got {args.out.name!r}")
    table = read_snapshot(args.dataset, args.table)
    if suffix == ".parquet":
        write_parquet_atomic(args.out, table)
    else:
        import io

        import pyarrow.csv as pacsv

        buf = io.BytesIO()
        pacsv.write_csv(table, buf)
        atomic_write_bytes(args.out, buf.getvalue())
    print(f"wrote {table.num_rows} {args.table} rows to {args.out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m coactive.labeling.service_cli label serve ...`` / ``labellers add`` / ``labels
    ...``."""
    from coactive.errors import CoactiveError

    parser = argparse.ArgumentParser(prog="python -m coactive.labeling.service_cli")
    sub = parser.add_subparsers(dest="command", metavar="JOB")
    label = sub.add_parser("label", help="the labelling service")
    register_label(label.add_subparsers(dest="label_command", metavar="COMMAND"))
    register(sub)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except CoactiveError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["main", "register", "register_label"]
