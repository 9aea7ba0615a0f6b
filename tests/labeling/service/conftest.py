"""Fixtures: a small rendered dataset (3 tasks x 4 trajectories, real webm videos) with three
labellers and an admin, fresh for each test (copied from one built per session)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from coactive.labeling.service.auth import add_labeller
from tests.labeling.service._util import build_dataset


@pytest.fixture(scope="session")
def _template(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, list[str]]]:
    return build_dataset(tmp_path_factory.mktemp("template") / "ds")


@pytest.fixture
def dataset(_template, tmp_path: Path) -> Path:
    root = tmp_path / "ds"
    shutil.copytree(_template[0], root)
    return root


@pytest.fixture
def task_ids(_template) -> dict[str, list[str]]:
    return _template[1]


@pytest.fixture
def tokens(dataset: Path) -> dict[str, str]:
    out = {name: add_labeller(dataset, name) for name in ("alice", "bob", "carol")}
    out["boss"] = add_labeller(dataset, "boss", admin=True)
    return out


def bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}
