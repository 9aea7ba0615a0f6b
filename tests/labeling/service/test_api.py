"""The HTTP API contract, through FastAPI's TestClient (the app's lifespan runs, so the store
opens and flushes exactly as under uvicorn)."""

from __future__ import annotations

import os
from pathlib import Path

import pyarrow.dataset as pads
import pytest
from fastapi.testclient import TestClient

from coactive.datasets.dataset import Dataset
from coactive.datasets.schemas import check_values, schema
from coactive.labeling.service.app import create_app
from tests.labeling.service.conftest import bearer


def client(dataset: Path, **kw) -> TestClient:
    return TestClient(create_app(dataset, **kw))


def labels(dataset: Path):
    return Dataset(dataset).read_labels()


def feedback(dataset: Path):
    return Dataset(dataset).read_feedback()


def test_next_rate_and_the_row_lands_in_labels(dataset, tokens, task_ids):
    with client(dataset, ratings_per_trajectory=2) as c:
        r = c.get("/api/next", params={"mode": "likert"}, headers=bearer(tokens["alice"]))
        assert r.status_code == 200
        u = r.json()
        for key in ("trajectory_id", "task_id", "video_url", "item", "attributes", "objects",
                    "person_near", "progress"):
            assert key in u, key
        first_task = next(iter(task_ids))
        assert u["trajectory_id"] == task_ids[first_task][0]
        assert u["item"] == "cereal box"  # from simulation.catalogue, not the task id
        assert u["progress"]["text"] == "0 of 12 rated"
        r = c.post("/api/ratings", json={"trajectory_id": u["trajectory_id"], "rating": 4},
                   headers=bearer(tokens["alice"]))
        assert r.status_code == 201, r.text
        out = r.json()
        assert out["labeller"] == "alice" and out["rating"] == 4
        nxt = c.get("/api/next", headers=bearer(tokens["alice"])).json()
        assert nxt["trajectory_id"] != u["trajectory_id"]
        assert nxt["progress"]["text"] == "1 of 12 rated"
    t = labels(dataset)
    assert t.num_rows == 1
    row = t.to_pylist()[0]
    assert row["label_id"] == out["label_id"]
    assert (row["labeller"], row["source"], row["rating"]) == ("alice", "human", 4)
    assert row["task_id"] == first_task and row["persona"] is None and row["seed"] is None
    # same schema as the simulated labels, readable by plain pyarrow.dataset
    raw = pads.dataset(dataset / "labels").to_table()
    assert raw.schema.equals(schema("labels"), check_metadata=False)
    check_values(raw, "labels")


def test_labels_are_attributed_from_the_token_not_the_body(dataset, tokens, task_ids):
    tid = next(iter(task_ids.values()))[0]
    with client(dataset) as c:
        r = c.post("/api/ratings", json={"trajectory_id": tid, "rating": 3, "labeller": "bob"},
                   headers=bearer(tokens["alice"]))
        assert r.status_code == 422 and "labeller" in r.text  # extra fields are refused
        r = c.post("/api/ratings", json={"trajectory_id": tid, "rating": 3},
                   headers=bearer(tokens["alice"]))
        assert r.status_code == 201 and r.json()["labeller"] == "alice"
    assert labels(dataset).column("labeller").to_pylist() == ["alice"]


@pytest.mark.parametrize(
    ("headers", "body", "status", "says"),
    [
        ({}, {"rating": 3}, 401, "Authorization"),
        ({"Authorization": "Bearer nope"}, {"rating": 3}, 401, "unknown token"),
        ({"Authorization": "Basic abc"}, {"rating": 3}, 401, "Authorization"),
        (None, {"rating": 0}, 422, "greater than or equal to 1"),
        (None, {"rating": 6}, 422, "less than or equal to 5"),
        (None, {"rating": "4"}, 422, "valid integer"),
        (None, {"rating": 3.5}, 422, "integer"),
        (None, {"rating": True}, 422, "integer"),
        (None, {"rating": 3, "trajectory_id": "no-such-trajectory"}, 404, "unknown trajectory"),
        (None, {"trajectory_id": None}, 422, "rating"),
        (None, "not json at all", 422, "JSON"),
        (None, [1, 2], 422, "object"),
    ],
)
def test_bad_input_is_a_4xx_that_says_why_and_changes_nothing(
    dataset, tokens, task_ids, headers, body, status, says
):
    tid = next(iter(task_ids.values()))[0]
    h = bearer(tokens["alice"]) if headers is None else headers
    if isinstance(body, dict):
        body = {"trajectory_id": tid, **body}
    with client(dataset) as c:
        if isinstance(body, str):
            r = c.post("/api/ratings", content=body,
                       headers={**h, "Content-Type": "application/json"})
        else:
            r = c.post("/api/ratings", json=body, headers=h)
        assert r.status_code == status, r.text
        assert says.lower() in r.text.lower()
        # nothing changed: the trajectory is still the first one offered
        assert c.get("/api/next", headers=bearer(tokens["alice"])).json()["trajectory_id"] == tid
    assert labels(dataset).num_rows == 0


