"""The OpenAPI document tells the truth: schemathesis's own command line, run as a user's script
would (``st run URL/openapi.json -H 'Authorization: Bearer TOKEN' --checks all --mode all``)
against ``coactive label serve`` on a small rendered dataset, reports no failure.

"All checks" means: no 5xx; every status code and header answered is documented; every body
matches its documented schema; whatever the schema refuses is refused (negative data); whatever
it allows is accepted (positive data: a 422 for a schema-valid request is a failure); requests
without or with a wrong token are refused. Run once with a labeller's token, as the issue
reproduced it, and once with an admin labeller's token, so that /api/stats answers 200 too.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys

import pytest

from coactive.labeling.service.auth import add_labeller
from tests.labeling.service._util import ServerProcess, build_dataset


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    root, _ = build_dataset(tmp_path_factory.mktemp("openapi") / "ds", n_tasks=2, per_task=3)
    tokens = {"labeller": add_labeller(root, "st-labeller"),
              "admin": add_labeller(root, "st-admin", admin=True)}
    srv = ServerProcess(root, "--ratings-per-trajectory", "50").start()
    yield srv, tokens
    srv.stop()
    shutil.rmtree(root, ignore_errors=True)


@pytest.mark.parametrize("who", ["labeller", "admin"])
def test_schemathesis_cli_with_every_check_finds_no_failure(served, who, tmp_path):
    srv, tokens = served
    cmd = [sys.executable, "-m", "schemathesis.cli", "--no-color", "run",
           f"{srv.url}/openapi.json", "-H", f"Authorization: Bearer {tokens[who]}",
           "--checks", "all", "--mode", "all", "--seed", "20261215",
           "--request-timeout", "10"]
    # cwd: schemathesis keeps its example database (.hypothesis) there
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    out = proc.stdout + proc.stderr
    summary = out.strip().splitlines()[-1] if out.strip() else ""
    assert proc.returncode == 0, out[-6000:]
    assert "failure" not in summary and "error" not in summary, out[-6000:]
    tested = re.search(r"Tested: (\d+)", out)
    assert tested and int(tested.group(1)) >= 8, out[-3000:]
    generated = re.search(r"(\d+) generated, (\d+) passed", out)
    assert generated and int(generated.group(1)) > 100, out[-3000:]
