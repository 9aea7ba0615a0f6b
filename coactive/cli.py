"""The ``coactive`` command line: parses arguments and calls library functions.

Each pipeline stage registers its own sub-commands from a ``<package>.cli`` module with a
``register(subparsers)`` function, so this file stays a thin dispatcher. Heavy imports
(SAPIEN, Ray, OMPL) happen inside the handlers, keeping ``coactive --help`` fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from coactive import __version__
from coactive.errors import CoactiveError

# Order here is the order in `coactive --help`.
_STAGE_CLIS = (
    "coactive.simulation.cli",
    "coactive.datasets.cli",
    "coactive.labeling.cli",
    "coactive.learners.cli",
    "coactive.reports.cli",
    "coactive.check_cli",
    "coactive.demo",
    "coactive.reproduce",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="coactive",
        description=(
            "Simulated-user data labelling and benchmarking for learning robot trajectory "
            "preferences from coactive feedback (Jain et al., NIPS 2013)."
        ),
    )
    parser.add_argument("--version", action="version", version=f"coactive {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="JOB", title="jobs")
    for name in _STAGE_CLIS:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0 if args.command is None else 2
    try:
        rc = args.func(args)
    except CoactiveError as exc:
        print(f"coactive {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `coactive tasks --json | head`: the reader left, not an error
        sys.stderr.close()
        return 0
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