def test_rating_twice_is_refused(dataset, tokens, task_ids):
    tid = next(iter(task_ids.values()))[0]
    with client(dataset) as c:
        h = bearer(tokens["alice"])
        r = c.post("/api/ratings", json={"trajectory_id": tid, "rating": 2}, headers=h)
        assert r.status_code == 201
        r = c.post("/api/ratings", json={"trajectory_id": tid, "rating": 5}, headers=h)
        assert r.status_code == 409 and "already" in r.json()["detail"]
    assert labels(dataset).column("rating").to_pylist() == [2]


def test_k_distinct_labellers_and_never_the_same_trajectory_twice(dataset, tokens):
    seen: dict[str, list[str]] = {}
    with client(dataset, ratings_per_trajectory=2) as c:
        # three labellers take turns until nothing is left for anyone
        active = ["alice", "bob", "carol"]
        while active:
            for name in list(active):
                r = c.get("/api/next", headers=bearer(tokens[name]))
                if r.status_code == 204:
                    active.remove(name)
                    continue
                tid = r.json()["trajectory_id"]
                seen.setdefault(name, []).append(tid)
                assert c.post("/api/ratings", json={"trajectory_id": tid, "rating": 3},
                              headers=bearer(tokens[name])).status_code == 201
        # a full trajectory refuses a third rating even when posted without asking /api/next
        full = seen["alice"][0]
        r = c.post("/api/ratings", json={"trajectory_id": full, "rating": 1},
                   headers=bearer(tokens["boss"]))
        assert r.status_code == 409
    for name, tids in seen.items():
        assert len(tids) == len(set(tids)), f"{name} saw a trajectory twice"
    t = labels(dataset)
    per = {}
    for tid, lab in zip(t.column("trajectory_id").to_pylist(), t.column("labeller").to_pylist(),
                        strict=True):
        per.setdefault(tid, set()).add(lab)
    assert len(per) == 12 and all(len(v) == 2 for v in per.values())
    assert t.num_rows == 24


class FakeClock:
    """A monotonic clock that moves only when told to."""

    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def test_leases_keep_concurrent_labellers_apart_and_expire(dataset, tokens, task_ids):
    clock = FakeClock()
    with client(dataset, ratings_per_trajectory=1, lease_seconds=600, clock=clock) as c:
        a = c.get("/api/next", headers=bearer(tokens["alice"])).json()["trajectory_id"]
        b = c.get("/api/next", headers=bearer(tokens["bob"])).json()["trajectory_id"]
        assert a != b  # alice's lease keeps her trajectory from bob
        # bob cannot take alice's leased trajectory by posting directly
        r = c.post("/api/ratings", json={"trajectory_id": a, "rating": 3},
                   headers=bearer(tokens["bob"]))
        assert r.status_code == 409
        clock.now += 400.0
        # asking again without rating gives the same one and renews the lease ...
        assert c.get("/api/next", headers=bearer(tokens["alice"])).json()["trajectory_id"] == a
        clock.now += 599.0  # ... so it holds past its first 600 s
        r = c.post("/api/ratings", json={"trajectory_id": a, "rating": 3},
                   headers=bearer(tokens["bob"]))
        assert r.status_code == 409
        clock.now += 2.0  # alice walked away: 601 s since she last asked, her lease expired
        r = c.post("/api/ratings", json={"trajectory_id": a, "rating": 3},
                   headers=bearer(tokens["bob"]))
        assert r.status_code == 201


def test_skip_is_not_offered_again(dataset, tokens):
    with client(dataset) as c:
        h = bearer(tokens["alice"])
        first = c.get("/api/next", headers=h).json()["trajectory_id"]
        assert c.post("/api/skip", json={"mode": "likert", "trajectory_id": first},
                      headers=h).status_code == 200
        assert c.get("/api/next", headers=h).json()["trajectory_id"] != first
        assert c.post("/api/skip", json={"mode": "likert"}, headers=h).status_code == 422
    assert labels(dataset).num_rows == 0


