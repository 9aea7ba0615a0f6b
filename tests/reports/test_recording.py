"""Rerun recordings open with the Rerun SDK's reader and `rerun rrd verify`, with their entities."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from coactive.reports.recording import (
    entity,
    record_study,
    recording_entities,
    trajectory_signals,
    view_trajectory,
)


def _rerun_cli() -> str:
    exe = Path(sys.executable).parent / "rerun"
    return str(exe) if exe.exists() else (shutil.which("rerun") or "rerun")


def _verify(path: Path) -> None:
    # The rerun CLI sends anonymous analytics (a DNS lookup and tel.rerun.io, seen with strace)
    # unless it runs on CI: `CI` is the variable it reads for that. (RERUN_ANALYTICS, set here
    # before, is not one it reads.)
    res = subprocess.run([_rerun_cli(), "rrd", "verify", str(path)], capture_output=True,
                         text=True, timeout=120,
                         env={"CI": "1", "PATH": "/usr/bin:/bin"})
    assert res.returncode == 0, res.stderr
    assert "verified without error" in (res.stdout + res.stderr)


@pytest.mark.sim
def test_view_logs_scene_robot_item_and_features(tiny_dataset, tmp_path):
    out = tmp_path / "view.rrd"
    info = view_trajectory(tiny_dataset, "h01-knife/002", save=out)
    assert info["robot"] == "meshes" and info["waypoints"] == 24
    ents = recording_entities(out)
    for e in ("/world/counter", "/world/item", "/world/item_path", "/world/person/torso",
              "/features/height", "/features/tilt_deg", "/features/person_distance",
              "/world/robot/left_upper_shoulder", "/world/robot/left_wrist"):
        assert e in ents, e
    assert any(e.startswith("/world/objects/") for e in ents)
    assert sum(e.startswith("/world/robot/") for e in ents) > 20  # the link meshes
    _verify(out)


def test_study_recording_holds_curves_and_proposals(table1_run):
    path = table1_run / "study.rrd"
    assert path.exists()
    ents = recording_entities(path)
    for alg in ("tpp", "mmp-online", "geometric"):
        for col in ("regret", "avg_regret", "ndcg1", "ndcg3"):
            assert f"/curves/{alg}/{col}" in ents
    assert "/tasks/e01-eggs/proposals/tpp" in ents
    assert "/tasks/h01-knife/proposals/tpp_robot-arm" in ents
    assert "/tasks/e01-eggs/scene/counter" in ents
    _verify(path)


def test_record_study_without_a_context_reads_the_dataset(table1_run, tmp_path):
    out = record_study(table1_run, path=tmp_path / "again.rrd")
    assert "/curves/tpp/ndcg1" in recording_entities(out)


def test_signals_of_a_known_motion():
    from coactive.simulation.catalogue import get_task
    from coactive.simulation.trajectory import Trajectory

    task = get_task("h01-knife")
    n = 5
    top = task.counter.top_z
    pos = np.column_stack([np.full(n, 0.7), np.linspace(-0.3, 0.3, n),
                           top + np.linspace(0.1, 0.3, n)])
    half = np.pi / 4  # 90 degrees about x at the end
    angles = np.linspace(0, half, n)
    quats = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(n), np.zeros(n)])
    traj = Trajectory(trajectory_id="h01-knife/x", task_id="h01-knife", arm=task.arm,
                      waypoints=np.zeros((n, 7)), times=np.linspace(0, 2, n),
                      item_poses=np.hstack([pos, quats]), planner="test", seed=0)
    s = trajectory_signals(task, traj)
    np.testing.assert_allclose(s["height"], np.linspace(0.1, 0.3, n))
    np.testing.assert_allclose(s["tilt_deg"], np.linspace(0, 90, n), atol=1e-9)
    p = np.asarray(task.person.position)
    np.testing.assert_allclose(s["person_distance"],
                               np.linalg.norm(pos[:, :2] - p[:2], axis=1) - task.person.radius)
    assert (s["clearance"] >= 0).all()


def test_entity_paths_are_escaped():
    assert entity("tasks", "m01-cereal~object", "tpp:robot-arm") == \
        "tasks/m01-cereal_object/tpp_robot-arm"
    assert entity("world/robot", "left_wrist") == "world/robot/left_wrist"


@pytest.mark.sim
def test_robot_meshes_are_placed_by_pinocchios_visual_model(rng):
    import pinocchio as pin
    import trimesh

    from coactive.reports.recording import link_placements, robot_visuals, visual_model
    from coactive.simulation.robot import REST_POSE, BaxterArm
    from coactive.simulation.trajectory import ARM_JOINTS

    arm = BaxterArm("left")
    q = rng.uniform(arm.lower, arm.upper, size=(4, 7))
    visuals = robot_visuals()
    place = link_placements("left", q, sorted({v.link for v in visuals} | {"left_gripper"}))
    # the links follow the planner's arm: the gripper frame is where BaxterArm.fk puts it
    np.testing.assert_allclose(place["left_gripper"][:, :3, 3], arm.fk(q).gripper, atol=1e-12)
    # and every mesh lands where pinocchio's own geometry placements put it
    model, geometry = visual_model()
    data, gdata = model.createData(), pin.GeometryData(geometry)
    full = pin.neutral(model)
    for name, value in REST_POSE["left"].items():
        full[model.idx_qs[model.getJointId(name)]] = value
    full[[model.idx_qs[model.getJointId(j)] for j in ARM_JOINTS["left"]]] = q[-1]
    pin.forwardKinematics(model, data, full)
    pin.updateGeometryPlacements(model, data, geometry, gdata)
    meshes = [g for g in geometry.geometryObjects if g.meshPath.endswith(".glb")]
    assert len(meshes) == len(visuals) > 20
    for g, v in zip(meshes, visuals, strict=True):
        raw = np.asarray(trimesh.load(g.meshPath, force="mesh").vertices) * g.meshScale
        o_m_g = gdata.oMg[geometry.getGeometryId(g.name)]
        want = raw @ o_m_g.rotation.T + o_m_g.translation
        T = place[v.link][-1]
        np.testing.assert_allclose(v.vertices @ T[:3, :3].T + T[:3, 3], want, atol=1e-6)


@pytest.mark.sim
def test_robot_falls_back_to_capsules_without_meshes(monkeypatch, tmp_path):
    from coactive.errors import ConfigError
    from coactive.reports import recording

    def no_meshes():
        raise ConfigError("visual meshes are missing")

    monkeypatch.setattr(recording, "robot_visuals", no_meshes)
    stream = recording.new_stream("test")
    stream.save(str(tmp_path / "arm.rrd"))
    mode = recording.log_robot(stream, "left", np.zeros((3, 7)), np.linspace(0, 1, 3))
    stream.flush()
    stream.disconnect()
    assert mode == "shapes"
    assert "/world/robot/arm" in recording_entities(tmp_path / "arm.rrd")
