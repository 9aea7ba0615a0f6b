"""What the page's 3D scene (``static/scene3d.js``) needs from the server: Baxter's model for the
browser and a JSON description of one trajectory's scene.

- :class:`RobotModel`: the render-only URDF coactive's renderer loads
  (:func:`coactive.simulation.meshes.visual_urdf`, decimated), rewritten for a browser: each
  visual mesh is named by its file name under ``/robot/meshes/`` instead of an absolute path on
  this machine, and the ``<collision>`` elements (which name the original DAE files) are
  dropped. The mesh files are served read-only from coactive's cache, and only those the URDF
  names: a request is looked up by name in that allow-list and never joined to a path, so no
  ``..``, absolute path or symlink can reach another file. The model is public data (the
  example-robot-data package's Baxter) and holds nothing of the dataset, so these routes need
  no token: the browser's loaders fetch them as plain URLs.
- :func:`scene_description`: the task's world (counter, objects with their shapes, poses,
  attributes and colours, the person's capsules, the item's shape), the video's camera, and per
  time step the arm's joint angles and the item's pose, from the dataset's ``trajectories``
  table. The world is the collision scene's (:func:`coactive.simulation.scene.world_primitives`)
  and the colours the renderer's, so the 3D view shows what the video shows.

Coordinates are coactive's world frame throughout: Baxter's ``base``, x forward (across the
counter), y to the robot's left, z up, metres; quaternions are [w, x, y, z]. The browser
module adapts three.js (y up by default) to it in one place.
"""

from __future__ import annotations

import threading
import xml.etree.ElementTree as ET
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from coactive.errors import DatasetError

ROBOT_URL = "/robot/baxter.urdf"
MESH_URL = "/robot/meshes/"


@dataclass(frozen=True)
class RobotModel:
    """Baxter's visual model, rewritten for the browser, and the mesh files it may fetch."""

    urdf: str
    """The URDF text: visual meshes named ``meshes/<file>`` (relative to ``/robot/``), no
    collision elements."""
    meshes: dict[str, Path]
    """File name -> absolute path in coactive's cache: the allow-list of ``/robot/meshes/``."""

    @classmethod
    def build(cls, source: Path | None = None) -> RobotModel:
        """From ``source`` (default: the decimated :func:`visual_urdf`, built on first use)."""
        if source is None:
            from coactive.simulation.meshes import visual_urdf

            source = visual_urdf(decimate=True)
        root = ET.parse(source).getroot()
        home = source.parent.resolve()
        meshes: dict[str, Path] = {}
        for link in root.findall("link"):
            for collision in link.findall("collision"):
                link.remove(collision)
            for mesh in link.findall("visual/geometry/mesh"):
                path = Path(mesh.get("filename", "")).resolve()
                # only files of the cache directory the URDF was built in
                if not path.is_relative_to(home) or not path.is_file():
                    raise DatasetError(f"{source}: visual mesh {path} is not a file under {home}")
                if meshes.setdefault(path.name, path) != path:
                    raise DatasetError(f"{source}: two visual meshes named {path.name}")
                mesh.set("filename", "meshes/" + path.name)
        return cls(urdf=ET.tostring(root, encoding="unicode"), meshes=meshes)


class RobotModels:
    """The model, built once per process on first request (building the decimated meshes can
    take a while on a fresh machine; later processes reuse coactive's cache)."""

    def __init__(self, source: Path | None = None) -> None:
        self._source = source
        self._model: RobotModel | None = None
        self._lock = threading.Lock()

    def get(self) -> RobotModel:
        with self._lock:
            if self._model is None:
                self._model = RobotModel.build(self._source)
            return self._model


def _r(values: Any, digits: int = 6) -> list[float]:
    return [round(float(v), digits) for v in values]


def _shape(shape: Any) -> dict[str, Any]:
    return {"kind": shape.kind, "size": _r(shape.size)}


