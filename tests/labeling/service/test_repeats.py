"""Unannounced repeats (``label serve --repeat-fraction``): a trajectory the labeller already
rated comes back looking like any other unit, its rating is stored marked as a repeat, it never
counts as a judgement, and a restart remembers which were repeated."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from coactive.datasets.dataset import Dataset
from coactive.errors import ConfigError
from coactive.labeling.service.app import create_app
from coactive.labeling.service.assign import Repeats
from tests.labeling.service.conftest import bearer


def _rate_new(c, auth, n):
    done = []
    for _ in range(n):
        u = c.get("/api/next", headers=auth).json()
        assert c.post("/api/ratings", json={"trajectory_id": u["trajectory_id"], "rating": 3},
                      headers=auth).status_code == 201
        done.append(u["trajectory_id"])
    return done


def test_a_repeat_is_unannounced_marked_and_not_a_judgement(dataset, tokens):
    auth = bearer(tokens["alice"])
    gap = Repeats.MIN_GAP
    with TestClient(create_app(dataset, repeat_fraction=0.0)) as c:
        rated = _rate_new(c, auth, gap + 1)  # no repeats at fraction 0
    with TestClient(create_app(dataset, repeat_fraction=1.0, repeat_seed=3)) as c:
        u = c.get("/api/next", headers=auth).json()
        assert u["trajectory_id"] == rated[0]  # the only one old enough to repeat
        assert set(u) == {"mode", "task_id", "description", "activity", "item", "attributes",
                          "objects", "person_near", "trajectory_id", "video_url", "progress"}
        assert u["progress"]["text"] == f"{gap + 1} of 12 rated"
        again = c.get("/api/next", headers=auth).json()  # asking again: the same repeat
        assert again["trajectory_id"] == rated[0]
        r = c.post("/api/ratings", json={"trajectory_id": rated[0], "rating": 5}, headers=auth)
        assert r.status_code == 201
        nxt = c.get("/api/next", headers=auth).json()
        assert nxt["trajectory_id"] not in rated  # the new unit that waited behind it
        assert nxt["progress"]["text"] == f"{gap + 1} of 12 rated"  # a repeat is no progress
        # rating one's own earlier trajectory without being shown it again is still refused
        assert c.post("/api/ratings", json={"trajectory_id": rated[1], "rating": 1},
                      headers=auth).status_code == 409
    rows = Dataset(dataset).read_labels().to_pylist()
    assert [(r["trajectory_id"], r["rating"], r["repeat"]) for r in rows
            if r["repeat"]] == [(rated[0], 5, True)]
    assert sum(not r["repeat"] for r in rows) == gap + 1
    # a restart reads the repeat back: that trajectory is not repeated a second time
    with TestClient(create_app(dataset, repeat_fraction=1.0, repeat_seed=3)) as c:
        svc = c.app.state.service
        assert rated[0] in svc.repeats._repeated["alice"]
        assert svc.likert.judgements(rated[0]) == 1  # one judgement, not two


def test_skipping_a_repeat_forgets_it(dataset, tokens):
    auth = bearer(tokens["bob"])
    with TestClient(create_app(dataset, repeat_fraction=0.0)) as c:
        rated = _rate_new(c, auth, Repeats.MIN_GAP + 1)
    with TestClient(create_app(dataset, repeat_fraction=1.0, repeat_seed=1)) as c:
        u = c.get("/api/next", headers=auth).json()
        assert u["trajectory_id"] == rated[0]
        r = c.post("/api/skip", json={"mode": "likert", "trajectory_id": rated[0]},
                   headers=auth)
        assert r.status_code == 200
        assert c.get("/api/next", headers=auth).json()["trajectory_id"] not in rated


@pytest.mark.parametrize("bad", [-0.1, 1.5, "x"])
def test_bad_fractions_are_refused(bad):
    with pytest.raises(ConfigError, match="repeat fraction"):
        Repeats(bad)
