"""What the scripted people did through the service, as the tables hold it: repeats are marked
and never double-count, and `labels quality` recovers each person's bias."""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pyarrow as pa

from coactive.labeling.quality import labeller_quality
from coactive.labeling.service.agreement import table_alpha
from coactive.labeling.service_cli import main as service_main
from coactive.labeling.sources import human_ratings, read_labels, repeat_pairs
from tests.people.scripted import PEOPLE


def test_the_scripted_personas_differ_on_the_tasks(scenario, capsys):
    with capsys.disabled():
        print(f"\npersona rank correlations (mean Kendall tau over {len(scenario.tasks)} "
              "tasks): " + ", ".join(f"{a}~{b} {v:.2f}"
                                     for (a, b), v in scenario.correlations.items()))
    assert all(v < 0.5 for v in scenario.correlations.values())


def test_repeats_are_marked_and_never_a_second_rating(scenario):
    labels = read_labels(scenario.path)
    df = labels.to_pandas()
    for name, person in scenario.people.items():
        mine = df[df["labeller"] == name]
        posted_again = [p for p in person.posted if p["again"]]
        assert posted_again, f"{name} was shown no repeat at fraction {scenario.repeat_fraction}"
        # what the person experienced as a second showing is exactly what is marked
        assert sorted(mine.loc[mine["repeat"], "label_id"]) == \
            sorted(p["label_id"] for p in posted_again)
        originals = mine[~mine["repeat"]]
        assert originals["trajectory_id"].is_unique  # one original rating per trajectory
        assert set(mine.loc[mine["repeat"], "trajectory_id"]) <= set(originals["trajectory_id"])
    # a consensus sees one rating per person and trajectory, and 3 raters at most (K = 3)
    ratings = human_ratings(labels)
    assert ratings.groupby("trajectory_id")["labeller"].nunique().max() == 3
    assert len(ratings) == sum(len([p for p in s.posted if not p["again"]])
                               for s in scenario.people.values())
    pairs = repeat_pairs(labels)
    assert Counter(pairs["labeller"]) == {n: sum(p["again"] for p in s.posted)
                                          for n, s in scenario.people.items()}
    # the stats' alpha leaves repeats out: it equals alpha over the originals alone
    orig = labels.filter(pa.array(~np.asarray(labels.column("repeat").to_pylist(), bool)))
    assert table_alpha(labels) == table_alpha(orig)


def test_labels_quality_recovers_the_bias_each_person_was_given(scenario, tmp_path, capsys):
    assert service_main(["labels", "quality", "--dataset", str(scenario.path), "--out",
                         str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "alpha" in out and "alice" in out
    data = json.loads((tmp_path / "labels-quality.json").read_text())
    assert (tmp_path / "labels-quality.png").stat().st_size > 1000
    got = {r["labeller"]: r for r in data["labellers"]}
    given = {name: bias for name, _, bias in PEOPLE}  # they sum to 0: relative = absolute
    with capsys.disabled():
        print("\nbias given -> recovered: " + ", ".join(
            f"{n} {given[n]:+.2f} -> {got[n]['bias']:+.3f} (scale {got[n]['scale']:.2f})"
            for n in given))
    for name, bias in given.items():
        # tolerance 0.15 rating points: the personas' own mean ratings differ a little, and
        # ratings clipped at 1 and 5 shrink a bias
        assert abs(got[name]["bias"] - bias) < 0.15, (name, got[name]["bias"], bias)
        assert got[name]["calibrated"]
        assert got[name]["repeats"] == sum(p["again"] for p in scenario.people[name].posted)
        assert got[name]["exact_repeat"] is not None
    assert data["agreement"]["trajectories"] == len(scenario.tasks) * 10
    rows, _ = labeller_quality(read_labels(scenario.path))
    assert [r.labeller for r in rows] == sorted(given)
