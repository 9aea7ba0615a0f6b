"""Seeding, after Gymnasium's ``utils/seeding.py``: a seed becomes a ``SeedSequence`` and a
PCG64 ``Generator``; the seed used is returned with it so that it can be recorded.

Library code never touches global random state: every function that draws takes a
``numpy.random.Generator``; Ray tasks receive integer seeds derived here.
"""

from __future__ import annotations

import hashlib

import numpy as np

from coactive.errors import ConfigError


def np_random(seed: int | None = None) -> tuple[np.random.Generator, int]:
    """Return a Generator and the integer seed that made it (drawn fresh when ``seed`` is None)."""
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % (2**63))
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(int(seed)))), int(seed)


def derive_seed(seed: int, *keys: object) -> int:
    """A child seed of ``seed`` for a named piece of work (a task id, a cell, an index).

    Stable across processes and Python versions (no ``hash()``), so a Ray task given
    ``derive_seed(seed, task_id)`` draws the same numbers wherever it runs.
    """
    text = "\x1f".join(str(k) for k in keys).encode()
    digest = hashlib.blake2b(text, digest_size=8).digest()
    ss = np.random.SeedSequence([int(seed), int.from_bytes(digest, "little")])
    return int(ss.generate_state(1, dtype=np.uint64)[0] % (2**63))
