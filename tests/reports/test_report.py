"""The report: its tables hold the numbers in RUN/rounds, its verdicts match them."""

from __future__ import annotations

import math
import re

import numpy as np
import pandas as pd
import pytest

from coactive.learners.registry import specs
from coactive.reports.presets import PAPER_TABLE1
from coactive.reports.report import (
    Verdict,
    build_report,
    compute_verdicts,
    loglog_slope,
    mean_ci,
    read_verdicts,
)
from coactive.reports.study import read_cells, read_rounds

ROW_LABELS = {s.name: s.label for s in specs()}

# Jain, Wojcik, Joachims and Saxena, "Learning Trajectory Preferences for Manipulators via
# Iterative Improvement", NIPS 2013, Table 1 ("Comparison of different algorithms and study of
# features in untrained setting": average nDCG@1 (nDCG@3) over 20 rounds of feedback), copied
# by hand from the paper's source (paper/trajectory-preferences-nips2013.tex, tab:algostudy),
# independently of reports.report. Columns: manipulation, environment and human centric, mean.
PAPER = {
    "geometric": "0.46 (0.48) | 0.45 (0.39) | 0.31 (0.30) | 0.40 (0.39)",
    "manual": "0.61 (0.62) | 0.77 (0.77) | 0.33 (0.31) | 0.57 (0.57)",
    "tpp:object-object": "0.68 (0.68) | 0.80 (0.79) | 0.79 (0.73) | 0.76 (0.74)",
    "tpp:robot-arm": "0.82 (0.77) | 0.78 (0.72) | 0.80 (0.69) | 0.80 (0.73)",
    "tpp:object-trajectory": "0.85 (0.81) | 0.88 (0.84) | 0.85 (0.72) | 0.86 (0.79)",
    "tpp:object-environment": "0.70 (0.69) | 0.75 (0.74) | 0.81 (0.65) | 0.75 (0.69)",
    "tpp": "0.88 (0.84) | 0.90 (0.85) | 0.90 (0.80) | 0.89 (0.83)",
    "mmp-online": "0.47 (0.50) | 0.54 (0.56) | 0.33 (0.30) | 0.45 (0.46)",
}


def test_paper_table1_is_the_papers():
    """reports.presets' copy of the paper's Table 1 against the one written out above (the
    paper's one Geometric row stands beside both of our readings of it)."""
    assert set(PAPER_TABLE1) == set(PAPER) | {"geometric-planner"}
    assert PAPER_TABLE1["geometric-planner"] == PAPER_TABLE1["geometric"]
    for alg, row in PAPER.items():
        cells = [tuple(float(x) for x in c.replace("(", " ").replace(")", " ").split())
                 for c in row.split("|")]
        assert PAPER_TABLE1[alg] == tuple(cells), alg


@pytest.fixture(scope="module")
def report(table1_run):
    return build_report(table1_run)


def _row(md: str, label: str) -> list[str]:
    for line in md.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells and cells[0] == label:
            return cells
    raise AssertionError(f"no table row {label!r}")


def test_report_files_and_figures(report, table1_run):
    assert report.markdown.exists() and report.html.exists()
    md = report.markdown.read_text()
    page = report.html.read_text()
    for img in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md):
        assert (table1_run / img).stat().st_size > 1000
        assert img in page
    assert (table1_run / "figures" / "ndcg_rounds.png").exists()
    assert "<table>" in page and "Table 1 analogue" in page


def test_table1_holds_the_numbers_in_rounds(report, table1_run):
    """Recompute every Table 1 cell from RUN/rounds with plain pandas and find it in the report."""
    md = report.markdown.read_text()
    df = read_rounds(table1_run)
    acts = ["manipulation", "environment", "human"]
    for alg, g in df.groupby("algorithm"):
        per = g.groupby(["activity", "seed"])[["ndcg1", "ndcg3"]].mean()
        expect = [f"{per.loc[a]['ndcg1'].mean():.2f} ({per.loc[a]['ndcg3'].mean():.2f})"
                  for a in acts]
        mean = per.groupby("seed").mean()
        expect.append(f"{mean['ndcg1'].mean():.2f} ({mean['ndcg3'].mean():.2f})")
        row = _row(md, ROW_LABELS[alg])
        assert row[1:5] == expect, alg
        assert row[5:9] == [c.strip() for c in PAPER[alg].split("|")], alg


