"""The ``coactive`` command line: help lists the jobs, ``tasks`` prints the catalogue,
``sample`` summarises candidates, bad input exits with a clear message."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from coactive.cli import main
from coactive.simulation.catalogue import BASE_TASKS, catalogue


def test_help_lists_the_jobs():
    out = subprocess.run(
        [sys.executable, "-m", "coactive.cli", "--help"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    for job in ("tasks", "sample"):
        assert job in out


def test_tasks_table_shows_ids_items_objects_and_person(capsys):
    assert main(["tasks"]) == 0
    out = capsys.readouterr().out
    for t in BASE_TASKS:
        assert t.task_id in out
    assert "egg carton (fragile)" in out
    assert "laptop (electronic, fragile)" in out
    assert "~" not in out  # no variants without --all


def test_tasks_json_all_lists_every_variant(capsys):
    assert main(["tasks", "--all", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["id"] for r in rows] == [t.task_id for t in catalogue(include_variants=True)]
    knife = next(r for r in rows if r["id"] == "h01-knife")
    assert knife["person"] is True and knife["item_attributes"] == ["sharp"]
    assert {r["activity"] for r in rows} == {"manipulation", "environment", "human"}
    assert next(r for r in rows if r["id"] == "e01-eggs~object")["item"] == "tomatoes"


@pytest.mark.sim
def test_sample_prints_one_row_per_trajectory(capsys):
    assert main(["sample", "--task", "h02-scissors", "-n", "3", "--seed", "4", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["id"] for r in rows] == [f"h02-scissors/{i:03d}" for i in range(3)]
    assert all(r["planner"] in ("RRT", "RRTConnect") and r["min_person_m"] > 0 for r in rows)


def test_unknown_task_is_a_clear_error(capsys):
    assert main(["sample", "--task", "x99-nothing", "-n", "1"]) == 2
    err = capsys.readouterr().err
    assert "unknown task id 'x99-nothing'" in err and "h01-knife" in err
