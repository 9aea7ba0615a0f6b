"""The checkout scene's geometry: collision checking for the planner and named distance queries
for the features.

One coal shape per thing in the world: the counter, each surrounding object, the person
(capsules: legs, torso, head), the carried item (attached rigidly to the gripper), and the arm's
collision links from the URDF (pinocchio's collision GeometryModel, reduced to one arm).
:func:`world_primitives` lists the world's primitives with their poses so that the renderer
builds exactly the same scene.

Collision pairs checked by :meth:`CheckoutScene.in_collision`:
- every moving arm link against the counter, objects and person;
- the item against the counter, objects, person, Baxter's torso/pedestal/head/other arm, and
  the arm's links above the wrist (never the hand or fingers that hold it);
- the arm's lower elbow, forearm, wrist and hand against Baxter's own torso, pedestal, head
  and other arm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coactive.errors import ConfigError
from coactive.simulation.robot import BaxterArm
from coactive.simulation.rotations import quat_to_matrix
from coactive.simulation.tasks import ATTRIBUTES, Person, Pose, Shape, Task, attribute_vector

HORIZON = 1.0
"""Metres: the value :meth:`CheckoutScene.horizontal_clearance` reports when nothing shares
the item's height band (nothing to bump into sideways)."""


@dataclass(frozen=True)
class Primitive:
    """A named primitive shape at a world pose."""

    name: str
    """``counter``, an object's name, or ``person/<part>``."""
    shape: Shape
    """Its geometry, centred on ``pose``."""
    pose: Pose
    """World pose of its centre."""
    role: str
    """``counter``, ``object`` or ``person``."""


def person_parts(person: Person) -> list[Primitive]:
    """The person as capsules: legs (floor to hip), torso (hip to shoulders), head."""
    x, y, z0 = person.position
    h, r = person.height, person.radius
    hip, shoulder = z0 + 0.50 * h, z0 + 0.82 * h
    head_r = 0.11 * h / 1.75
    parts = [
        (
            "legs",
            Shape("capsule", (0.75 * r, max(hip - z0 - 1.5 * r, 0.05))),
            (x, y, (z0 + hip) / 2),
        ),
        (
            "torso",
            Shape("capsule", (r, max(shoulder - hip - r, 0.05))),
            (x, y, (hip + shoulder) / 2),
        ),
        ("head", Shape("capsule", (head_r, 0.04)), (x, y, z0 + h - head_r - 0.02)),
    ]
    return [Primitive(f"person/{n}", s, Pose(p), "person") for n, s, p in parts]


def world_primitives(task: Task) -> list[Primitive]:
    """Counter, objects (in task order), then the person's parts."""
    c = task.counter
    out = [Primitive("counter", Shape("box", tuple(c.size)), Pose(tuple(c.center)), "counter")]
    out += [Primitive(o.name, o.shape, o.pose, "object") for o in task.objects]
    if task.person is not None:
        out += person_parts(task.person)
    return out


def coal_shape(shape: Shape):
    """The coal collision geometry for a primitive :class:`Shape`."""
    import coal

    s = shape.size
    if shape.kind == "box":
        return coal.Box(*s)
    if shape.kind == "cylinder":
        return coal.Cylinder(s[0], s[1])
    if shape.kind == "sphere":
        return coal.Sphere(s[0])
    if shape.kind == "capsule":
        return coal.Capsule(s[0], s[1])
    raise ConfigError(f"unknown shape kind {shape.kind!r}")


def _se3(pose: Pose):
    import pinocchio as pin

    return pin.SE3(
        quat_to_matrix(np.asarray(pose.quaternion)), np.asarray(pose.position, dtype=float)
    )


def _footprint_radius(shape: Shape) -> float:
    """Radius of the circle around the shape's horizontal footprint when upright."""
    if shape.kind == "box":
        return float(np.hypot(shape.size[0], shape.size[1]) / 2)
    return float(shape.size[0])


