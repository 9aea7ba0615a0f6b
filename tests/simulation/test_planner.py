"""Candidate trajectories: endpoints, collision-freedom by a second means (SAPIEN PhysX contacts
on SAPIEN's own load of the URDF, not the planner's pinocchio/coal check), the rigid grasp,
determinism (same process and a fresh one), errors, and real diversity."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from coactive.errors import ConfigError, PlanningError, UnknownTaskError
from coactive.seeding import derive_seed
from coactive.simulation.catalogue import get_task
from coactive.simulation.planner import (
    default_arm,
    endpoint_configs,
    plan_between,
    retime,
    sample_candidates,
    trajectory_from_waypoints,
)
from coactive.simulation.robot import REST_POSE
from coactive.simulation.rotations import quat_to_matrix
from coactive.simulation.scene import CheckoutScene, world_primitives

pytestmark = pytest.mark.sim

TASKS = ("e01-eggs", "h01-knife", "m04-bread~both")
N = 6
SEED = 2013


@pytest.fixture(scope="module")
def sampled() -> dict:
    return {tid: sample_candidates(get_task(tid), N, SEED) for tid in TASKS}


# --------------------------------------------------------------------------- second means
class PhysxContacts:
    """Contacts between Baxter (as SAPIEN loads the URDF), the carried item and the task's
    world, from PhysX's collision detection at each configuration."""

    def __init__(self, task):
        import sapien

        from coactive.simulation.assets import baxter_urdf

        self.task = task
        self.scene = sapien.Scene([sapien.physx.PhysxCpuSystem()])
        self.scene.set_timestep(1e-5)
        loader = self.scene.create_urdf_loader()
        loader.fix_root_link = True
        builders, _, _ = loader.parse(str(baxter_urdf()))
        for lb in builders[0].link_builders:
            lb.visual_records = []  # physics only: no render system here
        self.robot = builders[0].build()
        self.names = [j.name for j in self.robot.get_active_joints()]
        self.links = {link.name: link for link in self.robot.get_links()}
        ignore = 1 << 30  # robot links and the item never collide with each other here
        for link in self.robot.get_links():
            for shape in link.get_collision_shapes():
                g = shape.get_collision_groups()
                shape.set_collision_groups([g[0], g[1], g[2] | ignore, g[3]])
        along_z = sapien.Pose(q=[np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0])  # x -> z
        for prim in world_primitives(task):
            self._add(prim.shape, prim.pose, f"world/{prim.name}", along_z, static=True)
        self.item = self._add(task.item.shape, None, "item", along_z, static=False)
        body = self.item.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
        body.disable_gravity = True
        for shape in body.get_collision_shapes():
            g = shape.get_collision_groups()
            shape.set_collision_groups([g[0], g[1], g[2] | ignore, g[3]])
        self.base = np.zeros(len(self.names))
        for i, n in enumerate(self.names):
            self.base[i] = REST_POSE[task.arm].get(n, 0.0)
        self.arm_idx = [self.names.index(n) for n in default_arm(task).joint_names]

    def _add(self, shape, pose, name, along_z, static):
        import sapien

        b = self.scene.create_actor_builder()
        s = shape.size
        if shape.kind == "box":
            b.add_box_collision(half_size=[v / 2 for v in s])
        elif shape.kind == "sphere":
            b.add_sphere_collision(radius=s[0])
        elif shape.kind == "cylinder":
            b.add_cylinder_collision(pose=along_z, radius=s[0], half_length=s[1] / 2)
        else:
            b.add_capsule_collision(pose=along_z, radius=s[0], half_length=s[1] / 2)
        actor = b.build_static(name=name) if static else b.build(name=name)
        if pose is not None:
            actor.set_pose(sapien.Pose(p=list(pose.position), q=list(pose.quaternion)))
        return actor

    def item_pose(self, q) -> tuple[np.ndarray, np.ndarray]:
        """The item's centre and the gripper's rotation from SAPIEN's own kinematics."""
        full = self.base.copy()
        full[self.arm_idx] = q
        self.robot.set_qpos(full)
        g = self.links[f"{self.task.arm}_gripper"].entity_pose
        rot = quat_to_matrix(np.asarray(g.q))
        pos = np.asarray(g.p) + rot[:, 2] * self.task.item.shape.half_height
        return pos, rot

    def penetrations(self, q, tol: float = 0.003) -> list[tuple[str, str, float]]:
        """Contacts deeper than ``tol`` metres at arm configuration ``q``."""
        import sapien

        full = self.base.copy()
        full[self.arm_idx] = q
        self.robot.set_qpos(full)
        self.robot.set_qvel(np.zeros_like(full))
        g = self.links[f"{self.task.arm}_gripper"].entity_pose
        rot = quat_to_matrix(np.asarray(g.q))
        centre = np.asarray(g.p) + rot[:, 2] * self.task.item.shape.half_height
        r_item = rot @ np.diag([-1.0, 1.0, -1.0])
        from scipy.spatial.transform import Rotation

        x, y, z, w = Rotation.from_matrix(r_item).as_quat()
        self.item.set_pose(sapien.Pose(p=list(centre), q=[w, x, y, z]))
        self.scene.step()
        out = []
        for c in self.scene.get_contacts():
            a, b = c.bodies[0].entity.name, c.bodies[1].entity.name
            if not (a.startswith("world/") or b.startswith("world/")):
                continue
            depth = min(p.separation for p in c.points) if c.points else 0.0
            if depth < -tol:
                out.append((a, b, depth))
        return out


