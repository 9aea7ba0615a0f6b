"""The checkout scene: collision checking and the named distance queries, against geometry whose
answers are known in closed form."""

from __future__ import annotations

import numpy as np
import pytest

from coactive.errors import ConfigError
from coactive.simulation.catalogue import get_task
from coactive.simulation.planner import endpoint_configs
from coactive.simulation.robot import BaxterArm
from coactive.simulation.scene import HORIZON, CheckoutScene, person_parts, world_primitives
from coactive.simulation.tasks import (
    ATTRIBUTES,
    Counter,
    Item,
    Person,
    Pose,
    SceneObject,
    Shape,
    Task,
)

pytestmark = pytest.mark.sim

COUNTER = Counter(center=(0.65, 0.0, -0.40), size=(0.50, 1.60, 0.50))  # top at z = -0.15
TOP = COUNTER.top_z


@pytest.fixture(scope="module")
def arm() -> BaxterArm:
    return BaxterArm("left")


def _toy_task(person: Person | None = None) -> Task:
    """A sphere item (r = 0.05) and two objects: a 0.2 x 0.2 x 0.1 box centred at (0.6, 0.2) and
    a cylinder (r = 0.04, h = 0.3) at (0.6, -0.2)."""
    box = SceneObject(
        "box", Shape("box", (0.2, 0.2, 0.1)), Pose((0.6, 0.2, TOP + 0.05)), ("fragile",)
    )
    cyl = SceneObject(
        "cyl", Shape("cylinder", (0.04, 0.3)), Pose((0.6, -0.2, TOP + 0.15)), ("hot", "liquid")
    )
    item = Item("ball", Shape("sphere", (0.05,)), ("heavy",))
    return Task(
        "toy",
        "human" if person else "environment",
        "toy",
        item,
        Pose((0.6, 0.5, TOP + 0.07)),
        Pose((0.6, -0.5, TOP + 0.07)),
        (box, cyl),
        person,
        COUNTER,
    )


def _at(x, y, z):
    return np.array([[x, y, z, 1.0, 0.0, 0.0, 0.0]])


def test_distances_vectors_and_below_match_closed_form(arm):
    sc = CheckoutScene(_toy_task(), arm)
    # ball centred 0.30 above the box centre: box top at TOP+0.1, ball bottom at TOP+0.25
    p = _at(0.6, 0.2, TOP + 0.30)
    d = sc.item_object_distances(p)
    assert d.shape == (1, 2)
    assert d[0, 0] == pytest.approx(0.15, abs=1e-6)
    v = sc.item_object_vectors(p)
    np.testing.assert_allclose(v[0, 0], [0.0, 0.0, -0.15], atol=1e-6)
    # to the cylinder: horizontal gap 0.4 - 0.04 - 0.05 = 0.31 (the ball is below its top)
    assert d[0, 1] == pytest.approx(0.31, abs=1e-4)
    np.testing.assert_allclose(v[0, 1], [0.0, -0.31, 0.0], atol=1e-4)
    assert sc.objects_below(p).tolist() == [[True, False]]
    assert sc.vertical_clearance(p)[0] == pytest.approx(0.15, abs=1e-9)
    # beside the box, the nearest surface below is the counter
    q = _at(0.6, 0.45, TOP + 0.30)
    assert sc.objects_below(q).tolist() == [[False, False]]
    assert sc.vertical_clearance(q)[0] == pytest.approx(0.25, abs=1e-9)
    assert sc.counter_distance(q)[0] == pytest.approx(0.25, abs=1e-6)
    assert sc.goal_distance(q)[0] == pytest.approx(np.hypot(0.95, 0.23), abs=1e-9)
    assert sc.person_distance(q)[0] == np.inf


