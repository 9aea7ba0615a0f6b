"""The ``mmp-ablation`` study: why does MMP-online beat TPP on our data, when the paper found
TPP far ahead (0.89 against 0.45 nDCG@1)?

Each *arm* changes one factor of the paper's protocol (the Table 1 setting: the simulated
expert, re-rank feedback, perception noise 0.1, 20 rounds, exponential nDCG gains) and is run
as an ordinary study of its own in ``RUN/arms/<arm>`` (resumable, at least 5 seeds). The
ablation's report compares, in every arm, each MMP-online variant with each TPP variant of that
arm: the per-seed difference of mean nDCG@1 (paired by seed, the user's randomness being
common to the learners) with its 95% confidence interval, and names the factors under which the
ordering reverses (TPP ahead, the interval excluding 0), or says that none did.

The factors (issue 12): how MMP-online is solved (to a duality-gap tolerance without a pass cap,
against the default's capped solve); what each feedback is taken to beat (only the shown
trajectory, the list shown to the user, all candidates -- the default, the paper's); TPP
against an averaged TPP; features scaled on the other tasks only (today every task's
candidates, the test task's included, set the scale); a pool of only good candidates (the
better half by the user's s*); feedback that is barely better (alpha-informative, alpha 0.1);
noisy feedback (B-Pref mistakes 0.1 and noise 0.3). MMP-online stays exactly as the paper
describes it as the default; each arm only adds a variant or changes the protocol.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from coactive.atomic import atomic_write_bytes, atomic_write_json
from coactive.errors import DatasetError
from coactive.learners import registry as learners
from coactive.reports.study.config import RunSettings, StudyConfig, load_config
from coactive.reports.study.runner import StudyRun, run_study
from coactive.reports.study.tables import read_rounds

ABLATION = "mmp-ablation"
MANIFEST = "ablation.json"

BASE: Mapping[str, Any] = MappingProxyType({
    "algorithms": ("tpp", "mmp-online"),
    "user": "expert",
    "feedback": "rerank",
    "noises": (0.1,),
    "rounds": 20,
    "seeds": 5,
    "ndcg_gain": "exponential",
})
"""The paper's protocol (the table1 preset's setting) that every arm starts from."""


@dataclass(frozen=True)
class Arm:
    """One factor of the ablation."""

    name: str
    """The arm's name (its directory, ``RUN/arms/<name>``)."""
    question: str
    """What it asks, in words (the report prints it)."""
    overrides: Mapping[str, Any] = field(default_factory=dict)
    """StudyConfig fields on top of :data:`BASE`."""


ARMS: tuple[Arm, ...] = (
    Arm("solver", "Is MMP-online under-solved? It against the same learner solved each round "
                  "to a duality gap of 1e-4 of the primal, with no pass cap",
        {"algorithms": ("tpp", "mmp-online", "mmp-online-exact")}),
    Arm("constraints", "Does treating each feedback as better than every candidate make "
                       "MMP-online a strong ranker? Its margin constraints against the shown "
                       "trajectory only, the 5 candidates shown to the user, or all of them",
        {"algorithms": ("tpp", "mmp-online", "mmp-online-list", "mmp-online-shown")}),
    Arm("tpp", "Is TPP the weaker perceptron? TPP against TPP with averaged weights",
        {"algorithms": ("tpp", "tpp-averaged", "mmp-online")}),
    Arm("scaling", "Does scaling features over every task, the test task's included, help one "
                   "learner? Each task scaled by the other tasks only",
        {"scaling": "others"}),
    Arm("pool", "Does MMP-online gain from poor candidates? Only the better half of each "
                "task's candidates by the user's s*, where the feedback is far less often the "
                "best trajectory", {"pool": "top-half"}),
    Arm("barely-better", "Does MMP-online suffer when feedback is barely better? "
                         "Alpha-informative feedback with alpha 0.1, no noise",
        {"feedback": "alpha", "alphas": (0.1,), "noises": (0.0,)}),
    Arm("noisy", "Does MMP-online suffer from noisy feedback? B-Pref mistakes (probability "
                 "0.1) and perception noise 0.3", {"noises": (0.3,), "mistake": 0.1}),
)


def arm_config(arm: Arm, **overrides: Any) -> StudyConfig:
    """The study an arm runs (``overrides`` refine it: ``seeds``, ``tasks``, ``rounds`` ...)."""
    fields = {**BASE, **arm.overrides, "study": f"{ABLATION}:{arm.name}",
              **{k: v for k, v in overrides.items() if v is not None}}
    return load_config(None, None, fields)


def run_ablation(dataset_dir: str | Path, run: str | Path,
                 settings: RunSettings | None = None, *, arms: tuple[str, ...] | None = None,
                 progress: Callable[[str, int, int], None] | None = None,
                 **overrides: Any) -> dict[str, StudyRun]:
    """Run every arm (or those named) as a study in ``RUN/arms/<arm>``; ``progress(arm, done,
    total)`` as cells finish. Resumable like every study."""
    run = Path(run)
    chosen = [a for a in ARMS if arms is None or a.name in arms]
    unknown = sorted(set(arms or ()) - {a.name for a in ARMS})
    if unknown:
        raise DatasetError(f"unknown arms {unknown}; known: {[a.name for a in ARMS]}")
    configs = {a.name: arm_config(a, **overrides) for a in chosen}
    run.mkdir(parents=True, exist_ok=True)
    atomic_write_json(run / MANIFEST, {
        "study": ABLATION, "dataset": str(Path(dataset_dir).resolve()),
        "arms": {a.name: {"question": a.question, "config": configs[a.name].to_dict()}
                 for a in chosen}})
    out = {}
    for a in chosen:
        def arm_progress(done: int, total: int, name: str = a.name) -> None:
            if progress:
                progress(name, done, total)
        out[a.name] = run_study(configs[a.name], dataset_dir, run / "arms" / a.name,
                                settings or RunSettings(), progress=arm_progress)
    return out


