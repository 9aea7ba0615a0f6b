"""``coactive study``, ``coactive report`` and ``coactive view``: parse, call the library, print."""

from __future__ import annotations

import argparse


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}") from None


def _names(text: str) -> tuple[str, ...]:
    return tuple(x.strip() for x in text.split(",") if x.strip())


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "study", help="run a regret study (a grid of cells on Ray) into a RUN directory",
        description="Run a study: algorithm x user x alpha x noise x task x seed cells, each "
                    "playing T rounds of ranking, feedback and update. Results go to RUN/rounds "
                    "(Parquet) and RUN/study.json; re-running into RUN resumes. A preset gives "
                    "the base, --config FILE.toml refines it, flags win over both.")
    p.add_argument("--dataset", required=True, help="dataset directory (coactive generate)")
    p.add_argument("--out", required=True, help="RUN directory")
    p.add_argument("--preset", help="table1, generalization, regret-bound, user-study, or "
                                    "mmp-ablation (several studies, one per factor)")
    p.add_argument("--config", help="TOML file of study settings")
    p.add_argument("--algorithms", type=_names,
                   help="comma-separated learner names (`coactive learners list`)")
    p.add_argument("--user", help="simulated user: expert, linear or a plugin's "
                                  "(`coactive users list`)")
    p.add_argument("--persona", type=_names, dest="personas",
                   help="expert persona(s), comma-separated")
    p.add_argument("--alpha", type=_floats, dest="alphas", help="e.g. 0.1,0.25,0.5,1")
    p.add_argument("--noise", type=_floats, dest="noises", help="e.g. 0,0.1,0.3")
    p.add_argument("--feedback", choices=("rerank", "zerog", "alpha", "rerank+zerog"))
    p.add_argument("--rounds", type=int, help="rounds T per cell")
    p.add_argument("--seeds", type=int, help="seeds per cell")
    p.add_argument("--seed", type=int, help="base seed")
    p.add_argument("--tasks", type=_names, help="task ids (default: every base task)")
    p.add_argument("--gains-from", dest="gains_from", metavar="SOURCE",
                   help="ground truth: simulated (the user's labels, default), human (the "
                        "consensus of everyone who rated) or human:NAME (one person)")
    p.add_argument("--consensus", choices=("mean", "calibrated"),
                   help="how several people's ratings combine (default mean; calibrated "
                        "removes each labeller's bias and scale first)")
    p.add_argument("--skip-unrated", dest="skip_unrated", action="store_true", default=None,
                   help="with human gains, skip tasks whose candidates are not all rated "
                        "(default: refuse the study, listing them)")
    p.add_argument("--pretrain-from", dest="pretrain_from", metavar="SOURCE",
                   help="what pre-trained learners train on: simulated (the study's user, "
                        "default), human or human:NAME (the labelling service's re-rank and "
                        "side-by-side events)")
    p.add_argument("--persona-file", dest="persona_files", action="append", metavar="FILE",
                   help="a persona file (`coactive users fit`) whose persona --persona may "
                        "name; repeatable")
    p.add_argument("--workers", type=int, default=0,
                   help="Ray CPUs (default all cores; -1: in this process, no Ray)")
    p.add_argument("--batch-size", type=int, default=0, dest="batch_size",
                   help="cells per Ray task (default: from the grid size and the CPUs)")
    p.add_argument("--ray-address", dest="ray_address",
                   help="join this Ray cluster (default: RAY_ADDRESS, else a local instance)")
    p.add_argument("--no-record", dest="record", action="store_false",
                   help="skip RUN/study.rrd")
    p.add_argument("--report", action="store_true", help="write the report when done")
    p.set_defaults(func=_study)

    r = subparsers.add_parser("report", help="write RUN/report.md, report.html, plots, verdicts")
    r.add_argument("run", help="RUN directory of a study")
    r.set_defaults(func=_report)

    v = subparsers.add_parser("view", help="a trajectory in its scene, as a Rerun recording")
    v.add_argument("--dataset", required=True)
    v.add_argument("--trajectory", required=True, help="trajectory id, e.g. m01-cereal/003")
    g = v.add_mutually_exclusive_group(required=True)
    g.add_argument("--save", help="write this .rrd file")
    g.add_argument("--spawn", action="store_true", help="open the Rerun viewer")
    v.set_defaults(func=_view)


