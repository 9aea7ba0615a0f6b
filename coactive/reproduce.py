"""``coactive reproduce``: the paper's experiments at full size in one command.

It builds the paper-scale dataset (the 16 checkout tasks and their ``~object``, ``~env`` and
``~both`` variants, 80 candidates each), labels it with the simulated expert, builds the pools
the ``regret-bound`` preset's context stream draws from (500 candidates per base task), runs
the four presets at their full default sizes (``table1``, ``generalization``,
``regret-bound``, ``user-study``; ``mmp-ablation`` too with ``--with-ablation``), writes each
study's report and one index page, ``DIR/index.html`` (and ``index.md``), that puts every
table and verdict beside the paper's numbers, with the time each step took.

Every step is resumable: re-running into the same DIR skips the steps that finished (their
times are kept in ``DIR/reproduce.json``) and resumes an interrupted one where it stopped
(a dataset keeps its finished tasks, a study its finished cells). A DIR made with other
sizes is refused rather than mixed. ``--quick`` runs the same pipeline at a reduced size
(a few minutes; not the paper's scale) to try it out.
"""

from __future__ import annotations

import argparse
import html
import json
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from coactive.atomic import atomic_write_bytes, atomic_write_json
from coactive.errors import CoactiveError, ConfigError

MANIFEST = "reproduce.json"
STUDIES: tuple[str, ...] = ("table1", "generalization", "regret-bound", "user-study")
"""The four presets, in the order they run (and appear in the index)."""
ABLATION = "mmp-ablation"


@dataclass(frozen=True)
class ReproduceConfig:
    """The sizes of a reproduction (the defaults are the paper's scale)."""

    per_task: int = 80
    """Candidates per task of the main dataset (base tasks and variants)."""
    pool: int = 500
    """Candidates per base task of the regret-bound preset's pools."""
    tasks: str = "all"
    """Tasks of the main dataset (``all``: the 16 base tasks and their variants)."""
    pool_tasks: str = "base"
    """Tasks of the pools."""
    seed: int = 0
    """Seed of every step (datasets, labels, studies)."""
    studies: Mapping[str, Mapping[str, Any]] = field(
        default_factory=lambda: {name: {} for name in STUDIES})
    """Preset -> StudyConfig overrides (none: its full default size)."""
    ablation: Mapping[str, Any] = field(default_factory=dict)
    """Overrides of every ablation arm (seeds, rounds, tasks)."""

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["studies"] = {k: dict(v) for k, v in self.studies.items()}
        return json.loads(json.dumps(d, default=list))


QUICK = ReproduceConfig(
    per_task=16, pool=60, tasks="m01-cereal,e01-eggs,e03-milk,h01-knife",
    pool_tasks="m01-cereal,e01-eggs,e03-milk,h01-knife",
    studies={"table1": {"seeds": 3},
             "generalization": {"seeds": 2},
             "regret-bound": {"seeds": 2, "rounds": 100, "alphas": (0.25, 1.0),
                              "noises": (0.0, 0.1), "min_pool": 60, "subsample": 10},
             "user-study": {"seeds": 1, "max_tasks": 4}},
    ablation={"seeds": 3})
"""``--quick``: the pipeline on 4 tasks (their variants too) at reduced sizes, a few minutes."""

PRESET_DATASET: Mapping[str, str] = MappingProxyType({
    "table1": "dataset", "generalization": "dataset", "regret-bound": "pool",
    "user-study": "dataset", ABLATION: "dataset"})
"""Which dataset of DIR each study runs on."""


@dataclass(frozen=True)
class StepResult:
    name: str
    seconds: float
    summary: str
    skipped: bool = False


@dataclass(frozen=True)
class ReproduceResult:
    """What :func:`reproduce` did and wrote."""

    out: Path
    steps: tuple[StepResult, ...]
    index: Path
    seconds: float


def _steps(config: ReproduceConfig, with_ablation: bool) -> list[str]:
    steps = ["dataset", "labels", "pool", *STUDIES]
    return [*steps, ABLATION] if with_ablation else steps


def _load_manifest(out: Path, config: ReproduceConfig) -> dict[str, Any]:
    path = out / MANIFEST
    if not path.exists():
        return {"config": config.to_dict(), "steps": {}}
    try:
        manifest = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path} is not readable ({exc}); remove it to start over") from None
    if manifest.get("config") != config.to_dict():
        raise ConfigError(f"{out} holds a reproduction of other sizes ({path}); use another "
                          "--out, or the same options as then")
    return manifest


