"""``coactive demo``: the whole pipeline on a small embedded default, sized for two cores.

It builds a small dataset with renders (4 tasks, one or two per activity type), labels every
candidate with the simulated expert, runs a reduced ``table1`` study and a reduced
``regret-bound`` study, writes their reports and recordings, records one trajectory for Rerun,
and says where each thing is. Every step calls the same library function as its own command,
so the demo is ``coactive generate``, ``label simulate``, ``study``, ``report`` and ``view``
run in a row. Re-running into the same directory resumes.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field
from pathlib import Path

DEMO_TASKS: tuple[str, ...] = ("m01-cereal", "e01-eggs", "e03-milk", "h01-knife")
"""One manipulation-, two environment- and one human-centric task."""


@dataclass(frozen=True)
class DemoConfig:
    """The embedded defaults of the demo."""

    tasks: tuple[str, ...] = DEMO_TASKS
    """Tasks of the demo dataset."""
    per_task: int = 12
    """Candidate trajectories per task."""
    seed: int = 0
    """Seed of everything (dataset, labels, studies)."""
    render: bool = True
    """Render every candidate to a WebM video."""
    table1_rounds: int = 20
    table1_seeds: int = 3
    regret_rounds: int = 120
    regret_seeds: int = 2
    regret_alphas: tuple[float, ...] = (0.25, 1.0)
    regret_noises: tuple[float, ...] = (0.0, 0.1)
    regret_subsample: int = 6
    """Candidates per round of the regret study's context stream."""
    workers: int = 0
    """Ray CPUs (0: all cores)."""


@dataclass(frozen=True)
class DemoResult:
    """Where the demo wrote what."""

    out: Path
    written: dict[str, Path] = field(default_factory=dict)
    """What -> where."""
    seconds: float = 0.0


def run_demo(out: str | Path, config: DemoConfig = DemoConfig(), *, progress: bool = True,
             log=print) -> DemoResult:
    """Run the demo pipeline into ``out``; ``log`` receives one line per finished step."""
    from coactive.datasets import Dataset
    from coactive.datasets.build import generate
    from coactive.errors import CoactiveError
    from coactive.labeling.likert import label_dataset
    from coactive.reports.recording import view_trajectory
    from coactive.reports.report import build_report
    from coactive.reports.study import load_config, run_study

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}

    ds_dir = out / "dataset"
    rep = generate(ds_dir, tasks=",".join(config.tasks), per_task=config.per_task,
                   seed=config.seed, render=config.render, workers=config.workers or None,
                   progress=progress)
    if not rep.ok:
        raise CoactiveError("the demo dataset could not be built:\n" + rep.summary())
    log(f"[1/5] dataset: {rep.summary().splitlines()[0]}")
    written["dataset (Parquet tables)"] = ds_dir
    if config.render:
        written["videos (WebM)"] = ds_dir / "videos"

    ds = Dataset(ds_dir)
    labels_present = ds.read_labels().num_rows > 0
    if not labels_present:
        table = label_dataset(ds, "expert", "default", seed=config.seed)
        log(f"[2/5] simulated expert labels: {table.num_rows} ratings")
    else:
        log("[2/5] simulated expert labels: already there")
    written["labels"] = ds_dir / "labels"

    studies = {
        "table1": dict(rounds=config.table1_rounds, seeds=config.table1_seeds),
        # the preset's context stream, on the demo's small pools (12 candidates a task)
        "regret-bound": dict(rounds=config.regret_rounds, seeds=config.regret_seeds,
                             min_pool=0, subsample=config.regret_subsample,
                             alphas=config.regret_alphas, noises=config.regret_noises),
    }
    for k, (name, overrides) in enumerate(studies.items(), start=3):
        cfg = load_config(name, None, {**overrides, "seed": config.seed})
        run = out / name
        res = run_study(cfg, ds_dir, run, workers=config.workers)
        report = build_report(run)
        log(f"[{k}/5] study {name}: {res.cells_run} of {res.cells_total} cells run; "
            f"{sum(v.held for v in report.verdicts)} of {len(report.verdicts)} expected "
            f"behaviours held")
        written[f"{name} report"] = run / "report.html"
        written[f"{name} rounds table"] = run / "rounds"
        if (run / "study.rrd").exists():
            written[f"{name} recording"] = run / "study.rrd"

    first = ds.read_trajectories([config.tasks[0]])[0]
    rrd = out / "trajectory.rrd"
    view_trajectory(ds_dir, first.trajectory_id, save=rrd)
    log(f"[5/5] Rerun recording of {first.trajectory_id}")
    written[f"recording of {first.trajectory_id}"] = rrd
    return DemoResult(out=out, written=written, seconds=time.perf_counter() - t0)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="run the whole pipeline on a small embedded default (about ten minutes)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", default="demo-output", help="output directory (default: %(default)s)")
    p.add_argument("--no-render", action="store_true", help="skip rendering videos")
    p.add_argument("--workers", type=int, default=0, help="Ray CPUs (default: all cores)")
    p.set_defaults(func=_cmd_demo)


def _cmd_demo(args: argparse.Namespace) -> int:
    cfg = DemoConfig(render=not args.no_render, workers=args.workers)
    res = run_demo(args.out, cfg)
    print(f"\ncoactive demo finished in {res.seconds:.0f} s. Written:")
    width = max(len(k) for k in res.written)
    for what, where in res.written.items():
        print(f"  {what:<{width}}  {where}")
    print("\nOpen a report in a browser, a recording with `rerun FILE.rrd`, "
          "or label the videos with `coactive label serve --dataset "
          f"{res.out / 'dataset'}`.")
    return 0
