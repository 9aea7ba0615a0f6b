"""Shared fixtures: explicit random generators, never global seeding."""

from __future__ import annotations

import numpy as np
import pytest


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
