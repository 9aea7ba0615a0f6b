"""``coactive reproduce`` end to end at a tiny size: every step, the index beside the paper's
numbers, resuming after an interruption, and refusing a DIR of other sizes."""

from __future__ import annotations

import json

import pytest

from coactive.errors import ConfigError
from coactive.reports.study.tables import read_cells

pytestmark = [pytest.mark.sim, pytest.mark.ray, pytest.mark.slow]

TASKS = "m01-cereal,m01-cereal~object,m01-cereal~env,m01-cereal~both,e01-eggs,h01-knife"


def tiny():
    from coactive.reproduce import ReproduceConfig

    return ReproduceConfig(
        per_task=8, pool=16, tasks=TASKS, pool_tasks="m01-cereal,e01-eggs",
        studies={
            "table1": {"seeds": 2, "rounds": 3},
            "generalization": {"seeds": 1, "rounds": 3, "tasks": ("m01-cereal",)},
            "regret-bound": {"seeds": 1, "rounds": 12, "alphas": (1.0,), "noises": (0.0,),
                             "min_pool": 16, "subsample": 6, "mmp_c_grid": (1.0,)},
            "user-study": {"seeds": 1, "rounds": 4, "max_tasks": 2,
                           "personas": ("cautious", "efficient")},
        })


def test_reproduce_end_to_end_resumes_and_refuses_other_sizes(tmp_path, monkeypatch):
    import coactive.reproduce as rp

    out = tmp_path / "paper"
    real = rp._run_step

    def crash_at_regret(name, *a, **kw):
        if name == "regret-bound":
            raise KeyboardInterrupt  # the user stops it mid-way
        return real(name, *a, **kw)

    monkeypatch.setattr(rp, "_run_step", crash_at_regret)
    with pytest.raises(KeyboardInterrupt):
        rp.reproduce(out, tiny(), progress=False, workers=2, log=lambda s: None)
    manifest = json.loads((out / "reproduce.json").read_text())
    assert {k for k, v in manifest["steps"].items() if v["status"] == "done"} == {
        "dataset", "labels", "pool", "table1", "generalization"}
    table1_cells = read_cells(out / "table1")

    monkeypatch.setattr(rp, "_run_step", real)
    lines: list[str] = []
    res = rp.reproduce(out, tiny(), progress=False, workers=2, log=lines.append)
    assert [s.name for s in res.steps] == ["dataset", "labels", "pool", *rp.STUDIES]
    assert [s.skipped for s in res.steps] == [True] * 5 + [False] * 2
    assert "done before" in lines[0] and "regret-bound" in lines[5]
    # the finished study was not redone
    assert read_cells(out / "table1").equals(table1_cells)
    for study in rp.STUDIES:
        assert (out / study / "report.html").exists()
        assert (out / study / "verdicts.json").exists()

    md = (out / "index.md").read_text()
    page = (out / "index.html").read_text()
    # the steps with their times, every study's verdicts, and Table 1 beside the paper's
    assert "| table1 |" in md and "| total |" in md
    for study in rp.STUDIES:
        assert f"## {study}:" in md
        verdicts = json.loads((out / study / "verdicts.json").read_text())
        for v in verdicts:
            assert v["claim"] in md
    assert "paper: Mean" in md and "0.89 (0.83)" in md  # the paper's TPP row
    assert "0.60 and +0.24" in md  # the paper's Table 2 gaps, beside ours
    assert 'src="table1/figures/ndcg_rounds.png"' in page
    assert (out / "table1" / "figures" / "ndcg_rounds.png").exists()

    other = rp.ReproduceConfig(**{**tiny().__dict__, "per_task": 9})
    with pytest.raises(ConfigError, match="other sizes"):
        rp.reproduce(out, other, progress=False, log=lambda s: None)


def test_reproduce_help_names_the_options(capsys):
    from coactive.cli import main

    with pytest.raises(SystemExit):
        main(["reproduce", "--help"])
    text = capsys.readouterr().out
    for flag in ("--out", "--ray-address", "--with-ablation", "--quick"):
        assert flag in text