def test_horizontal_clearance_counts_only_things_at_the_items_height(arm):
    sc = CheckoutScene(_toy_task(), arm)
    # low, between the two objects: box edge at y=0.1, cylinder edge at y=-0.16; ball r 0.05
    low = _at(0.6, 0.0, TOP + 0.06)
    assert sc.horizontal_clearance(low)[0] == pytest.approx(0.05, abs=1e-4)
    # above the box's top but below the cylinder's: only the cylinder counts
    mid = _at(0.6, 0.0, TOP + 0.20)
    assert sc.horizontal_clearance(mid)[0] == pytest.approx(0.16 - 0.05, abs=1e-4)
    # above everything: nothing to bump into sideways
    high = _at(0.6, 0.0, TOP + 0.50)
    assert sc.horizontal_clearance(high)[0] == HORIZON


def test_penetration_gives_negative_distance_and_touching_is_a_collision(arm):
    sc = CheckoutScene(_toy_task(), arm)
    inside = _at(0.6, 0.2, TOP + 0.1)  # ball centre on the box's top face
    assert sc.item_object_distances(inside)[0, 0] < 0
    assert sc.objects_below(inside)[0, 0] == np.False_


def test_tilted_item_bottom_accounts_for_the_tilt(arm):
    task = get_task("h01-knife")  # a 0.24 m tall thin box
    sc = CheckoutScene(task, arm)
    upright = np.array([[0.6, 0.0, 0.2, 1.0, 0.0, 0.0, 0.0]])
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    lying = np.array([[0.6, 0.0, 0.2, c, s, 0.0, 0.0]])  # 90 degrees about x
    assert sc.item_bottom(upright)[0] == pytest.approx(0.2 - 0.12)
    assert sc.item_bottom(lying)[0] == pytest.approx(0.2 - 0.015)  # half its y extent


def test_person_distance_and_parts(arm):
    person = Person((1.10, 0.0, -0.93))
    sc = CheckoutScene(_toy_task(person), arm)
    parts = person_parts(person)
    assert [p.name for p in parts] == ["person/legs", "person/torso", "person/head"]
    # the torso capsule (r 0.18) faces the counter at x = 0.92; ball r 0.05 at x = 0.60
    torso_z = -0.93 + 0.66 * 1.75
    d = sc.person_distance(_at(0.60, 0.0, torso_z))[0]
    assert d == pytest.approx(1.10 - 0.18 - 0.05 - 0.60, abs=1e-3)
    assert [p.name for p in world_primitives(sc.task)][:3] == ["counter", "box", "cyl"]


def test_object_attributes_matrix(arm):
    sc = CheckoutScene(_toy_task(), arm)
    attrs = sc.object_attributes()
    assert attrs.shape == (2, len(ATTRIBUTES))
    assert attrs[0].tolist() == [int(a == "fragile") for a in ATTRIBUTES]
    assert attrs[1].tolist() == [int(a in ("hot", "liquid")) for a in ATTRIBUTES]
    with pytest.raises(ConfigError, match=r"\(N, 7\)"):
        sc.item_object_distances(np.zeros((3, 6)))


def test_broad_phase_agrees_with_checking_every_pair(arm, rng):
    task = get_task("h03-soup")
    sc = CheckoutScene(task, arm)
    q_start, q_goal = endpoint_configs(task, arm)
    qs = [
        np.clip(q_start + (q_goal - q_start) * a + rng.normal(0, 0.4, 7), arm.lower, arm.upper)
        for a in rng.random(400)
    ]
    fast = np.array([sc.in_collision(q) for q in qs])
    slow = np.array([sc.in_collision_pairwise(q) for q in qs])
    assert 0.1 < fast.mean() < 0.9  # the sample mixes free and colliding configurations
    np.testing.assert_array_equal(fast, slow)


def test_collision_check_sees_arm_item_counter_and_person(arm):
    task = get_task("h01-knife")
    sc = CheckoutScene(task, arm)
    q_start, _ = endpoint_configs(task, arm)
    assert not sc.in_collision(q_start)
    # pushing the item down into the counter: IK for a pose 5 cm below the start
    low = np.array([*task.start.position, *task.start.quaternion])
    low[2] -= 0.05
    q, res = arm._dls(arm.gripper_target(low, task), q_start, arm.natural)
    assert res < 1e-3
    assert sc.in_collision(q)
    assert ("world/counter", "item") in sc.colliding_pairs(q)
