"""A task's candidate set: what a learner ranks and a simulated user judges.

This is the record that crosses from ``datasets`` to ``labeling`` and ``learners``: the
task (context x), its candidate trajectories and their feature matrix. Learners see
``phi`` (and, for the hand-coded baselines, the trajectories' geometry); simulated users
see whatever their preference model needs. Neither sees the other's internals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coactive.errors import ConfigError
from coactive.simulation.feature_layout import PHI_DIM
from coactive.simulation.tasks import Task
from coactive.simulation.trajectory import Trajectory


@dataclass(frozen=True, eq=False)
class CandidateSet:
    """The candidates of one task, in a fixed order (the planner's order)."""

    task: Task
    """The context x."""
    trajectory_ids: tuple[str, ...]
    """Ids of the n candidates, in planner order."""
    phi: np.ndarray
    """(n, 219) features [phi_O | phi_E], layout in :mod:`coactive.simulation.feature_layout`."""
    trajectories: tuple[Trajectory, ...] | None = None
    """The n trajectories themselves (geometry), when loaded."""

    def __post_init__(self) -> None:
        phi = np.asarray(self.phi, dtype=np.float64)
        object.__setattr__(self, "phi", phi)
        n = len(self.trajectory_ids)
        if phi.shape != (n, PHI_DIM):
            raise ConfigError(f"phi must be ({n}, {PHI_DIM}) for {n} candidates, got {phi.shape}")
        if not np.all(np.isfinite(phi)):
            raise ConfigError(f"phi of task {self.task.task_id} holds NaN or inf")
        if self.trajectories is not None:
            ids = tuple(t.trajectory_id for t in self.trajectories)
            if ids != tuple(self.trajectory_ids):
                raise ConfigError("trajectories must be given in trajectory_ids order")
        if n < 1:
            raise ConfigError(f"task {self.task.task_id} has no candidates")

    @property
    def n(self) -> int:
        return len(self.trajectory_ids)

    @property
    def task_id(self) -> str:
        return self.task.task_id

    def index_of(self, trajectory_id: str) -> int:
        try:
            return self.trajectory_ids.index(trajectory_id)
        except ValueError:
            raise ConfigError(f"{trajectory_id!r} is not a candidate of {self.task_id}") from None


__all__ = ["CandidateSet"]
