"""One world per task and process: the shared arm, scene, planner and endpoints, built on first
use; and the simulation modules import in any order (no import cycle)."""

from __future__ import annotations

import pkgutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import coactive.simulation
from coactive.errors import ConfigError
from coactive.simulation.catalogue import get_task
from coactive.simulation.robot import BaxterArm
from coactive.simulation.world import World, world_for, world_with


def _fresh(task_id: str, note: str):
    """A copy of a catalogue task that no other test has asked for (its own cached world)."""
    return replace(get_task(task_id), description=f"{get_task(task_id).description} ({note})")


@pytest.mark.sim
def test_world_for_is_one_world_per_task_value_built_on_first_use():
    task = _fresh("h01-knife", "world test")
    w = world_for(task)
    assert world_for(task) is w and world_for(replace(task)) is w  # equal value, same world
    assert "scene" not in w.__dict__ and "planner" not in w.__dict__
    assert w.arm.side == task.arm
    scene = w.scene
    assert w.scene is scene and scene.arm is w.arm and scene.task == task
    assert w.planner is w.planner and w.planner.scene is scene
    # a modified copy under the same id gets a world of its own
    moved = replace(task, objects=task.objects[1:])
    assert world_for(moved) is not w and world_for(moved).scene.task == moved


@pytest.mark.sim
def test_the_expert_needs_the_arm_only():
    from coactive.labeling.checks import synthetic_candidate_set
    from coactive.labeling.preferences import ExpertUser

    task = _fresh("e01-eggs", "expert arm only")
    cs = synthetic_candidate_set(task, 3, np.random.default_rng(0))
    ExpertUser().score(cs)
    assert "scene" not in world_for(task).__dict__


@pytest.mark.sim
def test_endpoints_are_computed_once_and_handed_out_as_copies():
    task = _fresh("m03-soda", "endpoints")
    w = world_for(task)
    a, b = w.endpoints()
    a[:] = 0.0
    a2, b2 = w.endpoints()
    assert not np.all(a2 == 0.0) and np.array_equal(b2, b)
    assert w._endpoints[0] is w._endpoints[0]
    assert not w.scene.in_collision(a2) and not w.scene.in_collision(b2)


@pytest.mark.sim
def test_world_with_own_arm_or_scene_stays_outside_the_cache():
    task = _fresh("m01-cereal", "own arm")
    shared = world_for(task)
    assert world_with(task) is shared
    assert world_with(task, shared.arm) is shared
    assert world_with(task, shared.arm, shared.scene) is shared
    arm = BaxterArm(task.arm)
    own = world_with(task, arm)
    assert own is not shared and own.arm is arm and own.scene.arm is arm
    assert world_with(task, scene=own.scene).scene is own.scene
    assert world_for(task) is shared


@pytest.mark.sim
def test_world_refuses_a_mismatched_arm_or_scene():
    task = get_task("h02-scissors")
    with pytest.raises(ConfigError, match="uses the left arm, got a right arm"):
        World(task, BaxterArm("right"))
    other = world_for(get_task("m02-tomatoes")).scene
    with pytest.raises(ConfigError, match="of task m02-tomatoes, not of task h02-scissors"):
        World(task, scene=other)
    with pytest.raises(ConfigError, match="another arm"):
        World(task, BaxterArm("left"), scene=world_for(task).scene)


@pytest.mark.sim
def test_arm_joint_limits_are_the_values_the_expert_had_hard_coded():
    # Baxter's URDF limits (s0 s1 e0 e1 w0 w1 w2), which the expert once held as constants
    lower = [-1.70167993878, -2.147, -3.05417993878, -0.05, -3.059, -1.57079632679, -3.059]
    upper = [1.70167993878, 1.047, 3.05417993878, 2.618, 3.059, 2.094, 3.059]
    for side in ("left", "right"):
        arm = BaxterArm(side)
        np.testing.assert_array_equal(arm.lower, lower)
        np.testing.assert_array_equal(arm.upper, upper)


def _simulation_modules() -> list[str]:
    folder = Path(coactive.simulation.__file__).parent
    return sorted(f"coactive.simulation.{m.name}" for m in pkgutil.iter_modules([str(folder)]))


@pytest.mark.parametrize("module", _simulation_modules())
def test_each_simulation_module_imports_first_in_a_fresh_process(module):
    # an import cycle fails (or half-initialises a module) only when the wrong module comes first
    res = subprocess.run([sys.executable, "-c", f"import {module}"], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr


def test_the_arm_model_does_not_import_the_scene():
    code = ("import sys, coactive.simulation.robot; "
            "assert 'coactive.simulation.scene' not in sys.modules")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
