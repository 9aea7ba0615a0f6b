from dataclasses import replace

import numpy as np
import pytest

from coactive.datasets.candidates import CandidateSet
from coactive.errors import ConfigError
from coactive.learners import Geometric, ManualPlanner
from coactive.learners.baselines import joint_path_length, person_distances, tilt_angles
from coactive.simulation.catalogue import get_task
from coactive.simulation.feature_layout import PHI_DIM
from coactive.simulation.trajectory import Trajectory

N = 21


def _traj(task, k, *, clearance=0.15, tilt=0.0, x=None, waypoints=None):
    """Start to goal at a constant item-bottom clearance above the counter, a constant tilt
    about world x, and (optionally) a bulge of the path towards x."""
    u = np.linspace(0, 1, N)
    start, goal = np.array(task.start.position), np.array(task.goal.position)
    pos = start[None] + u[:, None] * (goal - start)[None]
    z = task.counter.top_z + task.item.shape.half_height + clearance
    pos[:, 2] = z
    if x is not None:
        pos[:, 0] += (x - pos[:, 0]) * np.sin(np.pi * u)
    q = np.tile([np.cos(tilt / 2), np.sin(tilt / 2), 0, 0], (N, 1))
    wp = waypoints if waypoints is not None else np.zeros((N, 7)) + np.linspace(0, 1, N)[:, None]
    return Trajectory(
        f"{task.task_id}/{k}",
        task.task_id,
        task.arm,
        wp,
        np.linspace(0, 5, N),
        np.hstack([pos, q]),
        "RRTConnect",
        k,
    )


def _set(task, trajs):
    return CandidateSet(
        task, tuple(t.trajectory_id for t in trajs), np.zeros((len(trajs), PHI_DIM)), tuple(trajs)
    )


def test_geometry_helpers():
    q = np.array([[0, 0, 0, 1, 0, 0, 0], [0, 0, 0, np.cos(0.3), np.sin(0.3), 0, 0]], float)
    np.testing.assert_allclose(tilt_angles(q), [0.0, 0.6], atol=1e-12)
    task = get_task("h01-knife")
    px, py, pz = task.person.position
    d = person_distances(
        np.array([[px + 1.0, py, pz + 1.0], [px, py, pz + task.person.height + 0.5]]), task.person
    )
    np.testing.assert_allclose(d, [1.0 - task.person.radius, 0.5 - task.person.radius])


def _knife_task():
    """The knife task with its customer placed 0.9 m across the counter from the straight path
    (catalogue placements may change; these tests fix their own geometry)."""
    task = get_task("h01-knife")
    x = task.start.position[0]
    return replace(task, person=replace(task.person, position=(x + 0.9, 0.15, -0.93)))


def test_manual_prefers_upright_high_and_far_from_the_person():
    task = _knife_task()
    good = _traj(task, 0, clearance=0.15, tilt=0.0)
    bad = _traj(task, 1, clearance=0.0, tilt=1.0, x=task.person.position[0] - 0.3)
    cs = _set(task, [bad, good])
    assert ManualPlanner().rank(cs).tolist() == [1, 0]
    # Each rule alone decides between otherwise equal trajectories.
    man = ManualPlanner()
    for a, b in [
        (_traj(task, 0), _traj(task, 1, tilt=0.8)),  # upright beats tilted
        (_traj(task, 0, clearance=0.15), _traj(task, 1, clearance=0.0)),  # carried beats dragged
        (
            _traj(task, 0, clearance=0.15),
            _traj(task, 1, clearance=-0.05),
        ),  # and through the counter
        (_traj(task, 0, clearance=0.15), _traj(task, 1, clearance=0.8)),  # sensible beats lofty
        (_traj(task, 0), _traj(task, 1, x=task.person.position[0] - 0.4)),  # far beats near
    ]:
        s = man.score(_set(task, [b, a]))
        assert s[1] > s[0]
    c = man.costs(task, good)
    assert c == {"tilt": 0.0, "height": 0.0, "person": 0.0}


def test_manual_ignores_people_who_are_not_there():
    task = get_task("m01-cereal")
    assert task.person is None
    assert ManualPlanner().costs(task, _traj(task, 0, x=1.2))["person"] == 0.0


def test_geometric_picks_the_shortest_joint_path():
    task = get_task("m01-cereal")
    lengths = []
    trajs = []
    for k, scale in enumerate([2.0, 0.5, 1.0, 0.5]):
        wp = np.zeros((N, 7)) + scale * np.linspace(0, 1, N)[:, None]
        trajs.append(_traj(task, k, waypoints=wp))
        lengths.append(joint_path_length(trajs[-1]))
    np.testing.assert_allclose(lengths, np.array([2.0, 0.5, 1.0, 0.5]) * np.sqrt(7))
    assert Geometric().rank(_set(task, trajs)).tolist() == [1, 3, 2, 0]


@pytest.mark.parametrize("cls", [ManualPlanner, Geometric])
def test_needs_geometry(cls, rng):
    task = get_task("m01-cereal")
    cs = CandidateSet(task, ("a", "b"), rng.normal(size=(2, PHI_DIM)))
    with pytest.raises(ConfigError, match="trajectories"):
        cls().score(cs)