@pytest.mark.parametrize(
    ("body", "field"),
    [({}, "trajectory_id"), ({"mode": "likert"}, "trajectory_id"),
     ({"mode": "rerank"}, "task_id"), ({"mode": "pairwise", "trajectory_id": "x"}, "other_id"),
     ({"mode": "sideways", "trajectory_id": "x"}, "mode must be")],
)
def test_a_skip_without_the_ids_of_its_mode_is_a_schema_error(dataset, tokens, body, field):
    # the schema says which ids each mode needs, and the refusal is pydantic's list of errors,
    # as /openapi.json documents for 422
    with client(dataset) as c:
        r = c.post("/api/skip", json=body, headers=bearer(tokens["alice"]))
        assert r.status_code == 422, r.text
        detail = r.json()["detail"]
        assert isinstance(detail, list) and field in str(detail)


def test_skip_keeps_accepting_the_ids_of_other_modes(dataset, tokens, task_ids):
    task = next(iter(task_ids))
    with client(dataset) as c:
        h = bearer(tokens["alice"])
        r = c.post("/api/skip", json={"mode": "rerank", "task_id": task,
                                      "trajectory_id": task_ids[task][0]}, headers=h)
        assert r.status_code == 200 and r.json() == {"skipped": True, "mode": "rerank"}
        r = c.post("/api/skip", json={"trajectory_id": task_ids[task][0]}, headers=h)
        assert r.status_code == 200 and r.json() == {"skipped": True, "mode": "likert"}


def test_a_rating_written_as_a_whole_float_is_that_integer(dataset, tokens, task_ids):
    # JSON Schema's "integer" includes 2.0, so the schema allows it and the server must too
    tid = next(iter(task_ids.values()))[0]
    with client(dataset) as c:
        r = c.post("/api/ratings", json={"trajectory_id": tid, "rating": 2.0},
                   headers=bearer(tokens["alice"]))
        assert r.status_code == 201, r.text
        assert r.json()["rating"] == 2
    assert labels(dataset).column("rating").to_pylist() == [2]


def test_every_operation_documents_401_and_bodies_document_400(dataset):
    with client(dataset) as c:
        doc = c.get("/openapi.json").json()
    for path, ops in doc["paths"].items():
        for method, op in ops.items():
            assert "401" in op["responses"], (method, path)
            if "requestBody" in op:
                assert {"400", "422"} <= set(op["responses"]), (method, path)
                assert op["responses"]["422"]["content"]["application/json"]["schema"] == {
                    "$ref": "#/components/schemas/InvalidOut"}, (method, path)


def test_rerank_and_pairwise_become_feedback_events(dataset, tokens, task_ids):
    h = bearer(tokens["bob"])
    with client(dataset) as c:
        u = c.get("/api/next", params={"mode": "rerank"}, headers=h).json()
        task = u["task_id"]
        assert [x["trajectory_id"] for x in u["ranking"]] == task_ids[task]
        assert u["top"]["trajectory_id"] == task_ids[task][0]
        pick = u["ranking"][2]["trajectory_id"]
        # wrong top, trajectory of another task, unknown task: refused
        other_task = [t for t in task_ids if t != task][0]
        bad = [
            ({"task_id": task, "shown_id": task_ids[task][1], "feedback_id": pick}, 422),
            ({"task_id": task, "shown_id": u["top"]["trajectory_id"],
              "feedback_id": task_ids[other_task][0]}, 422),
            ({"task_id": "x-none", "shown_id": "a", "feedback_id": "b"}, 404),
        ]
        for body, status in bad:
            assert c.post("/api/rerank", json=body, headers=h).status_code == status
        r = c.post("/api/rerank", json={"task_id": task, "shown_id": u["top"]["trajectory_id"],
                                        "feedback_id": pick}, headers=h)
        assert r.status_code == 201, r.text
        rerank_id = r.json()["event_id"]
        assert c.post("/api/rerank", json={"task_id": task, "shown_id": u["top"]["trajectory_id"],
                                           "feedback_id": pick}, headers=h).status_code == 409

        p = c.get("/api/next", params={"mode": "pairwise"}, headers=h).json()
        left, right = p["left"]["trajectory_id"], p["right"]["trajectory_id"]
        assert left != right and left.rsplit("-t", 1)[0] == right.rsplit("-t", 1)[0]
        assert c.post("/api/pairwise", json={"shown_id": left, "other_id": left,
                                             "preference": "better"}, headers=h).status_code == 422
        assert c.post("/api/pairwise", json={"shown_id": left, "other_id": right,
                                             "preference": "best"}, headers=h).status_code == 422
        r = c.post("/api/pairwise", json={"shown_id": left, "other_id": right,
                                          "preference": "worse"}, headers=h)
        assert r.status_code == 201, r.text
    fb = {e["kind"]: e for e in feedback(dataset).to_pylist()}
    assert set(fb) == {"rerank", "pairwise"}
    rr = fb["rerank"]
    assert rr["event_id"] == rerank_id and rr["labeller"] == "bob" and rr["source"] == "human"
    assert (rr["shown_id"], rr["feedback_id"], rr["task_id"]) == (task_ids[task][0], pick, task)
    pw = fb["pairwise"]
    assert (pw["shown_id"], pw["other_id"], pw["preference"], pw["feedback_id"]) == (
        left, right, "worse", right)
    check_values(feedback(dataset), "feedback")