def _half_extent_z(shape: Shape, rot: np.ndarray) -> np.ndarray:
    """(N,) half of the vertical extent of ``shape`` under rotations ``rot`` (N,3,3)."""
    s = shape.size
    if shape.kind == "box":
        return np.abs(rot[:, 2, :]) @ (np.asarray(s) / 2)
    if shape.kind == "sphere":
        return np.full(rot.shape[0], s[0])
    cz = np.abs(rot[:, 2, 2])
    sz = np.sqrt(np.clip(1 - cz**2, 0, 1))
    if shape.kind == "cylinder":
        return cz * s[1] / 2 + sz * s[0]
    return cz * s[1] / 2 + s[0]  # capsule


class CheckoutScene:
    """Collision checking and distance queries for one task and one arm."""

    def __init__(self, task: Task, arm: BaxterArm | None = None) -> None:
        import coal
        import pinocchio as pin

        self.task = task
        self.arm = arm if arm is not None else BaxterArm(task.arm)
        if self.arm.side != task.arm:
            raise ConfigError(
                f"task {task.task_id} uses the {task.arm} arm, got a {self.arm.side} arm"
            )
        self.primitives = world_primitives(task)
        self._objects = [p for p in self.primitives if p.role == "object"]
        self._person = [p for p in self.primitives if p.role == "person"]
        self._item_shape = coal_shape(task.item.shape)
        self._prim_geoms = [coal_shape(p.shape) for p in self.primitives]
        self._prim_tf = [
            coal.Transform3s(_se3(p.pose).rotation, _se3(p.pose).translation)
            for p in self.primitives
        ]
        self._dist_fns = [coal.ComputeDistance(self._item_shape, g) for g in self._prim_geoms]
        self._dist_cache: tuple[int, np.ndarray, np.ndarray] | None = None

        gm = self.arm.collision_model.copy()
        robot_ids = list(range(gm.ngeoms))
        moving = [i for i in robot_ids if gm.geometryObjects[i].parentJoint > 0]
        static_robot = [i for i in robot_ids if gm.geometryObjects[i].parentJoint == 0]
        world_ids = []
        for prim, geom in zip(self.primitives, self._prim_geoms, strict=True):
            world_ids.append(
                gm.addGeometryObject(
                    pin.GeometryObject(f"world/{prim.name}", 0, _se3(prim.pose), geom)
                )
            )
        r_gi, t_gi = self.arm.grasp(task)
        gframe = self.arm.model.frames[self.arm.gripper_frame_id]
        item_in_joint = gframe.placement * pin.SE3(r_gi, t_gi)
        item_id = gm.addGeometryObject(
            pin.GeometryObject("item", self.arm.gripper_joint_id, item_in_joint, self._item_shape)
        )
        pairs: list[tuple[int, int]] = []
        pairs += [(a, w) for a in moving for w in world_ids]
        pairs += [(item_id, w) for w in world_ids + static_robot]
        wrist_joint = self.arm.gripper_joint_id  # w2: wrist, hand, gripper base, fingers
        pairs += [(item_id, a) for a in moving if gm.geometryObjects[a].parentJoint < wrist_joint]
        # elbow onwards (e1, w0, w1, w2 children) against the robot's own body
        pairs += [
            (a, s) for a in moving if gm.geometryObjects[a].parentJoint >= 4 for s in static_robot
        ]
        for a, b in pairs:
            gm.addCollisionPair(pin.CollisionPair(min(a, b), max(a, b)))
        self.geometry_model = gm
        self.geometry_data = pin.GeometryData(gm)
        self._pin_data = self.arm.model.createData()
        # A broad phase (coal's SSaP) culls far-apart pairs before the narrow phase: 5-7x
        # faster than testing all ~270 pairs one by one and the same answers (measured here:
        # 23 us against 170 us a check; tests/simulation/test_scene.py compares the two).
        self._broadphase_data = pin.GeometryData(gm)
        self._broadphase = pin.BroadPhaseManager_SSaPCollisionManager(
            self.arm.model, gm, self._broadphase_data
        )
        self.item_geom_id = item_id
        self.n_checks = 0
        """How many configurations :meth:`in_collision` has checked (diagnostics)."""

    # ------------------------------------------------------------------ collisions
    def in_collision(self, q: np.ndarray) -> bool:
        """Whether the arm or the item touches anything at configuration ``q`` (7,)."""
        import pinocchio as pin

        self.n_checks += 1
        return bool(
            pin.computeCollisions(self.arm.model, self._pin_data, self._broadphase, q, True)
        )

    def in_collision_pairwise(self, q: np.ndarray) -> bool:
        """:meth:`in_collision` without the broad phase: every pair through the narrow phase."""
        import pinocchio as pin

        return bool(
            pin.computeCollisions(
                self.arm.model,
                self._pin_data,
                self.geometry_model,
                self.geometry_data,
                np.asarray(q, dtype=np.float64),
                True,
            )
        )

    def colliding_pairs(self, q: np.ndarray) -> list[tuple[str, str]]:
        """Names of every pair in contact at ``q`` (for error messages and debugging)."""
        import pinocchio as pin

        pin.computeCollisions(
            self.arm.model,
            self._pin_data,
            self.geometry_model,
            self.geometry_data,
            np.asarray(q, dtype=np.float64),
            False,
        )
        out = []
        for k, cp in enumerate(self.geometry_model.collisionPairs):
            if self.geometry_data.collisionResults[k].isCollision():
                g = self.geometry_model.geometryObjects
                out.append((g[cp.first].name, g[cp.second].name))
        return out

    # ------------------------------------------------------------------ distance queries
    def _item_tf(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = np.asarray(poses, dtype=np.float64)
        if p.ndim == 1:
            p = p[None]
        if p.ndim != 2 or p.shape[1] != 7:
            raise ConfigError(f"item poses must be (N, 7), got {np.shape(poses)}")
        return p[:, :3], quat_to_matrix(p[:, 3:])

    def _distances(self, poses: np.ndarray, prim_idx: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """(N,K) signed distances and (N,K,3) vectors (nearest on other minus nearest on item)
        to the primitives ``prim_idx``. One coal pass covers every primitive and is reused
        while the same poses are queried (the features ask several questions of one path)."""
        dist, vec = self._all_distances(poses)
        return dist[:, prim_idx], vec[:, prim_idx]

    def _all_distances(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        import coal

        pos, rot = self._item_tf(poses)
        key = hash(pos.tobytes() + rot.tobytes())
        if self._dist_cache is not None and self._dist_cache[0] == key:
            return self._dist_cache[1], self._dist_cache[2]
        n, k = pos.shape[0], len(self.primitives)
        dist = np.empty((n, k))
        vec = np.empty((n, k, 3))
        req = coal.DistanceRequest()
        req.enable_signed_distance = True
        res = coal.DistanceResult()
        for i in range(n):
            tf = coal.Transform3s(rot[i], pos[i])
            for j, fn in enumerate(self._dist_fns):
                res.clear()
                dist[i, j] = fn(tf, self._prim_tf[j], req, res)
                # point 1 is on the item, point 2 on the other shape (coal's convention)
                vec[i, j] = res.getNearestPoint2() - res.getNearestPoint1()
        self._dist_cache = (key, dist, vec)
        return dist, vec

    def _object_idx(self) -> list[int]:
        return [i for i, p in enumerate(self.primitives) if p.role == "object"]

    def item_object_vectors(self, poses: np.ndarray) -> np.ndarray:
        """(N, K, 3) for each object k: nearest point on the object minus nearest point on the
        item (the minimum-distance vector; when touching, the penetration direction)."""
        return self._distances(poses, self._object_idx())[1]

    def item_object_distances(self, poses: np.ndarray) -> np.ndarray:
        """(N, K) minimum distance from the item to each object (negative when penetrating)."""
        return self._distances(poses, self._object_idx())[0]

    def item_bottom(self, poses: np.ndarray) -> np.ndarray:
        """(N,) world height of the item's lowest point."""
        pos, rot = self._item_tf(poses)
        return pos[:, 2] - _half_extent_z(self.task.item.shape, rot)

    def item_top(self, poses: np.ndarray) -> np.ndarray:
        """(N,) world height of the item's highest point."""
        pos, rot = self._item_tf(poses)
        return pos[:, 2] + _half_extent_z(self.task.item.shape, rot)

    def _object_footprint_under(self, pos: np.ndarray) -> np.ndarray:
        """(N, K) whether the item's centre x,y lies within object k's footprint grown by the
        item's footprint radius."""
        r_item = _footprint_radius(self.task.item.shape)
        out = np.zeros((pos.shape[0], len(self._objects)), dtype=bool)
        for k, o in enumerate(self._objects):
            rot = quat_to_matrix(np.asarray(o.pose.quaternion))
            local = (pos - np.asarray(o.pose.position)) @ rot  # world -> object frame
            if o.shape.kind == "box":
                hx, hy = o.shape.size[0] / 2, o.shape.size[1] / 2
                out[:, k] = (np.abs(local[:, 0]) <= hx + r_item) & (
                    np.abs(local[:, 1]) <= hy + r_item
                )
            else:
                out[:, k] = np.hypot(local[:, 0], local[:, 1]) <= o.shape.size[0] + r_item
        return out

    def _object_tops(self) -> np.ndarray:
        return np.array([o.pose.position[2] + o.shape.half_height for o in self._objects])

    def objects_below(self, poses: np.ndarray) -> np.ndarray:
        """(N, K) bool: object k is under the item (footprints overlap and its top is below the
        item's bottom)."""
        pos, _ = self._item_tf(poses)
        bottom = self.item_bottom(poses)
        return self._object_footprint_under(pos) & (self._object_tops()[None, :] <= bottom[:, None])

    def vertical_clearance(self, poses: np.ndarray) -> np.ndarray:
        """(N,) height of the item's bottom above the nearest surface directly below it: the
        counter top (taken as an infinite plane) or the top of an object under it."""
        pos, _ = self._item_tf(poses)
        bottom = self.item_bottom(poses)
        surface = np.full(pos.shape[0], self.task.counter.top_z)
        if self._objects:
            tops = self._object_tops()[None, :]
            under = self._object_footprint_under(pos) & (tops <= bottom[:, None] + 1e-9)
            surface = np.maximum(surface, np.where(under, tops, -np.inf).max(axis=1))
        return bottom - surface

    def horizontal_clearance(self, poses: np.ndarray) -> np.ndarray:
        """(N,) minimum distance from the item to objects and person parts whose vertical range
        overlaps the item's (what it could bump into sideways); :data:`HORIZON` when none."""
        idx = [i for i, p in enumerate(self.primitives) if p.role != "counter"]
        out = np.full(np.asarray(poses).reshape(-1, 7).shape[0], HORIZON)
        if not idx:
            return out
        dist, _ = self._distances(poses, idx)
        bottom, top = self.item_bottom(poses), self.item_top(poses)
        for j, pi in enumerate(idx):
            p = self.primitives[pi]
            lo = p.pose.position[2] - p.shape.half_height
            hi = p.pose.position[2] + p.shape.half_height
            overlap = (bottom <= hi) & (top >= lo)
            out = np.where(overlap, np.minimum(out, dist[:, j]), out)
        return out

    def counter_distance(self, poses: np.ndarray) -> np.ndarray:
        """(N,) minimum distance from the item to the counter."""
        return self._distances(poses, [0])[0][:, 0]

    def goal_distance(self, poses: np.ndarray) -> np.ndarray:
        """(N,) distance from the item's centre to the task's goal position."""
        pos, _ = self._item_tf(poses)
        return np.linalg.norm(pos - np.asarray(self.task.goal.position), axis=1)

    def person_distance(self, poses: np.ndarray) -> np.ndarray:
        """(N,) minimum distance from the item to the person (inf when there is none)."""
        idx = [i for i, p in enumerate(self.primitives) if p.role == "person"]
        n = np.asarray(poses).reshape(-1, 7).shape[0]
        if not idx:
            return np.full(n, np.inf)
        return self._distances(poses, idx)[0].min(axis=1)

    def object_attributes(self) -> np.ndarray:
        """(K, 6) binary attribute matrix of the objects, columns in :data:`ATTRIBUTES` order."""
        if not self._objects:
            return np.zeros((0, len(ATTRIBUTES)), dtype=np.int8)
        return np.array([attribute_vector(o.attributes) for o in self.task.objects], dtype=np.int8)

    @property
    def object_names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.task.objects)


__all__ = [
    "HORIZON",
    "CheckoutScene",
    "Primitive",
    "coal_shape",
    "person_parts",
    "world_primitives",
]
