"""Candidate trajectories: the record every later stage reads.

A trajectory is the arm's joint path while it carries the item from the task's start to its
goal, time-stamped, with the item's world pose at each time step and the seed that made it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from coactive.errors import ConfigError

ARM_JOINTS: dict[str, tuple[str, ...]] = {
    side: tuple(f"{side}_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"))
    for side in ("left", "right")
}
"""The 7 joints of each Baxter arm, in kinematic order."""


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One candidate trajectory for a task."""

    trajectory_id: str
    """Stable id: ``<task_id>/<index>`` within a dataset (``<task_id>/zg-...`` for zero-G edits)."""
    task_id: str
    """The task it solves."""
    arm: str
    """``left`` or ``right``."""
    waypoints: np.ndarray
    """(N, 7) joint configurations of the arm, radians, in :data:`ARM_JOINTS` order."""
    times: np.ndarray
    """(N,) seconds from the start, strictly increasing, ``times[0] == 0``."""
    item_poses: np.ndarray
    """(N, 7) the item's world pose at each time: x, y, z, qw, qx, qy, qz."""
    planner: str
    """What made it: ``RRT``, ``RRTConnect`` or ``zerog`` (a user's edit)."""
    seed: int
    """The seed the sampler used for this trajectory."""
    family: str = ""
    """The sampling family it came from (e.g. ``over-low-upright``): diagnostics only."""
    meta: dict = field(default_factory=dict)
    """Free-form extra facts (planning time, number of validity checks)."""

    def __post_init__(self) -> None:
        wp = np.asarray(self.waypoints, dtype=np.float64)
        t = np.asarray(self.times, dtype=np.float64)
        ip = np.asarray(self.item_poses, dtype=np.float64)
        object.__setattr__(self, "waypoints", wp)
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "item_poses", ip)
        if wp.ndim != 2 or wp.shape[1] != 7:
            raise ConfigError(f"waypoints must be (N, 7), got {wp.shape}")
        n = wp.shape[0]
        if n < 2:
            raise ConfigError(f"a trajectory needs at least 2 waypoints, got {n}")
        if t.shape != (n,):
            raise ConfigError(f"times must be ({n},) to match waypoints, got {t.shape}")
        if ip.shape != (n, 7):
            raise ConfigError(f"item_poses must be ({n}, 7) to match waypoints, got {ip.shape}")
        if not (np.all(np.isfinite(wp)) and np.all(np.isfinite(t)) and np.all(np.isfinite(ip))):
            raise ConfigError(f"trajectory {self.trajectory_id} holds NaN or inf")
        if t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise ConfigError("times must start at 0 and increase strictly")
        if self.arm not in ARM_JOINTS:
            raise ConfigError(f"arm must be 'left' or 'right', got {self.arm!r}")

    @property
    def n_waypoints(self) -> int:
        return int(self.waypoints.shape[0])

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @property
    def joint_names(self) -> tuple[str, ...]:
        return ARM_JOINTS[self.arm]


__all__ = ["ARM_JOINTS", "Trajectory"]