_OVERRIDES = ("algorithms", "user", "personas", "alphas", "noises", "feedback", "rounds",
              "seeds", "seed", "tasks", "gains_from", "consensus", "skip_unrated",
              "pretrain_from", "persona_files")


def _study(args) -> int:
    from tqdm import tqdm

    from coactive.reports.study import RunSettings, load_config, run_study
    from coactive.reports.study.ablation import ABLATION

    if args.preset == ABLATION:
        return _ablation(args)
    over = {k: getattr(args, k) for k in _OVERRIDES if getattr(args, k) is not None}
    if args.persona_files and args.personas is None:
        # a persona file alone: study its persona
        from coactive.labeling.persona_files import load_persona_file

        over["personas"] = tuple(load_persona_file(f).name for f in args.persona_files)
    cfg = load_config(args.preset, args.config, over)
    settings = RunSettings(workers=args.workers, ray_address=args.ray_address,
                           batch_size=args.batch_size, record=args.record)
    bar = tqdm(total=0, unit="cell", desc=f"study {cfg.study}")

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.refresh()

    try:
        res = run_study(cfg, args.dataset, args.out, settings, progress=progress)
    finally:
        bar.close()
    print(f"{res.cells_run} cells run ({res.cells_total - res.cells_run} already done) in "
          f"{res.seconds:.1f} s; results in {res.run}/rounds")
    if settings.record:
        print(f"recording: {res.run}/study.rrd")
    if args.report:
        return _report(argparse.Namespace(run=args.out))
    return 0


def _ablation(args) -> int:
    from tqdm import tqdm

    from coactive.reports.study import RunSettings
    from coactive.reports.study.ablation import ARMS, run_ablation

    settings = RunSettings(workers=args.workers, ray_address=args.ray_address,
                           batch_size=args.batch_size, record=False)
    bars: dict[str, tqdm] = {}

    def progress(arm: str, done: int, total: int) -> None:
        bar = bars.get(arm)
        if bar is None:
            for b in bars.values():
                b.close()
            bar = bars[arm] = tqdm(total=total, unit="cell", desc=f"mmp-ablation {arm}")
        bar.total, bar.n = total, done
        bar.refresh()

    over = {k: getattr(args, k) for k in ("seeds", "seed", "rounds", "tasks")}
    try:
        runs = run_ablation(args.dataset, args.out, settings, progress=progress, **over)
    finally:
        for b in bars.values():
            b.close()
    n = sum(r.cells_run for r in runs.values())
    print(f"{len(runs)} of {len(ARMS)} arms, {n} cells run; results in {args.out}/arms")
    return _report(argparse.Namespace(run=args.out)) if args.report else 0


def _report(args) -> int:
    from coactive.reports.report import build_report
    from coactive.reports.study.ablation import ablation_report, is_ablation_run

    rep = ablation_report(args.run) if is_ablation_run(args.run) else build_report(args.run)
    print(f"report: {rep.markdown} and {rep.html} ({len(rep.figures)} figures)")
    for v in rep.verdicts:
        print(f"  [{'held' if v.held else 'NOT held'}] {v.claim}: {v.evidence}")
    return 0


def _view(args) -> int:
    from coactive.reports.recording import view_trajectory

    info = view_trajectory(args.dataset, args.trajectory, save=args.save, spawn=args.spawn)
    where = args.save if args.save else "the Rerun viewer"
    print(f"{args.trajectory}: {info['waypoints']} waypoints, robot as {info['robot']}, "
          f"features {', '.join(info['signals'])} -> {where}")
    return 0


__all__ = ["register"]
