"""Fuzzing the HTTP API from its own OpenAPI schema against a real server: schemathesis
generates valid (positive) and invalid (negative) requests for every operation; whatever the
body, query or token, the answer is a documented 2xx/4xx, never a 5xx."""

from __future__ import annotations

import shutil

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings

from coactive.labeling.service.auth import add_labeller
from tests.labeling.service._util import ServerProcess, build_dataset

OPERATIONS = ["GET /api/me", "GET /api/next", "POST /api/ratings", "POST /api/rerank",
              "POST /api/pairwise", "POST /api/skip", "GET /api/stats", "GET /api/scene"]
ALLOWED = {200, 201, 204, 400, 401, 403, 404, 405, 409, 415, 422}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root, _ = build_dataset(tmp_path_factory.mktemp("fuzz") / "ds", n_tasks=2, per_task=3)
    tokens = {"labeller": add_labeller(root, "fuzzer"),
              "admin": add_labeller(root, "fuzzadmin", admin=True)}
    srv = ServerProcess(root, "--ratings-per-trajectory", "50").start()
    yield srv, tokens
    srv.stop()
    shutil.rmtree(root, ignore_errors=True)


@pytest.fixture(scope="module")
def operations(server):
    srv, _ = server
    schema = schemathesis.openapi.from_url(srv.url + "/openapi.json")
    ops = {op.label: op for op in (r.ok() for r in schema.get_all_operations())}
    assert set(OPERATIONS) <= set(ops), sorted(ops)
    return ops


@pytest.mark.parametrize("mode", list(schemathesis.GenerationMode), ids=lambda m: m.value)
@pytest.mark.parametrize("label", OPERATIONS)
@pytest.mark.parametrize("auth", ["valid-token", "any-token"])
def test_no_server_errors(server, operations, label, mode, auth):
    srv, tokens = server
    token = tokens["admin"] if label == "GET /api/stats" else tokens["labeller"]
    statuses = []

    @settings(max_examples=15, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(case=operations[label].as_strategy(generation_mode=mode))
    def check(case):
        # "any-token" keeps whatever Authorization header schemathesis made up (or none)
        headers = {"Authorization": f"Bearer {token}"} if auth == "valid-token" else None
        response = case.call(base_url=srv.url, headers=headers, timeout=10)
        statuses.append(response.status_code)
        assert response.status_code in ALLOWED, (case.method, case.path, case.body,
                                                 response.status_code, response.text[:300])
        if response.status_code >= 400:
            assert response.json().get("detail"), "a 4xx must say what was wrong"

    check()
    assert statuses
