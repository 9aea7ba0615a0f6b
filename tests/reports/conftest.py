"""Tiny datasets for the study, report and recording tests, built once per session.

Synthetic candidates (see :func:`coactive.reports.benchmarks.bench_study.synthetic_dataset`): smooth
joint-space motions of Baxter's arm, the item's poses from forward kinematics and the project's
real features, written through the Dataset API, for three base tasks (one per activity type)
and the three generalisation variants of one of them. The simulated expert's labels are added
for the default persona, so the studies take their nDCG gains from the ``labels`` table.
"""

from __future__ import annotations

import pytest

BASE = ("m01-cereal", "e01-eggs", "h01-knife")
VARIANTS = ("m01-cereal~object", "m01-cereal~env", "m01-cereal~both")


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    from coactive.datasets import Dataset
    from coactive.labeling.likert import label_dataset
    from coactive.reports.benchmarks.bench_study import synthetic_dataset

    out = synthetic_dataset(tmp_path_factory.mktemp("data") / "ds", BASE + VARIANTS, per_task=10,
                            seed=7)
    label_dataset(Dataset(out), "expert", persona="default", seed=0, noise=0.0)
    return out


@pytest.fixture(scope="session")
def base_only_dataset(tmp_path_factory):
    from coactive.reports.benchmarks.bench_study import synthetic_dataset

    return synthetic_dataset(tmp_path_factory.mktemp("data") / "base", BASE[:2], per_task=6,
                             seed=3)


SMALL_TABLE1 = dict(
    algorithms=("geometric", "manual", "tpp:robot-arm", "tpp", "mmp-online"),
    seeds=3, rounds=8, noises=(0.1,), workers=-1, mmp_c_grid=(0.1, 10.0),
)
"""The table1 preset, reduced: every kind of algorithm, three seeds, eight rounds."""


@pytest.fixture(scope="session")
def table1_run(tiny_dataset, tmp_path_factory):
    """A reduced table1 study, run in-process, with its recording."""
    from coactive.reports.study import load_config, run_study

    run = tmp_path_factory.mktemp("runs") / "table1"
    run_study(load_config("table1", overrides=SMALL_TABLE1), tiny_dataset, run)
    return run


def run_in_process(config, dataset_dir, run):
    """``run_study(config, dataset_dir, run, workers=-1, record=False)``: in this process, no
    recording. Run-time settings are keywords of run_study; where this tree still holds them
    as StudyConfig fields (before the study package split), they are set there instead."""
    import dataclasses
    import inspect

    from coactive.reports.study import run_study

    if "workers" in inspect.signature(run_study).parameters:
        return run_study(config, dataset_dir, run, workers=-1, record=False)
    return run_study(dataclasses.replace(config, workers=-1, record=False), dataset_dir, run)