def reproduce(out: str | Path, config: ReproduceConfig = ReproduceConfig(), *,
              with_ablation: bool = False, workers: int = 0, ray_address: str | None = None,
              progress: bool = True, log: Callable[[str], None] = print) -> ReproduceResult:
    """Run (or resume) every step into ``out`` and write ``out/index.html``; ``log`` gets a
    line per step."""
    from coactive.parallel import ray_session

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    manifest = _load_manifest(out, config)
    names = _steps(config, with_ablation)
    t0 = time.perf_counter()
    results: list[StepResult] = []
    # one Ray for every step (each would otherwise start its own)
    with ray_session(workers or None, ray_address):
        for k, name in enumerate(names, start=1):
            state = manifest["steps"].get(name, {})
            if state.get("status") == "done":
                res = StepResult(name, float(state["seconds"]), state.get("summary", ""), True)
                log(f"[{k}/{len(names)}] {name}: done before ({res.seconds:.0f} s)")
            else:
                start = time.perf_counter()
                summary = _run_step(name, out, config, progress=progress)
                # an interrupted step's earlier time counts too
                seconds = float(state.get("seconds", 0.0)) + time.perf_counter() - start
                res = StepResult(name, seconds, summary)
                manifest["steps"][name] = {"status": "done", "seconds": seconds,
                                           "summary": summary}
                atomic_write_json(out / MANIFEST, manifest)
                log(f"[{k}/{len(names)}] {name}: {summary} ({seconds:.0f} s)")
            results.append(res)
    index = write_index(out, manifest, names)
    return ReproduceResult(out, tuple(results), index, time.perf_counter() - t0)


def _run_step(name: str, out: Path, config: ReproduceConfig, *, progress: bool) -> str:
    if name in ("dataset", "pool"):
        from coactive.datasets.build import generate

        tasks, n = ((config.tasks, config.per_task) if name == "dataset" else
                    (config.pool_tasks, config.pool))
        rep = generate(out / name, tasks=tasks, per_task=n, seed=config.seed,
                       progress=progress)
        if not rep.ok:
            raise CoactiveError(f"the {name} could not be built:\n" + rep.summary())
        return f"{len(rep.done) + len(rep.skipped)} tasks x {n} candidates"
    if name == "labels":
        from coactive.datasets import Dataset
        from coactive.labeling.likert import label_dataset

        ds = Dataset(out / "dataset")
        have = ds.read_labels().num_rows
        if have:
            return f"{have} ratings (there already)"
        table = label_dataset(ds, "expert", "default", seed=config.seed)
        return f"{table.num_rows} ratings by the simulated expert"
    if name == ABLATION:
        from coactive.reports.study.ablation import ablation_report, run_ablation

        runs = run_ablation(out / PRESET_DATASET[name], out / name, progress=_arm_bar(progress),
                            seed=config.seed, **dict(config.ablation))
        rep = ablation_report(out / name)
        cells = sum(r.cells_total for r in runs.values())
        return (f"{len(runs)} arms, {cells} cells; "
                f"{sum(v.held for v in rep.verdicts)} of {len(rep.verdicts)} verdicts held")
    from coactive.reports.report import build_report
    from coactive.reports.study import load_config, run_study

    cfg = load_config(name, None, {"seed": config.seed, **dict(config.studies.get(name, {}))})
    bar = _bar(progress, f"study {name}")
    try:
        res = run_study(cfg, out / PRESET_DATASET[name], out / name, record=False,
                        progress=bar.update if bar else None)
    finally:
        if bar:
            bar.close()
    rep = build_report(out / name)
    return (f"{res.cells_total} cells; "
            f"{sum(v.held for v in rep.verdicts)} of {len(rep.verdicts)} verdicts held")


class _Bar:
    """A tqdm bar fed (done, total) by a study's progress callback."""

    def __init__(self, desc: str):
        from tqdm import tqdm

        self._bar = tqdm(total=0, unit="cell", desc=desc)

    def update(self, done: int, total: int) -> None:
        self._bar.total, self._bar.n = total, done
        self._bar.refresh()

    def close(self) -> None:
        self._bar.close()


def _bar(progress: bool, desc: str) -> _Bar | None:
    return _Bar(desc) if progress else None


