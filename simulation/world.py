"""One task's simulated world, built once per process and shared by everything that asks it.

A :class:`World` holds a task, the Baxter arm that carries its item, the arm's collision scene
(:class:`~coactive.simulation.scene.CheckoutScene`), the OMPL set-up in the arm's joint space
(:class:`~coactive.simulation.joint_planner.JointPlanner`) and the arm's configurations at the
task's start and goal. The candidate sampler (:mod:`coactive.simulation.planner`), the features
(:mod:`coactive.simulation.features`), the simulated expert's forward kinematics and joint limits
(:mod:`coactive.labeling.preferences`) and the zero-G editor (:mod:`coactive.labeling.feedback`)
all take it from :func:`world_for`, so a process builds a task's scene and planner once. Each part
is built on first use: the expert, which needs only the arm, never builds a scene.

:func:`world_for` keys its cache by the task's value (its id, its arm side and everything it
holds), so a modified copy of a task under the same id gets its own world. A caller that brings
its own arm or scene gets a :class:`World` around them from :func:`world_with`, outside the cache.
"""

from __future__ import annotations

from functools import cached_property, lru_cache

import numpy as np

from coactive.errors import ConfigError, UnreachablePoseError
from coactive.seeding import derive_seed, np_random
from coactive.simulation.joint_planner import JointPlanner
from coactive.simulation.robot import BaxterArm
from coactive.simulation.rotations import pose_to_array
from coactive.simulation.scene import CheckoutScene
from coactive.simulation.tasks import Task

CACHED_WORLDS = 128
"""How many tasks' worlds one process keeps (the catalogue with its variants has 64)."""


class World:
    """A task with the arm that carries its item, its collision scene, its joint planner and the
    arm's start and goal configurations; the parts are built on first use."""

    def __init__(
        self, task: Task, arm: BaxterArm | None = None, *, scene: CheckoutScene | None = None
    ) -> None:
        if scene is not None:
            if scene.task != task:
                raise ConfigError(
                    f"the scene is of task {scene.task.task_id}, not of task {task.task_id}"
                )
            if arm is not None and arm is not scene.arm:
                raise ConfigError(f"task {task.task_id}: the scene was built for another arm")
            arm = scene.arm
        arm = arm if arm is not None else BaxterArm(task.arm)
        if arm.side != task.arm:
            raise ConfigError(f"task {task.task_id} uses the {task.arm} arm, got a {arm.side} arm")
        self.task = task
        """The task: counter, objects, person, item, start and goal."""
        self.arm = arm
        """The arm that carries the item (``task.arm``)."""
        if scene is not None:
            self.__dict__["scene"] = scene

    def __repr__(self) -> str:
        return f"World(task={self.task.task_id!r}, arm={self.arm.side!r})"

    @cached_property
    def scene(self) -> CheckoutScene:
        """The arm's collision scene and the task's distance queries."""
        return CheckoutScene(self.task, self.arm)

    @cached_property
    def planner(self) -> JointPlanner:
        """OMPL in the arm's joint space, checking :attr:`scene`."""
        return JointPlanner(self.scene)

    @cached_property
    def _endpoints(self) -> tuple[np.ndarray, np.ndarray]:
        return _endpoint_configs(self.task, self.arm, self.scene)

    def endpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """Natural, collision-free joint configurations (7,) holding the item at the task's start
        and goal (copies). Raises :class:`UnreachablePoseError`."""
        q_start, q_goal = self._endpoints
        return q_start.copy(), q_goal.copy()


def _endpoint_configs(
    task: Task, arm: BaxterArm, scene: CheckoutScene
) -> tuple[np.ndarray, np.ndarray]:
    """The start configuration by IK from the natural posture, the goal by continuation from it
    (so both lie on one IK branch), with a generator of their own: the same for every
    candidate."""
    rng, _ = np_random(derive_seed(0, "endpoints", task.task_id))
    q_start = arm.ik(task.start, task, rng, scene=scene)
    s, g = pose_to_array(task.start), pose_to_array(task.goal)
    q = q_start
    # continuation: walk the item 10 cm above the counter towards the goal
    for a in np.linspace(0, 1, 6)[1:-1]:
        p = s + (g - s) * a
        p[2] = max(s[2], g[2]) + 0.10
        try:
            q = arm.ik(p, task, rng, seeds=[q], scene=scene, restarts=0)
        except UnreachablePoseError:
            continue
    q_goal = arm.ik(task.goal, task, rng, seeds=[q], scene=scene)
    return q_start, q_goal


@lru_cache(maxsize=CACHED_WORLDS)
def world_for(task: Task) -> World:
    """The process's shared :class:`World` of ``task`` (cached by the task's value)."""
    return World(task)


def world_with(
    task: Task, arm: BaxterArm | None = None, scene: CheckoutScene | None = None
) -> World:
    """:func:`world_for` when neither ``arm`` nor ``scene`` is given or both are its own;
    otherwise a :class:`World` around them, outside the cache."""
    shared = world_for(task)
    # a scene the shared world has not built yet cannot be its own: compare without building it
    own_scene = scene is None or shared.__dict__.get("scene") is scene
    if (arm is None or arm is shared.arm) and own_scene:
        return shared
    return World(task, arm, scene=scene)


__all__ = ["CACHED_WORLDS", "World", "world_for", "world_with"]
