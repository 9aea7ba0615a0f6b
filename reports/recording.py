"""Rerun recordings: one trajectory in its scene (``coactive view``) and a study's evidence
(``RUN/study.rrd``).

Every function takes an ``rr.RecordingStream`` (or makes one) instead of using Rerun's global
recording, so library code holds no global state and two recordings can be written at once.

- :func:`log_trajectory`: the counter, the objects and the person as boxes, cylinders,
  spheres and capsules; Baxter drawn from its URDF's visual meshes: pinocchio's visual geometry
  model of the decimated copy (:func:`coactive.simulation.meshes.visual_urdf`) says which mesh
  sits where on which link, in which colour, and its forward kinematics places every link at
  every waypoint on the ``time`` timeline (the mesh files themselves are read with trimesh);
  falling back to capsules between the arm's landmarks
  (:meth:`coactive.simulation.robot.BaxterArm.fk`) when the meshes are unavailable;
  the item moving and its path as a line strip; and features over time as ``rr.Scalars``:
  the item's height above the counter, its tilt from upright, its clearance to the nearest
  object and its distance to the person.
- :func:`record_study`: learning curves (mean regret, average regret, nDCG@1, nDCG@3 per
  round, per algorithm and setting) on the ``round`` timeline, and for one seed of each
  (algorithm, task) the top-ranked trajectory's item path per round, over the task's scene.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from coactive.datasets import Dataset
from coactive.errors import CoactiveError, ConfigError, DatasetError
from coactive.simulation.assets import share_dir
from coactive.simulation.meshes import visual_urdf
from coactive.simulation.robot import REST_POSE, BaxterArm
from coactive.simulation.rotations import quat_from_z, wxyz_to_xyzw, z_axes
from coactive.simulation.trajectory import ARM_JOINTS

APP_ID = "coactive"
MAX_PROPOSAL_CELLS = 64
"""At most this many cells get their per-round top trajectories logged in ``study.rrd``."""


def _rr():
    import rerun as rr

    return rr


def new_stream(name: str = "coactive") -> Any:
    """A fresh recording stream that is not the global one."""
    rr = _rr()
    return rr.RecordingStream(f"{APP_ID}-{name}", make_default=False, make_thread_default=False)


def entity(*parts: str) -> str:
    """An entity path from free-form parts (task ids hold ``~``, algorithm names ``:``)."""
    segs = [seg for p in parts for seg in str(p).split("/") if seg]
    return "/".join(re.sub(r"[^A-Za-z0-9_\-.=]", "_", seg) for seg in segs)


# --------------------------------------------------------------------------------------------
# Geometry helpers


def _quat_rr(q: Sequence[float]) -> Any:
    """Our (w, x, y, z) quaternion as a Rerun quaternion."""
    return _rr().Quaternion(xyzw=[float(v) for v in wxyz_to_xyzw(q)])


def _shape(stream: Any, path: str, shape: Any, color: Sequence[float], label: str) -> None:
    rr = _rr()
    rgb = [int(255 * c) for c in color[:3]]
    if shape.kind == "box":
        stream.log(path, rr.Boxes3D(half_sizes=[[s / 2 for s in shape.size]], colors=[rgb],
                                    labels=[label], fill_mode="solid"), static=True)
    elif shape.kind == "cylinder":
        r, h = shape.size
        stream.log(path, rr.Cylinders3D(lengths=[h], radii=[r], colors=[rgb], labels=[label],
                                        fill_mode="solid"), static=True)
    elif shape.kind == "sphere":
        stream.log(path, rr.Ellipsoids3D(half_sizes=[[shape.size[0]] * 3], colors=[rgb],
                                         labels=[label], fill_mode="solid"), static=True)
    else:  # capsule along local z, centred
        r, length = shape.size
        stream.log(path, rr.Capsules3D(lengths=[length], radii=[r],
                                       translations=[[0, 0, -length / 2]], colors=[rgb],
                                       labels=[label]), static=True)


def log_scene(stream: Any, task: Any, root: str = "world") -> None:
    """The task's static scene: counter, objects and person."""
    rr = _rr()
    c = task.counter
    stream.log(entity(root, "counter"), rr.Boxes3D(
        centers=[c.center], half_sizes=[[s / 2 for s in c.size]], colors=[[150, 120, 90]],
        labels=["counter"], fill_mode="solid"), static=True)
    for obj in task.objects:
        path = entity(root, "objects", obj.name)
        stream.log(path, rr.Transform3D(translation=obj.pose.position,
                                        quaternion=_quat_rr(obj.pose.quaternion)), static=True)
        attrs = f" ({', '.join(obj.attributes)})" if obj.attributes else ""
        _shape(stream, entity(root, "objects", obj.name, "shape"), obj.shape, obj.color,
               obj.name + attrs)
    if task.person is not None:
        p = task.person
        x, y, z = p.position
        torso = 0.8 * p.height - 2 * p.radius
        stream.log(entity(root, "person", "torso"), rr.Capsules3D(
            lengths=[torso], radii=[p.radius], translations=[[x, y, z + p.radius]],
            colors=[[230, 180, 150]], labels=["person"]), static=True)
        stream.log(entity(root, "person", "head"), rr.Ellipsoids3D(
            centers=[[x, y, z + 0.9 * p.height]], half_sizes=[[0.11, 0.11, 0.12]],
            colors=[[230, 180, 150]], fill_mode="solid"), static=True)


