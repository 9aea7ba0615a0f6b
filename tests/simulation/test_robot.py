"""Baxter's arm model: joints and limits, forward kinematics, the rigid grasp, inverse kinematics,
and reachability of every task's start and goal."""

from __future__ import annotations

import numpy as np
import pytest

from coactive.errors import ConfigError, UnreachablePoseError
from coactive.simulation.catalogue import catalogue, get_task
from coactive.simulation.planner import endpoint_configs
from coactive.simulation.robot import REST_POSE, BaxterArm
from coactive.simulation.rotations import quat_to_matrix
from coactive.simulation.trajectory import ARM_JOINTS
from coactive.simulation.world import World

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def arm() -> BaxterArm:
    return BaxterArm("left")


def test_model_has_the_seven_arm_joints_with_urdf_limits(arm):
    assert arm.joint_names == ARM_JOINTS["left"]
    assert arm.model.nq == 7
    assert arm.lower.shape == arm.upper.shape == (7,)
    assert np.all(arm.lower < arm.upper)
    # Baxter's published limits: s0 +-1.7017, e1 in [-0.05, 2.618], w1 in [-1.571, 2.094]
    np.testing.assert_allclose(arm.lower[[0, 3, 5]], [-1.70168, -0.05, -1.5708], atol=1e-4)
    np.testing.assert_allclose(arm.upper[[0, 3, 5]], [1.70168, 2.618, 2.094], atol=1e-4)
    # the joints the arm does not move are all pinned: other arm, head, fingers
    assert len(REST_POSE["left"]) == 19 - 7


def test_loaded_model_is_cached_per_process(arm):
    other = BaxterArm("left")
    assert other.model is arm.model
    assert BaxterArm("right").joint_names == ARM_JOINTS["right"]


def test_fk_landmarks_follow_the_chain(arm, rng):
    q = rng.uniform(arm.lower, arm.upper, size=(20, 7))
    fr = arm.fk(q)
    assert fr.shoulder.shape == fr.elbow.shape == fr.wrist.shape == fr.gripper.shape == (20, 3)
    # the shoulder does not move with the arm's own joints (s0 rotates about its axis)
    np.testing.assert_allclose(fr.shoulder, np.repeat(fr.shoulder[:1], 20, axis=0), atol=1e-9)
    # forearm (e1 to w1) and hand (w1 to the fingertips, about 0.39 m) are rigid lengths;
    # the shoulder-elbow distance is not (s0 and s1 are offset), but it is bounded
    fore = np.linalg.norm(fr.wrist - fr.elbow, axis=1)
    hand = np.linalg.norm(fr.gripper - fr.wrist, axis=1)
    for length in (fore, hand):
        assert np.ptp(length) < 1e-9
    upper = np.linalg.norm(fr.elbow - fr.shoulder, axis=1)
    assert np.all((upper > 0.25) & (upper < 0.7))
    assert 0.3 < hand[0] < 0.45
    rot = fr.gripper_rotation
    np.testing.assert_allclose(
        rot @ np.transpose(rot, (0, 2, 1)), np.broadcast_to(np.eye(3), rot.shape), atol=1e-9
    )
    single = arm.fk(q[0])
    np.testing.assert_allclose(single.gripper[0], fr.gripper[0])
    with pytest.raises(ConfigError, match="7"):
        arm.fk(np.zeros(6))


def test_item_hangs_from_the_gripper_upright_when_it_points_down(arm, rng):
    task = get_task("m01-cereal")
    q = rng.uniform(arm.lower, arm.upper, size=(10, 7))
    fr = arm.fk(q)
    poses = arm.item_poses(q, task)
    rot = quat_to_matrix(poses[:, 3:])
    # the item's top (centre + half height along its z) is at the fingertips
    top = poses[:, :3] + rot[:, :, 2] * task.item.shape.half_height
    np.testing.assert_allclose(top, fr.gripper, atol=1e-9)
    # item z is the gripper's -z: upright exactly when the gripper points straight down
    np.testing.assert_allclose(rot[:, :, 2], -fr.gripper_rotation[:, :, 2], atol=1e-9)


def test_ik_round_trip_and_error_on_unreachable_pose(arm, rng):
    task = get_task("e02-wine")
    scene = World(task, arm).scene
    q = arm.ik(task.start, task, rng, scene=scene)
    assert not scene.in_collision(q)
    got = arm.item_poses(q, task)[0]
    np.testing.assert_allclose(got[:3], task.start.position, atol=1e-3)
    np.testing.assert_allclose(np.abs(got[3:]), np.abs(task.start.quaternion), atol=1e-3)
    far = np.array([2.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    with pytest.raises(UnreachablePoseError, match=r"e02-wine.*xyz=\(2\.500.*best residual"):
        arm.ik(far, task, rng, scene=scene, restarts=2)


def test_ik_refuses_poses_inside_obstacles(arm, rng):
    task = get_task("e01-eggs")
    laptop = next(o for o in task.objects if o.name == "laptop")
    inside = np.array([*laptop.pose.position, 1.0, 0.0, 0.0, 0.0])
    with pytest.raises(UnreachablePoseError, match="collision"):
        arm.ik(inside, task, rng, restarts=2, scene=World(task, arm).scene)


def test_every_task_start_and_goal_has_a_collision_free_ik_solution(arm):
    tasks = catalogue(include_variants=True)
    assert len(tasks) == 64
    for task in tasks:
        scene = World(task, arm).scene
        q_start, q_goal = endpoint_configs(task, arm)
        for q, pose in ((q_start, task.start), (q_goal, task.goal)):
            assert not scene.in_collision(q), (task.task_id, scene.colliding_pairs(q))
            assert np.all(q >= arm.lower - 1e-9) and np.all(q <= arm.upper + 1e-9)
            got = arm.item_poses(q, task)[0]
            np.testing.assert_allclose(got[:3], pose.position, atol=1e-3, err_msg=task.task_id)
            # upright: item z along world z
            assert quat_to_matrix(got[3:])[2, 2] > 1 - 1e-5, task.task_id