def test_stats_are_for_admins_only(dataset, tokens, task_ids):
    tid = next(iter(task_ids.values()))[0]
    with client(dataset, admin_token="s3cret") as c:
        for name, r in (("alice", 1), ("bob", 2)):
            c.post("/api/ratings", json={"trajectory_id": tid, "rating": r},
                   headers=bearer(tokens[name]))
        assert c.get("/api/stats", headers=bearer(tokens["alice"])).status_code == 403
        assert c.get("/api/stats").status_code == 401
        for tok in (tokens["boss"], "s3cret"):
            s = c.get("/api/stats", headers=bearer(tok))
            assert s.status_code == 200
            s = s.json()
            assert s["ratings"] == 2 and s["sources"]["human"]["ratings"] == 2
            assert {r["labeller"]: r["ratings"] for r in s["labellers"]} == {"alice": 1, "bob": 1}
            prog = {p["labeller"]: p["likert"]["done"] for p in s["progress"]}
            assert prog["alice"] == 1 and prog["carol"] == 0
        # the --admin-token reads statistics but cannot label
        r = c.post("/api/ratings", json={"trajectory_id": tid, "rating": 3},
                   headers=bearer("s3cret"))
        assert r.status_code == 403


def test_media_is_signed_and_cannot_escape_the_dataset(dataset, tokens, tmp_path):
    (tmp_path / "secret.txt").write_text("top secret")
    os.symlink(tmp_path / "secret.txt", dataset / "videos" / "link.webm")
    with client(dataset) as c:
        svc = c.app.state.service
        u = c.get("/api/next", headers=bearer(tokens["alice"])).json()
        r = c.get(u["video_url"])
        assert r.status_code == 200 and r.content[:4] == b"\x1a\x45\xdf\xa3"  # EBML (webm)
        # partial content for seeking
        assert c.get(u["video_url"], headers={"Range": "bytes=0-9"}).status_code == 206
        path = u["video_url"].split("?")[0].removeprefix("/media/")
        assert c.get(f"/media/{path}").status_code == 403  # unsigned
        assert c.get(f"/media/{path}?sig=" + "0" * 32).status_code == 403
        for evil in ("../secret.txt", "videos/../../secret.txt", "videos/link.webm",
                     "%2e%2e/secret.txt", "/etc/passwd", "videos/%00x"):
            r = c.get(f"/media/{evil}?sig={svc.sign(evil)}")
            assert 400 <= r.status_code < 500, (evil, r.status_code)
            assert b"top secret" not in r.content and b"root:" not in r.content


def test_state_survives_a_restart(dataset, tokens):
    with client(dataset, ratings_per_trajectory=1) as c:
        tid = c.get("/api/next", headers=bearer(tokens["alice"])).json()["trajectory_id"]
        c.post("/api/ratings", json={"trajectory_id": tid, "rating": 5},
               headers=bearer(tokens["alice"]))
    with client(dataset, ratings_per_trajectory=1) as c:
        for name in ("alice", "bob"):
            r = c.get("/api/next", headers=bearer(tokens[name])).json()
            assert r["trajectory_id"] != tid
        assert c.post("/api/ratings", json={"trajectory_id": tid, "rating": 5},
                      headers=bearer(tokens["alice"])).status_code == 409


def test_openapi_and_page_are_served(dataset, tokens):
    with client(dataset) as c:
        spec = c.get("/openapi.json").json()
        for path in ("/api/next", "/api/ratings", "/api/rerank", "/api/pairwise", "/api/stats"):
            assert path in spec["paths"]
        page = c.get("/")
        assert page.status_code == 200 and "<video" in page.text
        assert c.get("/static/app.js").status_code == 200