# --------------------------------------------------------------------------------------------
# The robot


@dataclass(frozen=True, eq=False)
class _Visual:
    link: str
    vertices: np.ndarray  # (m, 3) in the link frame (the visual's origin and scale applied)
    faces: np.ndarray  # (k, 3)
    normals: np.ndarray | None
    color: tuple[int, int, int]


@lru_cache(maxsize=1)
def visual_model() -> tuple[Any, Any]:
    """Pinocchio's model of the whole robot and its visual ``GeometryModel``, from the decimated
    visual URDF (:func:`coactive.simulation.meshes.visual_urdf`). Cached per process: read-only
    data, not state."""
    import pinocchio as pin

    return pin.buildModelsFromUrdf(str(visual_urdf(decimate=True)),
                                   package_dirs=[str(share_dir())], geometry_types=pin.VISUAL)


@lru_cache(maxsize=1)
def robot_visuals() -> tuple[_Visual, ...]:
    """Baxter's visual meshes (decimated), each in its link's frame, with the URDF's colour
    (pinocchio's visual geometry says where and which; trimesh reads the files). Boxes and
    cylinders of the URDF's visuals are not drawn. Cached per process: read-only data."""
    import trimesh

    model, geometry = visual_model()
    out = []
    for g in geometry.geometryObjects:
        if not os.path.isfile(g.meshPath):  # a box or cylinder: its "path" is the shape's name
            continue
        mesh = trimesh.load(g.meshPath, force="mesh")
        if len(mesh.faces) == 0:
            continue
        frame = model.frames[g.parentFrame]
        # pinocchio places a geometry relative to its joint; the link's frame sits on that joint
        in_link = frame.placement.actInv(g.placement)
        rot, pos = in_link.rotation, in_link.translation
        verts = (np.asarray(mesh.vertices) * np.asarray(g.meshScale)) @ rot.T + pos
        normals = np.asarray(mesh.vertex_normals) @ rot.T
        color = tuple(int(round(255 * float(c))) for c in g.meshColor[:3])
        out.append(_Visual(frame.name, verts.astype(np.float32),
                           np.asarray(mesh.faces, dtype=np.uint32), normals.astype(np.float32),
                           color))
    return tuple(out)


def link_placements(side: str, waypoints: np.ndarray,
                    links: Sequence[str]) -> dict[str, np.ndarray]:
    """(N, 4, 4) world placement of each of ``links`` at each arm configuration, with every
    other joint at the arm's rest pose (:data:`coactive.simulation.robot.REST_POSE`): pinocchio's
    forward kinematics of :func:`visual_model`."""
    import pinocchio as pin

    model, _ = visual_model()
    data = model.createData()
    q = pin.neutral(model)
    for name, value in REST_POSE[side].items():
        q[model.idx_qs[model.getJointId(name)]] = value
    idx = [model.idx_qs[model.getJointId(j)] for j in ARM_JOINTS[side]]
    fids = {ln: model.getFrameId(ln) for ln in links if model.existFrame(ln)}
    out = {ln: np.empty((len(waypoints), 4, 4)) for ln in fids}
    for i, wp in enumerate(np.asarray(waypoints)):
        q[idx] = wp
        pin.framesForwardKinematics(model, data, q)
        for ln, fid in fids.items():
            out[ln][i] = data.oMf[fid].homogeneous
    return out


