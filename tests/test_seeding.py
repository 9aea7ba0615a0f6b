"""Seeding helpers: recorded seeds reproduce draws; child seeds are stable and distinct."""

import subprocess
import sys

import numpy as np
import pytest

from coactive.errors import ConfigError
from coactive.seeding import derive_seed, np_random


def test_same_seed_same_draws():
    a, sa = np_random(7)
    b, sb = np_random(7)
    assert sa == sb == 7
    np.testing.assert_array_equal(a.random(5), b.random(5))


def test_fresh_seed_is_returned_and_reproduces():
    g, seed = np_random(None)
    first = g.random(3)
    again, _ = np_random(seed)
    np.testing.assert_array_equal(first, again.random(3))


@pytest.mark.parametrize("bad", [-1, 1.5, "3"])
def test_bad_seed_is_refused(bad):
    with pytest.raises(ConfigError, match="non-negative integer"):
        np_random(bad)


def test_derive_seed_distinct_and_stable_across_processes():
    seeds = {derive_seed(0, "m01-cereal", i) for i in range(100)}
    assert len(seeds) == 100
    assert derive_seed(0, "a") != derive_seed(1, "a")
    code = "from coactive.seeding import derive_seed; print(derive_seed(3, 'e01-eggs', 4))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert int(out.stdout) == derive_seed(3, "e01-eggs", 4)
