"""``coactive render``: sample candidate trajectories for a task and render them to videos.

Registered by :mod:`coactive.simulation.cli`; SAPIEN, OMPL and PyAV are imported when the handler
runs, so ``coactive --help`` stays fast.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from coactive.errors import ConfigError
from coactive.simulation.catalogue import get_task
from coactive.simulation.planner import sample_candidates
from coactive.simulation.render import CODECS, CheckoutRenderer


def register(subparsers) -> None:
    """Add the ``render`` job to the ``coactive`` command line."""
    p = subparsers.add_parser(
        "render",
        help="sample candidate trajectories for a task and render each to a video",
        description=(
            "Sample N candidate trajectories for a task (seeded) and render each into a video "
            "file from the documented fixed camera (simulation.render.DEFAULT_CAMERA)."
        ),
    )
    p.add_argument("--task", required=True, help="task id, e.g. h01-knife (see `coactive tasks`)")
    p.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    p.add_argument("-n", type=int, default=1, help="number of trajectories (default 1)")
    p.add_argument("--out", type=Path, required=True, help="directory to write videos into")
    p.add_argument("--width", type=int, default=320, help="frame width in pixels (even)")
    p.add_argument("--height", type=int, default=240, help="frame height in pixels (even)")
    p.add_argument("--fps", type=int, default=15, help="frames per second")
    p.add_argument("--codec", choices=("vp9", "h264"), default="vp9",
                   help="vp9 writes .webm, h264 writes .mp4 (default vp9)")
    p.add_argument("--full-meshes", action="store_true",
                   help="render Baxter's full DAE meshes instead of decimated ones (slower)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    if args.n < 1:
        raise ConfigError(f"-n must be >= 1, got {args.n}")
    if args.fps < 1:
        raise ConfigError(f"--fps must be >= 1, got {args.fps}")
    task = get_task(args.task)
    trajectories = sample_candidates(task, args.n, args.seed)
    renderer = CheckoutRenderer(
        task, width=args.width, height=args.height, decimate=not args.full_meshes
    )
    suffix = CODECS[args.codec][1]
    args.out.mkdir(parents=True, exist_ok=True)
    for traj in trajectories:
        name = traj.trajectory_id.replace("/", "_") + suffix
        info = renderer.render_video(traj, args.out / name, fps=args.fps, codec=args.codec)
        print(
            f"wrote {info.path} ({info.frame_count} frames, {info.width}x{info.height} "
            f"@ {info.fps} fps, {info.codec}; {traj.family or traj.planner}, seed {traj.seed})"
        )
    print(f"rendered {len(trajectories)} video(s) of task {task.task_id} into {args.out}")
    return 0


__all__ = ["register"]