def _mean_ci(x: np.ndarray) -> tuple[float, float]:
    from coactive.reports.report import mean_ci

    return mean_ci(x)


def arm_differences(arm_run: Path) -> list[dict[str, Any]]:
    """Per (MMP-online variant, TPP variant) of an arm: mean nDCG@1 of each and the paired
    per-seed difference MMP - TPP with its 95% interval."""
    df = read_rounds(arm_run)
    per = df.groupby(["algorithm", "seed"])["ndcg1"].mean().unstack("algorithm")
    algs = list(per.columns)
    families = {a: learners.spec(a) if a in learners.names() else None for a in algs}
    mmps = [a for a in algs if families[a] and families[a].capabilities.hindsight]
    tpps = [a for a in algs if families[a] and not families[a].capabilities.hindsight
            and families[a].capabilities.online]
    out = []
    for m in mmps:
        for t in tpps:
            d = (per[m] - per[t]).dropna().to_numpy()
            md, hd = _mean_ci(d)
            lo, hi = md - hd, md + hd
            verdict = ("reversed (TPP ahead, as the paper found)" if hi < 0 else
                       "MMP-online ahead" if lo > 0 else "not resolved (the interval holds 0)")
            out.append({"challenger": m, "reference": t, "mmp_ndcg1": float(per[m].mean()),
                        "tpp_ndcg1": float(per[t].mean()), "diff": md, "half": hd,
                        "n_seeds": int(d.size), "reversed": bool(hi < 0),
                        "tied": bool(lo <= 0 <= hi) or not math.isfinite(hd),
                        "verdict": verdict})
    return out


def ablation_report(run: str | Path):
    """``RUN/report.md``, ``report.html`` and ``verdicts.json`` of an ablation run: each arm's
    differences, and the factors that reverse the ordering."""
    from coactive.reports.report import BLOCKS, Report, Verdict, _render, fmt_ci

    run = Path(run)
    import json

    manifest = json.loads((run / MANIFEST).read_text())
    blocks: list[tuple[str, Any]] = [
        ("h1", "Why MMP-online beats TPP here: the ablation"),
        ("p", "Each arm changes one factor of the paper's protocol (the simulated expert, "
              "re-rank feedback, noise 0.1, 20 rounds, exponential nDCG gains). The difference "
              "is MMP-online minus TPP in mean nDCG@1 over the rounds, per seed and then over "
              "seeds (paired by seed), with its 95% confidence interval. The paper found TPP "
              "ahead (0.89 against 0.45); here a negative difference means the same."),
    ]
    verdicts: list[Verdict] = []
    rows, reversing = [], []
    for name, arm in manifest["arms"].items():
        arm_run = run / "arms" / name
        if not (arm_run / "rounds").is_dir():
            continue
        for d in arm_differences(arm_run):
            label = f"{_label(d['challenger'])} - {_label(d['reference'])}"
            rows.append([name, label, f"{d['mmp_ndcg1']:.3f}", f"{d['tpp_ndcg1']:.3f}",
                         fmt_ci(d["diff"], d["half"], 3), str(d["n_seeds"]), d["verdict"]])
            if d["reversed"]:
                reversing.append(f"{name} ({label})")
            verdicts.append(Verdict(
                f"Arm {name}: {_label(d['reference'])} above {_label(d['challenger'])} "
                "in mean nDCG@1",
                bool(d["reversed"]),
                f"{arm['question']}: MMP - TPP = {fmt_ci(d['diff'], d['half'], 3)} over "
                f"{d['n_seeds']} seeds; {d['verdict']}",
                {"diff": d["diff"], "half": d["half"]}))
    held = bool(reversing)
    summary = (f"The ordering reverses (TPP ahead, as in the paper) under: {', '.join(reversing)}."
               if reversing else
               "No factor reverses the ordering: in every arm MMP-online stays ahead of TPP or "
               "the difference is not resolved.")
    verdicts.insert(0, Verdict("Some factor of the protocol reverses the ordering of MMP-online "
                               "and TPP", held, summary))
    blocks += [("h2", "Verdict"), ("p", summary),
               ("table", (["Arm", "Comparison", "MMP nDCG@1", "TPP nDCG@1",
                           "MMP - TPP (95% CI)", "seeds", "reading"], rows)),
               ("h2", "The arms"),
               ("list", [f"{n}: {a['question']}." for n, a in manifest["arms"].items()])]
    md, page = _render(blocks)
    atomic_write_bytes(run / "report.md", md.encode())
    atomic_write_bytes(run / "report.html", page.encode())
    from dataclasses import asdict

    atomic_write_json(run / "verdicts.json", [asdict(v) for v in verdicts])
    atomic_write_json(run / BLOCKS, blocks)
    return Report(run / "report.md", run / "report.html", (), tuple(verdicts))


def _label(name: str) -> str:
    return learners.spec(name).label if name in learners.names() else name


def is_ablation_run(run: str | Path) -> bool:
    return (Path(run) / MANIFEST).is_file()


__all__ = ["ABLATION", "ARMS", "Arm", "BASE", "ablation_report", "arm_config",
           "arm_differences", "is_ablation_run", "run_ablation"]