def _arm_bar(progress: bool) -> Callable[[str, int, int], None] | None:
    if not progress:
        return None
    bars: dict[str, _Bar] = {}

    def update(arm: str, done: int, total: int) -> None:
        if arm not in bars:
            for b in bars.values():
                b.close()
            bars[arm] = _Bar(f"{ABLATION} {arm}")
        bars[arm].update(done, total)
        if done >= total:
            bars[arm].close()

    return update


# --------------------------------------------------------------------------------------------
# The index page


def _study_section(out: Path, name: str, blocks: list[tuple[str, Any]]) -> None:
    """The verdicts and every table of a study's report, under its name, with its figures."""
    from coactive.reports.report import read_verdicts

    run = out / name
    blocks.append(("h2", f"{name}: {_STUDY_TITLES.get(name, name)}"))
    if not (run / "verdicts.json").exists():
        blocks.append(("p", "Not run yet."))
        return
    blocks.append(("link", (f"{name}/report.html", f"The full {name} report")))
    verdicts = read_verdicts(run)
    blocks.append(("verdicts", [(v.held, f"{v.claim}. {v.evidence}") for v in verdicts]))
    blocks += [b for b in _report_blocks(run, name) if b[0] in ("h3", "p", "table", "img")]


def _report_blocks(run: Path, name: str) -> list[tuple[str, Any]]:
    """The report's blocks, re-read from RUN/report.blocks.json (headings one level down,
    figures relative to the index)."""
    path = run / "report.blocks.json"
    if not path.exists():
        return []
    out = []
    for kind, content in json.loads(path.read_text()):
        if kind == "h2" and content != "Verdicts":  # the index lists the verdicts itself
            out.append(("h3", content))
        elif kind == "img":
            out.append(("img", (f"{name}/{content[0]}", content[1])))
        elif kind == "table":
            out.append(("table", (content[0], content[1])))
        elif kind == "p":
            out.append((kind, content))
    return out


_STUDY_TITLES = {
    "table1": "the paper's Table 1 (untrained, 20 rounds, every algorithm)",
    "generalization": "the paper's Fig. 4 (pre-trained against untrained on new objects and "
                      "environments)",
    "regret-bound": "the regret bound (a linear user, alpha-informative feedback, 400 rounds)",
    "user-study": "the paper's Table 2 (five simulated users until satisfied)",
    ABLATION: "why MMP-online and TPP order as they do here (one factor per arm)",
}


def write_index(out: Path, manifest: Mapping[str, Any], names: list[str]) -> Path:
    """``out/index.html`` and ``out/index.md``: the steps with their times, then per study its
    verdicts and tables (the paper's numbers beside ours where the paper has them)."""
    steps = manifest.get("steps", {})
    total = sum(float(s.get("seconds", 0.0)) for s in steps.values())
    blocks: list[tuple[str, Any]] = [
        ("h1", "coactive reproduce: the paper's experiments"),
        ("p", "Jain, Wojcik, Joachims and Saxena, Learning Trajectory Preferences for "
              "Manipulators via Iterative Improvement (NIPS 2013), re-run in simulation: a "
              "simulated expert instead of people, our planner and features. Compare "
              "orderings and trends with the paper's numbers, not values."),
        ("h2", "Steps"),
        ("table", (["Step", "What", "Time"],
                   [[n, steps.get(n, {}).get("summary", "not run yet"),
                     _fmt_seconds(steps[n]["seconds"]) if n in steps else "-"] for n in names]
                   + [["total", "", _fmt_seconds(total)]])),
    ]
    for name in names:
        if name in (*STUDIES, ABLATION):
            _study_section(out, name, blocks)
    md, page = render(blocks, title="coactive reproduce")
    atomic_write_bytes(out / "index.md", md.encode())
    atomic_write_bytes(out / "index.html", page.encode())
    return out / "index.html"


def _fmt_seconds(s: float) -> str:
    return f"{s / 60:.1f} min" if s >= 90 else f"{s:.0f} s"


