"""`coactive users compare` names the persona each scripted person was drawn from; `users fit`
recovers weights that order a person's held-out ratings better than the default persona, and
the fitted persona is a simulated user like any other (study and label simulate)."""

from __future__ import annotations

import json

import pytest

from coactive.cli import main
from coactive.datasets import Dataset
from coactive.labeling.persona_files import load_persona_file, persona_path


def test_compare_names_the_persona_each_person_was_drawn_from(scenario, tmp_path, capsys):
    assert main(["users", "compare", "--dataset", str(scenario.path), "--out",
                 str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for name, person in scenario.people.items():
        assert f"human:{name}: closest persona: expert:{person.persona} (" in out, out
    data = json.loads((tmp_path / "users-compare.json").read_text())
    assert (tmp_path / "users-compare.png").stat().st_size > 1000
    rows = [r for r in data["rows"] if r["person"] == "human:carol"]
    # every registered user with its own scores, and every persona (built in and the dataset's)
    labels = {r["candidate"] for r in rows}
    assert {"expert:default", "expert:p-eff", "expert:p-clear", "linear"} <= labels
    assert "ratings" not in {r["user"] for r in rows}  # people's ratings are not a candidate
    best = max(rows, key=lambda r: r["tau"][0])
    assert best["candidate"] == "expert:p-eff" and best["tasks"] == len(scenario.tasks)
    lo, hi = best["tau"][1], best["tau"][2]
    assert lo <= best["tau"][0] <= hi and best["alpha"] is not None
    assert set(best["per_task"]) == set(scenario.tasks)
    runner_up = sorted(rows, key=lambda r: -r["tau"][0])[1]
    with capsys.disabled():
        print(f"\ncarol: closest p-eff tau {best['tau'][0]:.2f} [{lo:.2f}, {hi:.2f}], next "
              f"{runner_up['candidate']} {runner_up['tau'][0]:.2f}; alpha {best['alpha']:.2f}")
    assert data["closest"]["human"]  # the mean of everyone is compared too


def test_fit_beats_the_default_persona_on_held_out_tasks_and_is_usable(
        scenario, people_dir, tmp_path, capsys):
    assert main(["users", "fit", "--dataset", str(people_dir), "--from", "human:carol",
                 "--name", "carol-fit", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    path = persona_path(people_dir, "carol-fit")
    pf = load_persona_file(path)
    held = pf.fit["held_out"]
    with capsys.disabled():
        print(f"\ncarol held-out tasks {pf.fit['held_out_tasks']}: fitted tau "
              f"{held['fitted']['tau']:.3f} rho {held['fitted']['rho']:.3f}; default tau "
              f"{held['default']['tau']:.3f} rho {held['default']['rho']:.3f}; scales "
              + ", ".join(f"{k} {v:.2f}" for k, v in pf.persona.scale.items())
              + f"; thresholds {pf.fit['thresholds']}")
    assert "held-out tasks" in out and "carol-fit" in out
    assert set(pf.fit["held_out_tasks"]).isdisjoint(pf.fit["train_tasks"])
    assert len(pf.fit["held_out_tasks"]) >= 2
    assert held["fitted"]["tau"] > held["default"]["tau"] + 0.15
    assert held["fitted"]["rho"] > held["default"]["rho"] + 0.15
    # carol cares about efficiency above all: the fit says so
    scale = dict(pf.persona.scale)
    assert scale["efficiency"] == max(scale.values())
    assert pf.likert is not None and 0 < pf.likert.noise < 0.5 and pf.likert.thresholds

    # a simulated user like any other: label simulate with its fitted Likert settings ...
    assert main(["label", "simulate", "--dataset", str(people_dir), "--persona", "carol-fit",
                 "--tasks", scenario.tasks[0]]) == 0
    assert "sim:expert:carol-fit" in capsys.readouterr().out
    labels = Dataset(people_dir).read_labels().to_pandas()
    assert (labels["persona"] == "carol-fit").sum() == 10
    # ... and a study's expert persona, also from a persona file used elsewhere
    run = tmp_path / "run"
    assert main(["study", "--dataset", str(people_dir), "--out", str(run), "--user", "expert",
                 "--persona", "carol-fit", "--tasks", scenario.tasks[0], "--rounds", "2",
                 "--workers", "-1", "--no-record"]) == 0
    study = json.loads((run / "study.json").read_text())
    assert study["config"]["personas"] == ["carol-fit"]
    other = tmp_path / "elsewhere.json"
    other.write_bytes(path.read_bytes())
    run2 = tmp_path / "run2"
    assert main(["study", "--dataset", str(scenario.path), "--out", str(run2), "--persona-file",
                 str(other), "--tasks", scenario.tasks[0], "--rounds", "2", "--workers", "-1",
                 "--no-record"]) == 0
    assert json.loads((run2 / "study.json").read_text())["config"]["personas"] == ["carol-fit"]
    assert main(["label", "simulate", "--dataset", str(people_dir), "--persona-file",
                 str(other), "--seed", "1", "--tasks", scenario.tasks[1]]) == 0
    assert "sim:expert:carol-fit" in capsys.readouterr().out


def test_too_few_ratings_is_a_clear_error_and_writes_nothing(people_dir, capsys):
    import datetime as dt

    ds = Dataset(people_dir)
    cs = ds.candidate_set(ds.task_ids()[0])
    now = dt.datetime.now(dt.UTC)
    ds.append_labels([{"label_id": f"dave/{t}", "trajectory_id": t, "task_id": cs.task_id,
                       "labeller": "dave", "source": "human", "rating": 1 + k % 5,
                       "created_at": now, "persona": None, "seed": None}
                      for k, t in enumerate(cs.trajectory_ids[:4])])
    before = sorted(p.name for p in people_dir.rglob("*"))
    assert main(["users", "fit", "--dataset", str(people_dir), "--from", "human:dave",
                 "--name", "dave-fit"]) == 2
    err = capsys.readouterr().err
    assert "human:dave has 4 usable ratings in 1 tasks" in err
    assert "needs at least 20 ratings in 3 such tasks" in err
    assert main(["users", "compare", "--dataset", str(people_dir), "--with",
                 "human:dave"]) == 2
    assert "compare needs at least 10 ratings in 2 such tasks" in capsys.readouterr().err
    assert sorted(p.name for p in people_dir.rglob("*")) == before  # nothing written
    assert main(["users", "fit", "--dataset", str(people_dir), "--from", "human:nobody",
                 "--name", "x"]) == 2
    assert "nobody called 'nobody' rated" in capsys.readouterr().err


@pytest.mark.parametrize("bad", [["--from", "robots"], ["--from", "human:"]])
def test_fit_refuses_bad_sources(people_dir, bad, capsys):
    assert main(["users", "fit", "--dataset", str(people_dir), *bad, "--name", "x"]) == 2
    assert "--from" in capsys.readouterr().err