@pytest.fixture(scope="module")
def physx():
    return {tid: PhysxContacts(get_task(tid)) for tid in TASKS}


def _dense(q: np.ndarray, sub: int = 4) -> np.ndarray:
    t = np.linspace(0, 1, sub, endpoint=False)
    pts = [q[i] + (q[i + 1] - q[i]) * tt for i in range(len(q) - 1) for tt in t]
    return np.array(pts + [q[-1]])


# --------------------------------------------------------------------------- tests
def test_candidates_have_the_documented_shape(sampled):
    for tid, trajs in sampled.items():
        assert len(trajs) == N
        for i, tr in enumerate(trajs):
            assert tr.trajectory_id == f"{tid}/{i:03d}"
            assert tr.task_id == tid
            assert tr.planner in ("RRT", "RRTConnect")
            assert 40 <= tr.n_waypoints <= 60
            assert 3.0 <= tr.duration <= 6.0
            assert tr.family
            assert tr.meta["planning_time_s"] > 0
            expected = {derive_seed(SEED, tid, i)} | {
                derive_seed(SEED, tid, i, "retry", a) for a in range(1, 8)
            }
            assert tr.seed in expected


def test_trajectories_start_and_end_at_the_task_poses(sampled):
    for tid, trajs in sampled.items():
        task = get_task(tid)
        for tr in trajs:
            np.testing.assert_allclose(tr.item_poses[0, :3], task.start.position, atol=0.01)
            np.testing.assert_allclose(tr.item_poses[-1, :3], task.goal.position, atol=0.01)
            for pose in (tr.item_poses[0], tr.item_poses[-1]):
                assert quat_to_matrix(pose[3:])[2, 2] > 0.999  # upright at pick-up and put-down


def test_item_stays_in_the_gripper(sampled, physx):
    """item pose == FK(gripper) * grasp at every step, with FK from SAPIEN, not pinocchio."""
    for tid, trajs in sampled.items():
        px = physx[tid]
        for tr in trajs:
            for q, pose in zip(tr.waypoints, tr.item_poses, strict=True):
                centre, r_grip = px.item_pose(q)
                np.testing.assert_allclose(pose[:3], centre, atol=1e-4)
                r_item = quat_to_matrix(pose[3:])
                # item z is the gripper's -z, item x the gripper's -x
                np.testing.assert_allclose(r_item[:, 2], -r_grip[:, 2], atol=1e-4)
                np.testing.assert_allclose(r_item[:, 0], -r_grip[:, 0], atol=1e-4)


def test_trajectories_are_collision_free_by_physx_contacts(sampled, physx):
    for tid, trajs in sampled.items():
        px = physx[tid]
        for tr in trajs:
            for k, q in enumerate(_dense(tr.waypoints)):
                hits = px.penetrations(q)
                assert not hits, f"{tr.trajectory_id} dense step {k}: {hits}"


def test_physx_checker_does_see_collisions():
    """The second means can fail: a configuration with the item pushed into the counter."""
    task = get_task("h01-knife")
    px = PhysxContacts(task)
    arm = default_arm(task)
    q_start, _ = endpoint_configs(task, arm)
    assert not px.penetrations(q_start)
    low = np.array([*task.start.position, *task.start.quaternion])
    low[2] -= 0.05
    q, res = arm._dls(arm.gripper_target(low, task), q_start, arm.natural)
    assert res < 1e-3
    hits = px.penetrations(q)
    assert any("item" in (a, b) and "world/counter" in (a, b) for a, b, _ in hits), hits


def test_same_seed_same_trajectories_in_this_process(sampled):
    tid = TASKS[0]
    again = sample_candidates(get_task(tid), N, SEED)
    for a, b in zip(sampled[tid], again, strict=True):
        np.testing.assert_array_equal(a.waypoints, b.waypoints)
        np.testing.assert_array_equal(a.times, b.times)
        assert (a.seed, a.family, a.planner) == (b.seed, b.family, b.planner)
    other = sample_candidates(get_task(tid), 2, SEED + 1)
    assert not np.array_equal(other[0].waypoints, sampled[tid][0].waypoints)


