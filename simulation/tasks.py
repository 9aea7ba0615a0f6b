"""The checkout task catalogue: what to move, from where to where, among what.

Tasks are data (frozen dataclasses) with stable ids. The world frame is Baxter's ``base``
frame: x forward (away from the robot, across the counter), y to the robot's left, z up.
Positions are metres; quaternions are (w, x, y, z).

Three activity types, as in the paper (section 5.1):
- ``manipulation``: the item itself matters (a cereal box, fruit);
- ``environment``: the item's interactions with the objects around it matter (eggs, glasses);
- ``human``: a person stands at the counter and the item may hurt them (a knife).

Environment variants for the generalisation study are tasks of their own, derived from a
base task: ``<base>~object`` (same environment, different item), ``<base>~env`` (objects
rearranged, start moved, same item) and ``<base>~both``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import Literal

from coactive.errors import ConfigError, UnknownTaskError

ATTRIBUTES: tuple[str, ...] = ("heavy", "fragile", "sharp", "hot", "liquid", "electronic")
"""The object attributes of the paper (section 4.1), in feature order."""

ACTIVITIES: tuple[str, ...] = ("manipulation", "environment", "human")
"""Activity types, in the order of the paper's Table 1 columns."""

VARIANT_KINDS: tuple[str, ...] = ("object", "env", "both")

ShapeKind = Literal["box", "cylinder", "sphere", "capsule"]
Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Shape:
    """A primitive shape, centred on its pose; cylinders and capsules are along local z."""

    kind: ShapeKind
    """``box``, ``cylinder``, ``sphere`` or ``capsule``."""
    size: tuple[float, ...]
    """box: full extents (sx, sy, sz); cylinder: (radius, height); sphere: (radius,);
    capsule: (radius, length of the straight part)."""

    def __post_init__(self) -> None:
        expected = {"box": 3, "cylinder": 2, "sphere": 1, "capsule": 2}
        if self.kind not in expected:
            raise ConfigError(f"shape kind must be one of {sorted(expected)}, got {self.kind!r}")
        if len(self.size) != expected[self.kind]:
            raise ConfigError(
                f"{self.kind} size needs {expected[self.kind]} numbers, got {len(self.size)}"
            )
        if any(s <= 0 for s in self.size):
            raise ConfigError(f"shape sizes must be positive, got {self.size}")

    @property
    def half_height(self) -> float:
        """Half of the shape's extent along its local z axis."""
        if self.kind == "box":
            return self.size[2] / 2
        if self.kind == "cylinder":
            return self.size[1] / 2
        if self.kind == "sphere":
            return self.size[0]
        return self.size[1] / 2 + self.size[0]


@dataclass(frozen=True)
class Pose:
    """A rigid pose in the world frame."""

    position: Vec3
    """(x, y, z) in metres."""
    quaternion: Quat = IDENTITY
    """(w, x, y, z), unit norm."""

    def __post_init__(self) -> None:
        if len(self.position) != 3 or len(self.quaternion) != 4:
            raise ConfigError(
                f"pose needs 3 position and 4 quaternion values, got "
                f"{len(self.position)} and {len(self.quaternion)}"
            )
        n = sum(q * q for q in self.quaternion) ** 0.5
        if abs(n - 1.0) > 1e-6:
            raise ConfigError(f"quaternion must have unit norm, got norm {n:.6f}")

    def as_array(self) -> tuple[float, ...]:
        """(x, y, z, qw, qx, qy, qz): the layout of item poses in trajectories."""
        return (*self.position, *self.quaternion)


@dataclass(frozen=True)
class Item:
    """The grocery item the robot carries; rigidly attached to the gripper while it moves."""

    name: str
    """What a person would call it ("egg carton")."""
    shape: Shape
    """Its geometry, centred on the item's pose; it is held upright along world z."""
    attributes: tuple[str, ...] = ()
    """A subset of :data:`ATTRIBUTES`."""
    color: tuple[float, float, float] = (0.8, 0.6, 0.2)
    """RGB in [0, 1], for rendering."""

    def __post_init__(self) -> None:
        _check_attributes(self.name, self.attributes)


