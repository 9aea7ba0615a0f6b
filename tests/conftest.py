"""Shared fixtures: explicit random generators (never global seeding), tiny datasets built once
per session, and a real two-node Ray cluster on loopback.

The tiny datasets hold synthetic candidates (see
:func:`coactive.reports.benchmarks.bench_study.synthetic_dataset`): smooth joint-space motions of
Baxter's arm, the item's poses from forward kinematics and the project's real features, written
through the Dataset API, for three base tasks (one per activity type) and the three
generalisation variants of one of them. The simulated expert's labels are added for the default
persona, so studies take their nDCG gains from the ``labels`` table.
"""

from __future__ import annotations

import numpy as np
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


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def cluster():
    """A real two-node Ray cluster on loopback (:mod:`tests.ray_cluster`): yields its address
    and the environment a driver joining it runs with."""
    from tests.ray_cluster import cluster_env, start_cluster, stop_cluster

    env = cluster_env()
    proc, address = start_cluster(env)
    try:
        yield address, env
    finally:
        stop_cluster(proc)
