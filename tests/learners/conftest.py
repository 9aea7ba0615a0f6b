"""Fixtures for the learner tests: small synthetic candidate sets and a linear user."""

from __future__ import annotations

import numpy as np
import pytest

from coactive.datasets.candidates import CandidateSet
from coactive.learners.checks import synthetic_candidate_sets
from coactive.simulation.catalogue import catalogue
from coactive.simulation.feature_layout import PHI_DIM


@pytest.fixture
def candidate_sets(rng: np.random.Generator) -> list[CandidateSet]:
    return synthetic_candidate_sets(rng, n_sets=4, n_candidates=10)


def random_sets(rng: np.random.Generator, n_sets: int, n_candidates: int) -> list[CandidateSet]:
    """Candidate sets with Gaussian phi only (no geometry), on catalogue tasks."""
    tasks = catalogue()
    return [
        CandidateSet(
            task=tasks[i % len(tasks)],
            trajectory_ids=tuple(
                f"{tasks[i % len(tasks)].task_id}/{i}-{k}" for k in range(n_candidates)
            ),
            phi=rng.normal(size=(n_candidates, PHI_DIM)),
        )
        for i in range(n_sets)
    ]


def likert(scores: np.ndarray) -> np.ndarray:
    """Ratings 1-5 by quintile of ``scores`` within one set (a noise-free labeller)."""
    edges = np.quantile(scores, [0.2, 0.4, 0.6, 0.8])
    return 1.0 + np.searchsorted(edges, scores, side="right")
