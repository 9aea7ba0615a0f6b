"""The people scenario (:mod:`tests.people.scripted`), built once per session through the real
labelling service, and a fresh copy of its dataset for tests that write into it."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.people.scripted import Scenario, build_scenario, copy_dataset


@pytest.fixture(scope="session")
def scenario(tmp_path_factory: pytest.TempPathFactory) -> Scenario:
    return build_scenario(tmp_path_factory.mktemp("people") / "ds")


@pytest.fixture
def people_dir(scenario: Scenario, tmp_path: Path) -> Path:
    """A copy of the scenario's dataset (tests may write personas and reports into it)."""
    return copy_dataset(scenario.path, tmp_path / "ds")
