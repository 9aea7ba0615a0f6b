"""``coactive generate``: build the candidate-set dataset (parse, call, print)."""

from __future__ import annotations

import argparse
import sys


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "generate",
        help="sample, featurise and optionally render the candidate set into a dataset directory",
        description=(
            "Plan candidate trajectories for each checkout task, compute their features and "
            "(with --render) render videos, one Ray task per task, into a Parquet dataset. "
            "Re-running into the same directory resumes; the same seed gives the same dataset."
        ),
    )
    p.add_argument("--out", required=True, help="dataset directory (created or resumed)")
    p.add_argument(
        "--tasks",
        default=None,
        help="'base' (default: the 16 tasks), 'all' (with variants) or ID,ID,...",
    )
    p.add_argument("--per-task", type=int, default=80, help="candidates per task (default 80)")
    p.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    p.add_argument("--render", action="store_true", help="also render one video per candidate")
    p.add_argument("--width", type=int, default=320, help="video width (default 320)")
    p.add_argument("--height", type=int, default=240, help="video height (default 240)")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="CPUs for a local Ray (default all); on a cluster, tasks in flight",
    )
    p.add_argument(
        "--ray-address",
        default=None,
        help="join this Ray cluster (default: $RAY_ADDRESS, else start Ray locally)",
    )
    p.add_argument("--retries", type=int, default=2, help="retries of a failing task (default 2)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    # Alternative planner / feature implementations, as module:function.
    p.add_argument("--sampler", default=None, help=argparse.SUPPRESS)
    p.add_argument("--featurizer", default=None, help=argparse.SUPPRESS)
    p.set_defaults(func=_generate)


def _generate(args: argparse.Namespace) -> int:
    from coactive.datasets import build

    extra = {}
    if args.sampler:
        extra["sampler"] = args.sampler
    if args.featurizer:
        extra["featurizer"] = args.featurizer
    report = build.generate(
        args.out,
        tasks=args.tasks,
        per_task=args.per_task,
        seed=args.seed,
        render=args.render,
        workers=args.workers,
        ray_address=args.ray_address,
        progress=not args.no_progress,
        width=args.width,
        height=args.height,
        max_retries=args.retries,
        **extra,
    )
    print(report.summary())
    if not report.ok:
        print(
            f"coactive generate: {len(report.failed)} task(s) failed: "
            f"{', '.join(sorted(report.failed))}; re-run the same command to retry them",
            file=sys.stderr,
        )
        return 1
    return 0


__all__ = ["register"]