def test_same_seed_same_trajectories_in_a_fresh_process(sampled):
    tid = TASKS[1]
    code = textwrap.dedent(f"""
        import json, sys
        from coactive.simulation.catalogue import get_task
        from coactive.simulation.planner import sample_candidates
        trajs = sample_candidates(get_task({tid!r}), 3, {SEED})
        json.dump([t.waypoints.tolist() for t in trajs], sys.stdout)
    """)
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    fresh = json.loads(out.stdout)
    for a, b in zip(sampled[tid][:3], fresh, strict=True):
        np.testing.assert_array_equal(a.waypoints, np.asarray(b))


def test_errors_are_clear():
    with pytest.raises(UnknownTaskError, match="no-such-task"):
        get_task("no-such-task")
    task = get_task("m03-soda")
    with pytest.raises(PlanningError, match=r"m03-soda.*candidate 0 failed"):
        sample_candidates(task, 1, 0, time_limit=1e-7)
    with pytest.raises(ConfigError):
        sample_candidates(task, 1, 0, time_limit=0)
    arm = default_arm(task)
    q_start, q_goal = endpoint_configs(task, arm)
    scene = CheckoutScene(task, arm)
    bad = q_start.copy()
    # find a configuration in collision along the way down into the counter
    low = np.array([*task.start.position, *task.start.quaternion])
    low[2] -= 0.05
    bad, _ = arm._dls(arm.gripper_target(low, task), q_start, arm.natural)
    assert scene.in_collision(bad)
    with pytest.raises(PlanningError, match="start configuration is in collision"):
        plan_between(task, bad, q_goal, 1)


def test_plan_between_and_trajectory_from_waypoints_round_trip():
    task = get_task("h02-scissors")
    arm = default_arm(task)
    q_start, q_goal = endpoint_configs(task, arm)
    path = plan_between(task, q_start, q_goal, 5, time_limit=1.0)
    np.testing.assert_array_equal(path[0], q_start)
    np.testing.assert_array_equal(path[-1], q_goal)
    q, t = retime(path, 30, 4.0)
    tr = trajectory_from_waypoints(
        task, q, t, trajectory_id="h02-scissors/zg-test", planner="zerog"
    )
    assert tr.n_waypoints == 30 and tr.duration == 4.0
    np.testing.assert_allclose(tr.item_poses, arm.item_poses(q, task))


def _tilt_deg(poses: np.ndarray) -> np.ndarray:
    z = quat_to_matrix(poses[:, 3:])[:, 2, 2]
    return np.degrees(np.arccos(np.clip(z, -1, 1)))


def test_a_candidate_set_is_really_diverse():
    task = get_task("h04-skewers")
    trajs = sample_candidates(task, 24, 7)
    scene = CheckoutScene(task, default_arm(task))
    max_tilt = np.array([_tilt_deg(t.item_poses).max() for t in trajs])
    peak_height = np.array([t.item_poses[:, 2].max() for t in trajs])
    min_person = np.array([scene.person_distance(t.item_poses).min() for t in trajs])
    # vertical travel beyond the one rise and fall a smooth path needs
    z = [t.item_poses[:, 2] for t in trajs]
    bumps = np.array([np.abs(np.diff(zz)).sum() - (2 * zz.max() - zz[0] - zz[-1]) for zz in z])
    over = np.array([scene.objects_below(t.item_poses).any() for t in trajs])
    arm = default_arm(task)
    # the elbow's largest excursion from the straight line between its start and end positions
    elbow_dev = []
    for t in trajs:
        e = arm.fk(t.waypoints).elbow
        line = e[0] + (e[-1] - e[0]) * np.linspace(0, 1, len(e))[:, None]
        elbow_dev.append(np.linalg.norm(e - line, axis=1).max())
    elbow_dev = np.array(elbow_dev)
    assert max_tilt.min() < 5 and max_tilt.max() > 40, max_tilt  # upright and tilted
    assert np.ptp(peak_height) > 0.15, peak_height  # low and high
    assert np.ptp(min_person) > 0.1, min_person  # close to and away from the person
    assert bumps.max() > 0.08 and bumps.min() < 0.01, bumps  # smooth and ups-and-downs
    assert over.any() and not over.all()  # over the vase and around it
    assert elbow_dev.min() < 0.12 and elbow_dev.max() > 0.25, elbow_dev  # natural vs contorted arm
    assert len({t.family for t in trajs}) >= 6