def test_verdicts_match_the_numbers(report, table1_run):
    df = read_rounds(table1_run)
    on_disk = read_verdicts(table1_run)
    assert on_disk == list(report.verdicts) and on_disk
    seen = 0
    for v in on_disk:
        m = re.match(r"TPP above (.+) in mean nDCG@(\d)", v.claim)
        if not m:
            continue
        other = {label: alg for alg, label in ROW_LABELS.items()}[m.group(1)]
        col = f"ndcg{m.group(2)}"
        a = df[df["algorithm"] == "tpp"].groupby("seed")[col].mean().mean()
        b = df[df["algorithm"] == other].groupby("seed")[col].mean().mean()
        assert v.held == (a > b), v
        assert v.values["a"] == pytest.approx(a) and v.values["b"] == pytest.approx(b)
        assert f"{a:.2f}" in v.evidence and f"{b:.2f}" in v.evidence
        seen += 1
    assert seen == 6  # MMP-online, Manual and Geometric, at @1 and @3


def test_report_mentions_every_verdict(report):
    md = report.markdown.read_text()
    for v in report.verdicts:
        assert v.claim in md
        assert ("HELD: " + v.claim if v.held else "NOT HELD: " + v.claim) in md


def test_mmp_c_in_hindsight_is_reported(report, table1_run):
    cells = read_cells(table1_run)
    md = report.markdown.read_text()
    for c, n in cells[cells["algorithm"] == "mmp-online"].groupby("C").size().items():
        assert f"MMP-online: C = {c:g} in {n} cells" in md


def test_loglog_slope_recovers_a_power_law():
    T = np.arange(1, 301)
    assert loglog_slope(T, 3.0 * T ** -0.7) == pytest.approx(-0.7, abs=1e-9)
    assert loglog_slope(T, 2.0 / np.sqrt(T)) == pytest.approx(-0.5, abs=1e-9)
    assert math.isnan(loglog_slope(T[:2], T[:2] * 1.0))


def test_mean_ci_is_the_t_interval():
    m, h = mean_ci([1.0, 2.0, 3.0, 4.0])
    assert m == 2.5
    # t_{0.975, 3} = 3.182446; sd = 1.290994; n = 4
    assert h == pytest.approx(3.182446 * 1.290994 / 2, rel=1e-5)
    assert math.isnan(mean_ci([1.0])[1])


def _synthetic_regret_rounds(slope_tpp: float, violate: bool = False) -> pd.DataFrame:
    """A hand-made rounds table of a linear-user study (no learners involved)."""
    rows = []
    T = np.arange(1, 101)
    for alg, slope in (("tpp", slope_tpp), ("mmp-online", -0.4)):
        for alpha, scale in ((0.25, 2.0), (1.0, 1.0)):
            for noise, shift in ((0.0, 0.0), (0.2, 0.01 if alg == "tpp" else 0.05)):
                for seed in (1, 2, 3):
                    avg = scale * 0.5 * T ** slope * (1 + 0.01 * seed) + shift
                    bound = 3.0 / (alpha * np.sqrt(T))
                    if violate and alg == "tpp" and alpha == 1.0 and noise == 0 and seed == 2:
                        bound = bound.copy()
                        bound[50] = avg[50] * 0.5
                    for t, a, b in zip(T, avg, bound, strict=True):
                        rows.append(dict(study="s", algorithm=alg, user="linear", persona=None,
                                         alpha=alpha, noise=noise, feedback="alpha",
                                         task_id="m01-cereal", activity="manipulation",
                                         seed=seed, round=int(t), regret=a, avg_regret=a,
                                         ndcg1=0.5, ndcg3=0.5, alpha_achieved=1.0, xi=0.0,
                                         bound=b))
    return pd.DataFrame(rows)


def _by_claim(verdicts: list[Verdict], start: str) -> list[Verdict]:
    return [v for v in verdicts if v.claim.startswith(start)]


def test_regret_verdicts_on_a_synthetic_table():
    empty = pd.DataFrame()
    vs = compute_verdicts(_synthetic_regret_rounds(-0.7), empty)
    (below,) = _by_claim(vs, "TPP's average regret below the bound")
    assert below.held
    slopes = _by_claim(vs, "TPP's log-log slope")
    assert {round(v.values["alpha"], 2) for v in slopes} == {0.25, 1.0}
    assert all(v.held and v.values["slope"] == pytest.approx(-0.7, abs=0.01) for v in slopes)
    assert "TPP slope -0.70: at least as steep as the bound's -0.5" in slopes[0].evidence
    (alpha_v,) = _by_claim(vs, "Final average regret grows as alpha shrinks")
    assert alpha_v.held
    (slack_v,) = _by_claim(vs, "TPP less hurt than MMP-online by feedback noise 0.2")
    assert slack_v.held and slack_v.values["focus"] < slack_v.values["other"]
    # and the other way round: a shallow slope and a violated bound are reported as such
    vs = compute_verdicts(_synthetic_regret_rounds(-0.3, violate=True), empty)
    assert not _by_claim(vs, "TPP's average regret below the bound")[0].held
    assert "NO (a bug)" in _by_claim(vs, "TPP's average regret below the bound")[0].evidence
    assert not any(v.held for v in _by_claim(vs, "TPP's log-log slope"))