def log_robot(stream: Any, side: str, waypoints: np.ndarray, times: np.ndarray,
              root: str = "world/robot") -> str:
    """Baxter at every waypoint on the ``time`` timeline; returns ``meshes`` or ``shapes``."""
    rr = _rr()
    try:
        visuals = robot_visuals()
    except (CoactiveError, OSError):  # no meshes (a stripped install): the arm from its landmarks
        visuals = ()
    if visuals:
        links = sorted({v.link for v in visuals})
        place = link_placements(side, waypoints, links)
        moving = [ln for ln in links if ln in place
                  and not np.allclose(place[ln], place[ln][0:1], atol=1e-9)]
        for k, v in enumerate(visuals):
            if v.link not in place:
                continue
            path = entity(root, v.link)
            stream.log(entity(root, v.link, f"mesh{k}"), rr.Mesh3D(
                vertex_positions=v.vertices, triangle_indices=v.faces, vertex_normals=v.normals,
                albedo_factor=[*v.color, 255]), static=True)
            if v.link not in moving:
                T = place[v.link][0]
                stream.log(path, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]),
                           static=True)
        for i, t in enumerate(times):
            stream.set_time("time", duration=float(t))
            stream.set_time("step", sequence=i)
            for ln in moving:
                T = place[ln][i]
                stream.log(entity(root, ln), rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
        return "meshes"
    fr = BaxterArm(side).fk(waypoints)
    for i, t in enumerate(times):
        stream.set_time("time", duration=float(t))
        stream.set_time("step", sequence=i)
        pts = np.stack([fr.shoulder[i], fr.elbow[i], fr.wrist[i], fr.gripper[i]])
        d = np.diff(pts, axis=0)
        lengths = np.linalg.norm(d, axis=1)
        quats = [_quat_rr(quat_from_z(v)) for v in d]
        stream.log(entity(root, "arm"), rr.Capsules3D(
            lengths=lengths, radii=[0.06, 0.05, 0.04], translations=pts[:-1],
            quaternions=quats, colors=[[180, 30, 30]]))
    return "shapes"


# --------------------------------------------------------------------------------------------
# Features over time


def trajectory_signals(task: Any, traj: Any) -> dict[str, np.ndarray]:
    """Per-waypoint signals of the item: height above the counter (m), tilt from upright
    (degrees), clearance to the nearest object's box (m) and, with a person, the distance
    from the item to the person's vertical axis minus their radius (m)."""
    poses = np.asarray(traj.item_poses)
    pos = poses[:, :3]
    up = z_axes(poses[:, 3:])
    out = {
        "height": pos[:, 2] - task.counter.top_z,
        "tilt_deg": np.degrees(np.arccos(np.clip(up[:, 2], -1.0, 1.0))),
    }
    if task.objects:
        gaps = []
        for obj in task.objects:
            half = _half_extents(obj.shape)
            d = np.maximum(np.abs(pos - np.asarray(obj.pose.position)) - half, 0.0)
            gaps.append(np.linalg.norm(d, axis=1))
        out["clearance"] = np.min(np.stack(gaps), axis=0)
    if task.person is not None:
        p = np.asarray(task.person.position)
        out["person_distance"] = np.linalg.norm(pos[:, :2] - p[:2], axis=1) - task.person.radius
    return out


def _half_extents(shape: Any) -> np.ndarray:
    if shape.kind == "box":
        return np.asarray(shape.size) / 2
    if shape.kind == "cylinder":
        r, h = shape.size
        return np.array([r, r, h / 2])
    if shape.kind == "sphere":
        return np.full(3, shape.size[0])
    r, length = shape.size
    return np.array([r, r, length / 2 + r])


def log_trajectory(stream: Any, task: Any, traj: Any, *, robot: bool = True,
                   root: str = "world") -> dict[str, Any]:
    """Log one trajectory in its scene; returns what was logged (entity paths, robot mode)."""
    rr = _rr()
    if traj.task_id != task.task_id:
        raise ConfigError(
            f"trajectory {traj.trajectory_id} is for {traj.task_id}, not {task.task_id}")
    stream.log(root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    log_scene(stream, task, root)
    poses = np.asarray(traj.item_poses)
    item_path = entity(root, "item")
    stream.log(entity(root, "item_path"), rr.LineStrips3D([poses[:, :3]], colors=[[255, 200, 0]],
                                                          radii=[0.005]), static=True)
    _shape(stream, entity(root, "item", "shape"), task.item.shape, task.item.color,
           task.item.name
           + (f" ({', '.join(task.item.attributes)})" if task.item.attributes else ""))
    mode = log_robot(stream, traj.arm, traj.waypoints, traj.times, entity(root, "robot")) \
        if robot else "none"
    signals = trajectory_signals(task, traj)
    for i, t in enumerate(traj.times):
        stream.set_time("time", duration=float(t))
        stream.set_time("step", sequence=i)
        stream.log(item_path, rr.Transform3D(translation=poses[i, :3],
                                             quaternion=_quat_rr(poses[i, 3:])))
        for name, values in signals.items():
            stream.log(entity("features", name), rr.Scalars(float(values[i])))
    return {"robot": mode, "signals": sorted(signals), "waypoints": int(len(traj.times))}


def view_trajectory(dataset_dir: str | Path, trajectory_id: str, *, save: str | Path | None = None,
                    spawn: bool = False, robot: bool = True) -> dict[str, Any]:
    """``coactive view``: log ``trajectory_id`` of the dataset to ``save`` (an .rrd file) or
    to a spawned viewer. Returns what was logged."""
    if (save is None) == (not spawn):
        raise ConfigError("give exactly one of save= (an .rrd path) or spawn=True")
    ds = Dataset(dataset_dir)
    task_id = trajectory_id.rpartition("/")[0]
    if task_id not in ds.task_ids():
        raise DatasetError(
            f"trajectory {trajectory_id!r}: task {task_id!r} is not in {dataset_dir}")
    cs = ds.candidate_set(task_id, with_trajectories=True)
    traj = cs.trajectories[cs.index_of(trajectory_id)]
    stream = new_stream("view")
    if spawn:
        stream.spawn()
    else:
        Path(save).parent.mkdir(parents=True, exist_ok=True)
        stream.save(str(save))
    info = log_trajectory(stream, cs.task, traj, robot=robot)
    stream.flush()
    stream.disconnect()
    return info


# --------------------------------------------------------------------------------------------
# Studies


def record_study(run: str | Path, ctx: Any = None, *, path: str | Path | None = None) -> Path:
    """Write the study's recording (default ``RUN/study.rrd``, written to a temporary file and
    renamed into place). ``ctx``: the :class:`coactive.reports.study.StudyContext` whose candidate
    sets hold the trajectories; without one, the trajectories are read from the study's dataset."""
    rr = _rr()
    from coactive.reports.study.tables import read_rounds, read_study, read_trace

    run = Path(run)
    out = Path(path) if path is not None else run / "study.rrd"
    df = read_rounds(run)
    trace = read_trace(run)
    # a stream cell's rounds rank the task in context_task (null: the cell's own task)
    trace = trace.assign(task_id=trace["context_task"].fillna(trace["task_id"]))
    sets: Mapping[str, Any]
    if ctx is not None:
        sets = ctx.sets
    else:
        ds = Dataset(read_study(run)["dataset"])
        wanted = sorted(set(trace["task_id"]))[:MAX_PROPOSAL_CELLS]
        sets = {cs.task_id: cs for cs in ds.candidate_sets(wanted, with_trajectories=True)}
    tmp = out.with_name(f".{out.name}.tmp")
    stream = new_stream("study")
    stream.save(str(tmp))
    # Learning curves: mean over tasks and seeds, per algorithm and setting.
    settings = ["algorithm", "alpha", "noise", "persona"]
    multi = {c: df[c].nunique(dropna=False) > 1 for c in settings[1:]}
    for key, g in df.groupby(settings, dropna=False):
        alg, alpha, noise, persona = key
        name = [alg] + [f"{c}={v}" for c, v in zip(settings[1:], key[1:], strict=True) if multi[c]]
        curve = g.groupby("round")[["regret", "avg_regret", "ndcg1", "ndcg3", "bound"]].mean()
        for r, row in curve.iterrows():
            stream.set_time("round", sequence=int(r))
            for col in ("regret", "avg_regret", "ndcg1", "ndcg3", "bound"):
                if math.isfinite(row[col]):
                    stream.log(entity("curves", *name, col), rr.Scalars(float(row[col])))
    # Top-ranked trajectory per round, for the first seed of each (algorithm, task).
    first_seed = trace.groupby(["algorithm", "task_id"])["seed"].transform("min")
    t0 = trace[trace["seed"] == first_seed]
    t0 = t0[(t0["alpha"] == t0["alpha"].max()) & (t0["noise"] == t0["noise"].min())]
    logged_scenes: set[str] = set()
    several_personas = t0["persona"].nunique() > 1
    cells = list(t0.groupby(["algorithm", "task_id", "persona"], dropna=False))[:MAX_PROPOSAL_CELLS]
    for (alg, task_id, persona), g in cells:
        cs = sets.get(task_id)
        if cs is None or cs.trajectories is None:
            continue
        if task_id not in logged_scenes:
            log_scene(stream, cs.task, entity("tasks", task_id, "scene"))
            logged_scenes.add(task_id)
        base = entity("tasks", task_id, "proposals", alg,
                      *([persona] if persona and several_personas else []))
        for _, row in g.iterrows():
            stream.set_time("round", sequence=int(row["round"]))
            traj = cs.trajectories[cs.index_of(row["top_trajectory_id"])]
            stream.log(base, rr.LineStrips3D([np.asarray(traj.item_poses)[:, :3]],
                                             colors=[[40, 120, 255]], radii=[0.006],
                                             labels=[row["top_trajectory_id"]]))
    stream.flush()
    stream.disconnect()
    os.replace(tmp, out)
    return out


def recording_entities(path: str | Path) -> set[str]:
    """The entity paths an .rrd file holds, read back with the Rerun SDK's own reader."""
    from rerun.chunk import RrdReader

    return {str(c.entity_path) for c in RrdReader(path).stream()}


__all__ = [
    "log_robot", "log_scene", "log_trajectory", "new_stream", "record_study",
    "recording_entities", "robot_visuals", "trajectory_signals", "view_trajectory",
]