@dataclass(frozen=True)
class SceneObject:
    """Something that stands on the counter around the item's path."""

    name: str
    """A stable name within the task ("laptop")."""
    shape: Shape
    """Its geometry, centred on ``pose``."""
    pose: Pose
    """Its centre's pose in the world frame."""
    attributes: tuple[str, ...] = ()
    """A subset of :data:`ATTRIBUTES`."""
    color: tuple[float, float, float] = (0.5, 0.5, 0.5)
    """RGB in [0, 1], for rendering."""

    def __post_init__(self) -> None:
        _check_attributes(self.name, self.attributes)


@dataclass(frozen=True)
class Person:
    """A person standing at the counter, built from capsules (torso and head)."""

    position: Vec3
    """Point on the floor between the feet, world frame."""
    height: float = 1.75
    """Standing height in metres."""
    radius: float = 0.18
    """Torso radius in metres."""


@dataclass(frozen=True)
class Counter:
    """The checkout counter: a box whose top surface the items travel over."""

    center: Vec3 = (0.75, 0.0, -0.40)
    """Centre of the box, world frame."""
    size: Vec3 = (0.70, 1.60, 0.50)
    """Full extents (sx, sy, sz)."""

    @property
    def top_z(self) -> float:
        return self.center[2] + self.size[2] / 2


@dataclass(frozen=True)
class Task:
    """One checkout task: move ``item`` from ``start`` to ``goal`` among ``objects``."""

    task_id: str
    """Stable id, for example ``"m01-cereal"``; variants append ``~object``, ``~env``, ``~both``."""
    activity: str
    """One of :data:`ACTIVITIES`."""
    description: str
    """One line a labeller can read."""
    item: Item
    """What is carried."""
    start: Pose
    """The item's pose when the motion starts (already grasped)."""
    goal: Pose
    """The item's pose where it is put down."""
    objects: tuple[SceneObject, ...] = ()
    """Everything else on the counter."""
    person: Person | None = None
    """A person at the counter (human-centric tasks)."""
    counter: Counter = field(default_factory=Counter)
    """The counter the task is performed on."""
    arm: str = "left"
    """Which Baxter arm carries the item."""
    variant_of: str | None = None
    """The base task id for a generalisation variant, else None."""
    variant_kind: str | None = None
    """``object``, ``env`` or ``both`` for a variant, else None."""

    def __post_init__(self) -> None:
        if self.activity not in ACTIVITIES:
            raise ConfigError(f"activity must be one of {ACTIVITIES}, got {self.activity!r}")
        if self.arm not in ("left", "right"):
            raise ConfigError(f"arm must be 'left' or 'right', got {self.arm!r}")
        if (self.variant_of is None) != (self.variant_kind is None):
            raise ConfigError("variant_of and variant_kind must be given together")
        if self.variant_kind is not None and self.variant_kind not in VARIANT_KINDS:
            raise ConfigError(f"variant_kind must be one of {VARIANT_KINDS}")
        names = [o.name for o in self.objects]
        if len(set(names)) != len(names):
            raise ConfigError(f"object names must be unique within task {self.task_id}: {names}")

    @property
    def is_variant(self) -> bool:
        return self.variant_of is not None


def _check_attributes(name: str, attributes: Iterable[str]) -> None:
    unknown = sorted(set(attributes) - set(ATTRIBUTES))
    if unknown:
        raise ConfigError(f"{name}: unknown attributes {unknown}; known: {list(ATTRIBUTES)}")


def attribute_vector(attributes: Iterable[str]) -> tuple[int, ...]:
    """The binary vector l over :data:`ATTRIBUTES` (paper section 4.1)."""
    s = set(attributes)
    return tuple(int(a in s) for a in ATTRIBUTES)


__all__ = [
    "ACTIVITIES",
    "ATTRIBUTES",
    "VARIANT_KINDS",
    "Counter",
    "Item",
    "Person",
    "Pose",
    "SceneObject",
    "Shape",
    "Task",
    "attribute_vector",
    "replace",
    "UnknownTaskError",
]
