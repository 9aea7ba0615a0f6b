"""Study runs for the study, report and recording tests, on the session's tiny datasets
(``tests/conftest.py``)."""

from __future__ import annotations

import pytest

from tests.conftest import BASE, VARIANTS  # noqa: F401 (re-exported for the tests here)

SMALL_TABLE1 = dict(
    algorithms=("geometric", "manual", "tpp:robot-arm", "tpp", "mmp-online"),
    seeds=3, rounds=8, noises=(0.1,), mmp_c_grid=(0.1, 10.0),
)
"""The table1 preset, reduced: every kind of algorithm, three seeds, eight rounds."""

RUN_KEYS = ("workers", "record", "batch_size", "ray_address")


def run_preset(preset, over, dataset, run):
    """``run_study`` of a preset with ``over``: study fields and run settings together
    (``workers`` defaults to -1, in this process)."""
    from coactive.reports.study import load_config, run_study

    science = {k: v for k, v in over.items() if k not in RUN_KEYS}
    settings = {"workers": -1, **{k: v for k, v in over.items() if k in RUN_KEYS}}
    return run_study(load_config(preset, overrides=science), dataset, run, **settings)


@pytest.fixture(scope="session")
def table1_run(tiny_dataset, tmp_path_factory):
    """A reduced table1 study, run in-process, with its recording."""
    run = tmp_path_factory.mktemp("runs") / "table1"
    run_preset("table1", SMALL_TABLE1, tiny_dataset, run)
    return run


def run_in_process(config, dataset_dir, run):
    """``run_study(config, dataset_dir, run, workers=-1, record=False)``: in this process, no
    recording."""
    from coactive.reports.study import run_study

    return run_study(config, dataset_dir, run, workers=-1, record=False)
