"""Rotations and quaternions for the whole project, and the one owner of their component order.

coactive stores a quaternion as (w, x, y, z), scalar first: in a
:class:`~coactive.simulation.tasks.Pose`, in the item poses of every trajectory (x, y, z, qw, qx,
qy, qz), in the datasets' tables, and so does SAPIEN.
scipy's :class:`~scipy.spatial.transform.Rotation` and Rerun use (x, y, z, w). Every change of
order goes through :func:`wxyz_to_xyzw` / :func:`xyzw_to_wxyz` or :func:`as_rotation` /
:func:`rotation_to_quat` here; no other module indexes quaternion components to reorder them.

scipy does the work where its result is kept as it comes: matrices to quaternions (the item
poses of every trajectory, :func:`matrix_to_quat`), the shortest rotation onto a direction
(:func:`quat_from_z`), and, in the renderer, spherical interpolation of :func:`as_rotation`.

Four conversions are written out, because the recorded datasets depend on their last bits and
scipy arranges the same algebra with different rounding (``Rotation.as_matrix`` differs from
:func:`quat_to_matrix` in the last bit of a third of the entries):

- :func:`quat_to_matrix` turns every IK target into a gripper pose; with scipy's ``as_matrix``
  there, the trajectories of the checkout dataset changed (by up to 6e-14 rad on e04-vase, and a
  changed IK iteration can move a waypoint far more);
- :func:`axis_angle_quat` makes the planner's tilted key poses (scipy's ``from_rotvec``: the
  same e04-vase trajectories changed by 8e-14 rad);
- :func:`z_axes` and :func:`tilt` feed ``arccos`` near 1, which turns a last-bit difference
  into 1e-8 rad: with scipy, the object-trajectory features changed by up to 7e-7.

``tests/simulation/test_rotations.py`` checks each of them against scipy.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from coactive.errors import ConfigError
from coactive.simulation.tasks import Pose

if TYPE_CHECKING:  # pragma: no cover
    from scipy.spatial.transform import Rotation


def _quats(q: np.ndarray | Sequence[float], what: str = "quaternions") -> np.ndarray:
    arr = np.asarray(q, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != 4:
        raise ConfigError(f"{what} must have 4 components in the last axis, got shape {arr.shape}")
    return arr


# ---------------------------------------------------------------------------- order
def wxyz_to_xyzw(q: np.ndarray | Sequence[float]) -> np.ndarray:
    """(..., 4) coactive's (w, x, y, z) as scipy's and Rerun's (x, y, z, w)."""
    return _quats(q)[..., [1, 2, 3, 0]]


def xyzw_to_wxyz(q: np.ndarray | Sequence[float]) -> np.ndarray:
    """(..., 4) scipy's and Rerun's (x, y, z, w) as coactive's (w, x, y, z)."""
    return _quats(q)[..., [3, 0, 1, 2]]


def as_rotation(q: np.ndarray | Sequence[float]) -> Rotation:
    """A scipy :class:`~scipy.spatial.transform.Rotation` of (..., 4) (w, x, y, z) quaternions."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(_quats(q), scalar_first=True)


def rotation_to_quat(rot: Rotation) -> np.ndarray:
    """A scipy rotation as (..., 4) (w, x, y, z) quaternions (scipy's sign, not canonical)."""
    return np.asarray(rot.as_quat(scalar_first=True), dtype=np.float64)


# ---------------------------------------------------------------------------- conversions
def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices as (..., 4) (w, x, y, z) quaternions with w >= 0
    (scipy's robust conversion)."""
    from scipy.spatial.transform import Rotation

    r = np.asarray(r, dtype=np.float64)
    if r.ndim < 2 or r.shape[-2:] != (3, 3):
        raise ConfigError(f"rotation matrices must be (..., 3, 3), got shape {r.shape}")
    wxyz = Rotation.from_matrix(r.reshape(-1, 3, 3)).as_quat(scalar_first=True)
    wxyz *= np.where(wxyz[:, :1] < 0, -1.0, 1.0)
    return wxyz.reshape(*r.shape[:-2], 4)


def quat_to_matrix(q: np.ndarray | Sequence[float]) -> np.ndarray:
    """(..., 4) (w, x, y, z) quaternions, normalised here, as (..., 3, 3) rotation matrices.

    Written out rather than scipy's ``as_matrix``: see the module docstring."""
    q = _quats(q)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def z_axes(q: np.ndarray | Sequence[float]) -> np.ndarray:
    """(..., 4) (w, x, y, z) -> (..., 3): the rotated frame's z axis in the world (unit); the
    third column of :func:`quat_to_matrix`. Written out: see the module docstring."""
    q = _quats(q)
    q = q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), 1e-12)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=-1)


def tilt(q: np.ndarray | Sequence[float]) -> np.ndarray:
    """(...,) radians between the rotated frame's z axis and world z, from (..., 4) (w, x, y, z)
    quaternions: how far an item is off upright. Written out: see the module docstring."""
    q = _quats(q)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y = q[..., 1], q[..., 2]
    # the z component of R(q) e_z
    return np.arccos(np.clip(1 - 2 * (x * x + y * y), -1.0, 1.0))


def axis_angle_quat(axis: np.ndarray | Sequence[float], angle: np.ndarray | float) -> np.ndarray:
    """(w, x, y, z) quaternions of rotations by ``angle`` radians ((N,) or a scalar) about the
    unit ``axis`` (3,): (N, 4), or (4,) for a scalar angle. Written out: see the module
    docstring."""
    axis = np.asarray(axis, dtype=np.float64)
    if axis.shape != (3,):
        raise ConfigError(f"axis must be (3,), got shape {axis.shape}")
    half = np.asarray(angle, dtype=np.float64) / 2
    single = half.ndim == 0
    half = half.reshape(-1)
    out = np.concatenate([np.cos(half)[:, None], np.sin(half)[:, None] * axis[None, :]], axis=1)
    return out[0] if single else out


def quat_from_z(direction: np.ndarray | Sequence[float]) -> np.ndarray:
    """(4,) (w, x, y, z): the smallest rotation taking world +z onto ``direction`` (3,)
    (scipy's ``align_vectors``); the identity for a zero vector."""
    from scipy.spatial.transform import Rotation

    v = np.asarray(direction, dtype=np.float64)
    if v.shape != (3,):
        raise ConfigError(f"direction must be (3,), got shape {v.shape}")
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    rot, _ = Rotation.align_vectors(v[None] / n, np.array([[0.0, 0.0, 1.0]]))
    return rotation_to_quat(rot)


# ---------------------------------------------------------------------------- poses
def pose_to_array(pose: Pose | Sequence[float] | np.ndarray) -> np.ndarray:
    """A :class:`Pose` or a (7,) x, y, z, qw, qx, qy, qz array as a float (7,) array."""
    arr = np.asarray(pose.as_array() if isinstance(pose, Pose) else pose, dtype=np.float64)
    if arr.shape != (7,):
        raise ConfigError(f"a pose must be (7,) x,y,z,qw,qx,qy,qz, got shape {arr.shape}")
    return arr


__all__ = [
    "as_rotation",
    "axis_angle_quat",
    "matrix_to_quat",
    "pose_to_array",
    "quat_from_z",
    "quat_to_matrix",
    "rotation_to_quat",
    "tilt",
    "wxyz_to_xyzw",
    "xyzw_to_wxyz",
    "z_axes",
]