def render(blocks: list[tuple[str, Any]], title: str) -> tuple[str, str]:
    """Markdown and a standalone HTML page of the index's blocks."""
    md: list[str] = []
    body: list[str] = []
    esc = html.escape
    for kind, content in blocks:
        if kind in ("h1", "h2", "h3"):
            md.append("#" * int(kind[1]) + f" {content}")
            body.append(f"<{kind}>{esc(content)}</{kind}>")
        elif kind == "p":
            md.append(content)
            body.append(f"<p>{esc(content)}</p>")
        elif kind == "link":
            href, text = content
            md.append(f"[{text}]({href})")
            body.append(f'<p><a href="{esc(href)}">{esc(text)}</a></p>')
        elif kind == "list":
            md.append("\n".join(f"- {x}" for x in content))
            body.append("<ul>" + "".join(f"<li>{esc(x)}</li>" for x in content) + "</ul>")
        elif kind == "verdicts":
            md.append("\n".join(f"- {'HELD' if held else 'NOT HELD'}: {text}"
                                for held, text in content))
            body.append("<ul class='verdicts'>" + "".join(
                f"<li class='{'held' if held else 'failed'}'><b>"
                f"{'held' if held else 'not held'}</b> {esc(text)}</li>"
                for held, text in content) + "</ul>")
        elif kind == "table":
            header, rows = content
            md.append("\n".join(["| " + " | ".join(header) + " |",
                                 "|" + "---|" * len(header),
                                 *["| " + " | ".join(map(str, r)) + " |" for r in rows]]))
            body.append("<table><tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr>"
                        + "".join("<tr>" + "".join(f"<td>{esc(str(c))}</td>" for c in r)
                                  + "</tr>" for r in rows) + "</table>")
        elif kind == "img":
            rel, alt = content
            md.append(f"![{alt}]({rel})")
            body.append(f'<figure><img src="{esc(rel)}" alt="{esc(alt)}">'
                        f"<figcaption>{esc(alt)}</figcaption></figure>")
    css = ("body{font-family:system-ui,sans-serif;max-width:1150px;margin:2em auto;"
           "padding:0 1em;line-height:1.45;color:#222}h2{border-bottom:1px solid #ddd;"
           "padding-bottom:.2em;margin-top:2em}table{border-collapse:collapse;margin:1em 0}"
           "td,th{border:1px solid #ccc;padding:3px 8px;font-size:13px}th{background:#f1f1f1}"
           "img{max-width:100%}figcaption{font-size:12px;color:#555}"
           "ul.verdicts{list-style:none;padding-left:0}ul.verdicts li{margin:.3em 0;"
           "padding:.3em .6em;border-left:4px solid}li.held{border-color:#2a8a2a}"
           "li.failed{border-color:#c33;background:#fff4f4}li b{text-transform:uppercase;"
           "font-size:11px;margin-right:.5em}")
    page = (f"<!doctype html><html><head><meta charset='utf-8'><title>{esc(title)}</title>"
            f"<style>{css}</style></head><body>{''.join(body)}</body></html>\n")
    return "\n\n".join(md) + "\n", page


# --------------------------------------------------------------------------------------------
# Command line


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce",
        help="the paper's experiments at full size in one command (about 40 minutes)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", required=True, help="output directory (resumable)")
    p.add_argument("--ray-address", dest="ray_address",
                   help="join this Ray cluster (default: RAY_ADDRESS, else a local instance)")
    p.add_argument("--with-ablation", action="store_true", dest="with_ablation",
                   help="also run mmp-ablation (one study per factor; adds about 10 minutes)")
    p.add_argument("--workers", type=int, default=0,
                   help="Ray CPUs of a local instance (default: all cores)")
    p.add_argument("--quick", action="store_true",
                   help="the same pipeline on 4 tasks at reduced sizes (minutes; not the "
                        "paper's scale)")
    p.set_defaults(func=_cmd)


def _cmd(args: argparse.Namespace) -> int:
    if args.workers < 0:
        raise ConfigError(f"--workers must be 0 (all cores) or more, got {args.workers}")
    res = reproduce(args.out, QUICK if args.quick else ReproduceConfig(),
                    with_ablation=args.with_ablation, workers=args.workers,
                    ray_address=args.ray_address)
    print(f"\ncoactive reproduce finished in {_fmt_seconds(res.seconds)} "
          f"(steps: {_fmt_seconds(sum(s.seconds for s in res.steps))} in all).")
    print(f"Index of every table and verdict: {res.index}")
    return 0


__all__ = ["QUICK", "ReproduceConfig", "ReproduceResult", "STUDIES", "register", "render",
           "reproduce", "write_index"]
