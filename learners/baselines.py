"""The paper's two non-learning baselines: Manual (hand-coded preferences) and Geometric, the
latter in two readings.

None of them learns: ``update`` validates the feedback and ignores it.

**Manual** holds only the rules a planner designer would write down before seeing any user
(paper section 5.1; the paper notes that preferences such as "not heavy over fragile" are hard
to specify, so they are not here): keep the item upright, carry it above the counter at a
sensible height, keep it away from the person. Its score is minus a sum of costs, each in a
natural unit scaled so that one unit of each is about equally bad:

- tilt: the angle (radians) between the item's local z axis and world up, time-averaged along
  the path, plus half its worst value (a brief flip spills as surely as a long lean);
- height: how far the item's bottom leaves the carrying band ``[0.05, 0.40]`` m above the
  counter top, time-averaged, per 0.10 m, plus 5x the time-averaged depth below the counter
  top (the item would hit it);
- person: by how much the closest approach of the item's centre to the person's body (a
  vertical capsule from the floor to their height, of their torso radius) falls short of
  ``0.50`` m, per 0.10 m, plus the time-averaged shortfall (lingering near them is worse).

Time averages weigh each waypoint by its share of the duration (trapezoid rule), so a dense
stretch of waypoints does not count more than a sparse one.

**Geometric** is the planner with no preferences at all (the paper's BiRRT baseline). The
paper does not say which of its plans that is, so there are two readings:

- ``geometric`` prefers the shortest path in joint space, the sum of ||q_{k+1} - q_k|| over the
  waypoints, the length a configuration-space planner and its shortcutting minimise (ties keep
  the planner order);
- ``geometric-planner`` (:class:`PlannerFirst`) takes the candidates in the order the planner
  returned them, so its top choice is the first plan -- what a plain planner gives.

Manual and ``geometric`` judge the candidates' geometry (``CandidateSet.trajectories``), not
phi; ``geometric-planner`` needs neither.
"""

from __future__ import annotations

import numpy as np

from coactive.datasets.candidates import CandidateSet
from coactive.errors import ConfigError
from coactive.learners.base import Learner, LearnerCapabilities
from coactive.simulation import rotations
from coactive.simulation.tasks import Person, Task
from coactive.simulation.trajectory import Trajectory


def _need_trajectories(cs: CandidateSet, who: str) -> tuple[Trajectory, ...]:
    if cs.trajectories is None:
        raise ConfigError(
            f"{who} judges the candidates' geometry and needs cs.trajectories; the candidate set "
            f"of task {cs.task_id} was built without them (trajectories=None)"
        )
    return cs.trajectories


def _time_weights(times: np.ndarray) -> np.ndarray:
    """Trapezoid weights summing to 1 over the waypoints."""
    dt = np.diff(times)
    w = np.zeros_like(times)
    w[:-1] += dt / 2
    w[1:] += dt / 2
    return w / w.sum()


def tilt_angles(item_poses: np.ndarray) -> np.ndarray:
    """(N,) angle in radians between the item's local z axis and world z, from (N, 7) poses."""
    return rotations.tilt(item_poses[:, 3:7])


def person_distances(points: np.ndarray, person: Person) -> np.ndarray:
    """(N,) distance from each point to the surface of the person's body capsule (>= 0)."""
    px, py, pz = person.position
    z = np.clip(points[:, 2], pz, pz + person.height)
    d = np.sqrt((points[:, 0] - px) ** 2 + (points[:, 1] - py) ** 2 + (points[:, 2] - z) ** 2)
    return np.maximum(d - person.radius, 0.0)


class ManualPlanner(Learner):
    """Fixed hand-coded preferences (upright, sensible height above the counter, away from people).

    Hyper-parameters are the designer's rules, defaulting to the values in the module docstring.
    """

    _base_name = "manual"
    capabilities = LearnerCapabilities(online=False, needs_trajectories=True)

    def __init__(
        self,
        height_band: tuple[float, float] = (0.05, 0.40),
        safe_distance: float = 0.50,
        tilt_weight: float = 1.0,
        height_weight: float = 1.0,
        person_weight: float = 1.0,
    ):
        self.height_band = height_band
        self.safe_distance = safe_distance
        self.tilt_weight = tilt_weight
        self.height_weight = height_weight
        self.person_weight = person_weight

    def costs(self, task: Task, traj: Trajectory) -> dict[str, float]:
        """The three costs of one trajectory (before weighting), for inspection and reports."""
        lo, hi = self.height_band
        if not lo < hi:
            raise ConfigError(
                f"ManualPlanner: height_band must be (low, high), got {self.height_band}"
            )
        tw = _time_weights(traj.times)
        pos = traj.item_poses[:, :3]
        tilt = tilt_angles(traj.item_poses)
        tilt_cost = float(tw @ tilt + 0.5 * tilt.max())
        # The item is held upright: its bottom is half its height below its centre.
        clearance = pos[:, 2] - task.item.shape.half_height - task.counter.top_z
        out_of_band = np.maximum(lo - clearance, 0.0) + np.maximum(clearance - hi, 0.0)
        below = np.maximum(-clearance, 0.0)
        height_cost = float(tw @ out_of_band / 0.10 + 5.0 * (tw @ below) / 0.10)
        person_cost = 0.0
        if task.person is not None:
            short = np.maximum(self.safe_distance - person_distances(pos, task.person), 0.0)
            person_cost = float(short.max() / 0.10 + (tw @ short) / 0.10)
        return {"tilt": tilt_cost, "height": height_cost, "person": person_cost}

    def score(self, cs: CandidateSet) -> np.ndarray:
        trajs = _need_trajectories(cs, "ManualPlanner")
        out = np.empty(cs.n)
        for k, tr in enumerate(trajs):
            c = self.costs(cs.task, tr)
            out[k] = -(
                self.tilt_weight * c["tilt"]
                + self.height_weight * c["height"]
                + self.person_weight * c["person"]
            )
        return out

    # update: the base class's validate-and-ignore (fixed preferences never learn).


def joint_path_length(traj: Trajectory) -> float:
    """Sum of ||q_{k+1} - q_k|| (radians) over the trajectory's waypoints."""
    return float(np.linalg.norm(np.diff(traj.waypoints, axis=0), axis=1).sum())


class Geometric(Learner):
    """Preference-blind: the shortest joint-space path first (the paper's BiRRT baseline)."""

    _base_name = "geometric"
    capabilities = LearnerCapabilities(online=False, needs_trajectories=True)

    def __init__(self):
        pass

    def score(self, cs: CandidateSet) -> np.ndarray:
        trajs = _need_trajectories(cs, "Geometric")
        return -np.array([joint_path_length(t) for t in trajs])

    # update: the base class's validate-and-ignore (it ignores preferences by design).


class PlannerFirst(Learner):
    """Preference-blind: the planner's own order, its first plan on top (a plain planner)."""

    _base_name = "geometric-planner"
    capabilities = LearnerCapabilities(online=False)

    def __init__(self):
        pass

    def score(self, cs: CandidateSet) -> np.ndarray:
        return -np.arange(cs.n, dtype=np.float64)

    # update: the base class's validate-and-ignore (it ignores preferences by design).


__all__ = [
    "Geometric", "ManualPlanner", "PlannerFirst", "joint_path_length", "person_distances",
    "tilt_angles",
]
