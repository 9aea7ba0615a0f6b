"""Command line of the labelling service.

- ``coactive label serve --dataset DIR [--host 127.0.0.1] [--port 8000]
  [--ratings-per-trajectory K] [--admin-token TOKEN] [--repeat-fraction F]``
- ``coactive labellers add NAME --dataset DIR [--admin]`` (prints the new token)
- ``coactive labels stats --dataset DIR [--json]``
- ``coactive labels quality --dataset DIR [--out DIR] [--json]``: per labeller bias, scale,
  agreement with the consensus and self-consistency on repeats (a table and a plot)
- ``coactive labels export --dataset DIR --out FILE.csv|FILE.parquet`` (a table), or
  ``--format jsonl|pairs`` (preferences for other tools, :mod:`coactive.labeling.export`)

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
    p.add_argument("--repeat-fraction", type=float, default=0.05, metavar="F",
                   help="share of Likert units that re-show, unannounced, a trajectory the "
                        "labeller already rated, for test-retest agreement (default 0.05)")
    p.add_argument("--repeat-seed", type=int, default=None,
                   help="seed of which trajectories are repeated and when (default: random)")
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
    q = labels_sub.add_parser(
        "quality", help="per labeller: bias, scale, agreement, self-consistency on repeats",
        description="How each person rates: their count, bias and scale against the others "
                    "(relative to the average labeller), agreement with the consensus of the "
                    "others, and test-retest agreement on the trajectories the service "
                    "re-showed them (label serve --repeat-fraction). Writes a table and a plot.")
    q.add_argument("--dataset", required=True, type=Path, help="dataset directory")
    q.add_argument("--out", type=Path, default=None,
                   help="where labels-quality.json and .png go (default DIR/reports)")
    q.add_argument("--json", action="store_true", help="print JSON instead of a table")
    q.set_defaults(func=_quality)
    ex = labels_sub.add_parser(
        "export", help="write labels or feedback as a table, or preferences for other tools",
        description="Write the labels or feedback table to CSV or Parquet; or, with --format "
                    "jsonl|pairs, every preference judgement (human and simulated): JSON lines "
                    "with ids, phi, the judgement and who made it, or trajectory pairs with a "
                    "preference in [0, 1] in the layout of imitation's preference datasets "
                    "(see coactive.labeling.export for the lines that load it there).")
    ex.add_argument("--dataset", required=True, type=Path, help="dataset directory")
    ex.add_argument("--out", required=True, type=Path,
                    help="FILE.csv or FILE.parquet (tables), FILE.jsonl, FILE.parquet (pairs)")
    ex.add_argument("--table", choices=("labels", "feedback"), default="labels",
                    help="which table (default labels)")
    ex.add_argument("--format", choices=("table", "jsonl", "pairs"), default="table",
                    dest="fmt", help="table (default), jsonl or pairs")
    ex.set_defaults(func=_export)
    labels.set_defaults(func=lambda args: (labels.print_help(), 2)[1])


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from coactive.labeling.service.app import create_app

    app = create_app(
        args.dataset, ratings_per_trajectory=args.ratings_per_trajectory,
        admin_token=args.admin_token, lease_seconds=args.lease_seconds,
        flush_rows=args.flush_rows, flush_interval_s=args.flush_interval,
        compact_parts=args.compact_parts, repeat_fraction=args.repeat_fraction,
        repeat_seed=args.repeat_seed,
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


def _quality(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from coactive.datasets import Dataset
    from coactive.datasets.io import atomic_write_json
    from coactive.labeling.quality import fmt, labeller_quality, plot_quality
    from coactive.labeling.sources import read_labels

    ds = Dataset(args.dataset)
    rows, summary = labeller_quality(read_labels(ds.path))
    out = args.out if args.out is not None else ds.path / "reports"
    data = {"labellers": [asdict(r) for r in rows], **summary}
    atomic_write_json(out / "labels-quality.json", data)
    plot = plot_quality(rows, out / "labels-quality.png")
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"labeller quality in {args.dataset}")
    for col in ("labeller", "ratings", "bias", "scale", "rho vs others", "|diff| vs others",
                "repeats", "same on repeat", "retest alpha"):
        table.add_column(col)
    for r in rows:
        table.add_row(r.labeller, str(r.ratings),
                      f"{r.bias:+.2f}" + ("" if r.calibrated else " (not fitted)"),
                      f"{r.scale:.2f}", fmt(r.rho_consensus), fmt(r.mae_consensus),
                      str(r.repeats), fmt(r.exact_repeat), fmt(r.alpha_repeat))
    console = Console()
    console.print(table)
    agree = summary["agreement"]
    alpha = "undefined" if agree["alpha"] is None else f"{agree['alpha']:.3f}"
    console.print(f"agreement between labellers: Krippendorff's alpha (ordinal) {alpha} over "
                  f"{agree['trajectories']} trajectories rated by two or more of "
                  f"{agree['people']} people")
    console.print("bias: rating points relative to the mean rating (the average labeller, "
                  "when everyone rated the same trajectories); scale: spread relative to the "
                  "average labeller (1)")
    console.print(f"wrote {out / 'labels-quality.json'} and {plot}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from coactive.datasets.io import atomic_write_bytes, write_parquet_atomic
    from coactive.errors import ConfigError
    from coactive.labeling.service.store import read_snapshot

    if args.fmt != "table":
        from coactive.datasets import Dataset
        from coactive.labeling.export import export

        res = export(Dataset(args.dataset), args.out, args.fmt)
        skipped = f" ({res.left_out} left out: trajectories not in the dataset)" \
            if res.left_out else ""
        print(f"wrote {res.written} preference judgements ({args.fmt}) to {res.path}{skipped}")
        return 0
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