def scene_description(task: Any, trajectory: Any) -> dict[str, Any]:
    """The JSON the 3D scene shows: ``task``'s world and ``trajectory``'s motion (see the module
    docstring for the frame)."""
    from coactive.simulation.render import COUNTER_RGB, DEFAULT_CAMERA, FLOOR_Z, PERSON_RGB
    from coactive.simulation.robot import rest_pose
    from coactive.simulation.scene import world_primitives

    colors = {o.name: o.color for o in task.objects}
    attributes = {o.name: list(o.attributes) for o in task.objects}
    counter, objects, parts = None, [], []
    for prim in world_primitives(task):
        entry = {"name": prim.name, "shape": _shape(prim.shape),
                 "position": _r(prim.pose.position), "orientation": _r(prim.pose.quaternion)}
        if prim.role == "counter":
            counter = {**entry, "top_z": round(task.counter.top_z, 6), "color": _r(COUNTER_RGB)}
        elif prim.role == "object":
            objects.append({**entry, "attributes": attributes.get(prim.name, []),
                            "color": _r(colors.get(prim.name, (0.5, 0.5, 0.5)))})
        else:
            part = prim.name.split("/")[-1]
            parts.append({**entry, "name": part,
                          "color": _r(PERSON_RGB.get(part, PERSON_RGB["torso"]))})
    person = None
    if task.person is not None:
        person = {"position": _r(task.person.position), "height": task.person.height,
                  "parts": parts}
    floor_z = task.person.position[2] if task.person is not None else FLOOR_Z
    cam = DEFAULT_CAMERA
    poses = trajectory.item_poses
    return {
        "trajectory_id": trajectory.trajectory_id,
        "task_id": task.task_id,
        "description": task.description,
        "frame": "world (Baxter base): x forward, y left, z up; metres; quaternions w, x, y, z",
        "floor_z": round(float(floor_z), 6),
        "counter": counter,
        "objects": objects,
        "person": person,
        "item": {"name": task.item.name, "shape": _shape(task.item.shape),
                 "attributes": list(task.item.attributes), "color": _r(task.item.color)},
        "goal": {"position": _r(task.goal.position), "orientation": _r(task.goal.quaternion)},
        "camera": {"position": _r(cam.position), "look_at": _r(cam.look_at),
                   "fovy_deg": round(float(cam.fovy) * 180.0 / 3.141592653589793, 4)},
        "robot": {"urdf": ROBOT_URL, "arm": trajectory.arm,
                  "joints": list(trajectory.joint_names),
                  "fixed_joints": {k: round(float(v), 6)
                                   for k, v in rest_pose(trajectory.arm).items()}},
        "times": _r(trajectory.times),
        "joint_angles": [_r(q) for q in trajectory.waypoints],
        "item_positions": [_r(p[:3]) for p in poses],
        "item_orientations": [_r(p[3:]) for p in poses],
    }


class TrajectoryCache:
    """A few tasks' trajectories, read from the dataset on demand (least recently used out)."""

    def __init__(self, dataset_dir: Path, tasks: int = 8) -> None:
        self.dataset_dir = dataset_dir
        self.tasks = tasks
        self._by_task: OrderedDict[str, dict[str, Any]] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, task_id: str, trajectory_id: str) -> Any | None:
        """The trajectory, or None where the dataset has no such record. ``task_id`` must be
        one of the dataset's (it names a part file)."""
        from coactive.datasets.dataset import Dataset

        with self._lock:
            found = self._by_task.get(task_id)
            if found is not None:
                self._by_task.move_to_end(task_id)
        if found is None:
            ds = Dataset(self.dataset_dir)
            if not ds.has_part("trajectories", task_id):
                return None
            found = {t.trajectory_id: t for t in ds.read_trajectories([task_id])}
            with self._lock:
                self._by_task[task_id] = found
                while len(self._by_task) > self.tasks:
                    self._by_task.popitem(last=False)
        return found.get(trajectory_id)


__all__ = ["MESH_URL", "ROBOT_URL", "RobotModel", "RobotModels", "TrajectoryCache",
           "scene_description"]
