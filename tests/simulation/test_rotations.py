"""The rotation helpers agree with scipy, and own the (w, x, y, z) <-> (x, y, z, w) order."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from coactive.errors import ConfigError
from coactive.simulation import rotations as R
from coactive.simulation.tasks import Pose


@pytest.fixture
def quats(rng) -> np.ndarray:
    """(200, 4) random quaternions, not normalised."""
    return rng.normal(size=(200, 4)) * rng.uniform(0.5, 2.0, size=(200, 1))


def test_order_conversions_are_inverse_and_match_scipy(quats):
    xyzw = R.wxyz_to_xyzw(quats)
    np.testing.assert_array_equal(xyzw[:, 3], quats[:, 0])
    np.testing.assert_array_equal(R.xyzw_to_wxyz(xyzw), quats)
    unit = quats / np.linalg.norm(quats, axis=1, keepdims=True)
    np.testing.assert_allclose(R.as_rotation(quats).as_quat(), R.wxyz_to_xyzw(unit), atol=1e-15)
    np.testing.assert_allclose(R.rotation_to_quat(R.as_rotation(unit)), unit, atol=1e-15)


def test_quat_to_matrix_is_scipys_rotation(quats):
    ours = R.quat_to_matrix(quats)
    np.testing.assert_allclose(ours, R.as_rotation(quats).as_matrix(), atol=1e-14)
    eye = np.broadcast_to(np.eye(3), ours.shape)
    np.testing.assert_allclose(ours @ np.swapaxes(ours, 1, 2), eye, atol=1e-14)
    assert R.quat_to_matrix(quats[0]).shape == (3, 3)
    assert R.quat_to_matrix(quats.reshape(20, 10, 4)).shape == (20, 10, 3, 3)


def test_matrix_to_quat_inverts_with_w_non_negative(quats):
    m = R.quat_to_matrix(quats)
    q = R.matrix_to_quat(m)
    assert np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(R.quat_to_matrix(q), m, atol=1e-14)
    unit = quats / np.linalg.norm(quats, axis=1, keepdims=True)
    np.testing.assert_allclose(np.abs(np.sum(q * unit, axis=1)), 1.0, atol=1e-14)  # same or -q
    assert R.matrix_to_quat(m.reshape(20, 10, 3, 3)).shape == (20, 10, 4)


def test_z_axes_and_tilt_are_scipys_rotated_z(quats):
    z = Rotation.from_quat(R.wxyz_to_xyzw(quats)).apply([0.0, 0.0, 1.0])
    np.testing.assert_allclose(R.z_axes(quats), z, atol=1e-14)
    np.testing.assert_allclose(R.tilt(quats), np.arccos(np.clip(z[:, 2], -1, 1)), atol=1e-7)
    # upright reads exactly 0, a quarter turn about a horizontal axis pi / 2, upside down pi
    about_x = R.axis_angle_quat([1.0, 0.0, 0.0], np.array([0.0, np.pi / 2, np.pi]))
    np.testing.assert_allclose(R.tilt(about_x), [0.0, np.pi / 2, np.pi], atol=1e-12)
    assert R.tilt(np.array([1.0, 0.0, 0.0, 0.0])) == 0.0
    # turning about world z changes nothing
    assert R.tilt(R.axis_angle_quat([0.0, 0.0, 1.0], 1.2)) == 0.0


def test_axis_angle_quat_is_scipys_rotation_vector(rng):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angles = rng.uniform(-np.pi, np.pi, size=50)
    ours = R.axis_angle_quat(axis, angles)
    theirs = R.rotation_to_quat(Rotation.from_rotvec(angles[:, None] * axis[None]))
    np.testing.assert_allclose(ours, theirs, atol=1e-15)
    np.testing.assert_allclose(R.axis_angle_quat(axis, angles[3]), ours[3])


def test_quat_from_z_turns_z_onto_the_direction(rng):
    for v in [*rng.normal(size=(5, 3)), [0.0, 0.0, -2.0], [0.0, 0.0, 3.0], [1.0, 0.0, 0.0]]:
        q = R.quat_from_z(v)
        np.testing.assert_allclose(R.quat_to_matrix(q)[:, 2], v / np.linalg.norm(v), atol=1e-12)
    np.testing.assert_array_equal(R.quat_from_z(np.zeros(3)), [1.0, 0.0, 0.0, 0.0])
    # the smallest such rotation: its axis is perpendicular to z
    q = R.quat_from_z([1.0, 1.0, 1.0])
    assert abs(q[3]) < 1e-12


def test_poses_and_bad_shapes():
    p = Pose((0.1, 0.2, 0.3), (0.0, 1.0, 0.0, 0.0))
    np.testing.assert_array_equal(R.pose_to_array(p), [0.1, 0.2, 0.3, 0.0, 1.0, 0.0, 0.0])
    with pytest.raises(ConfigError, match="x,y,z,qw,qx,qy,qz"):
        R.pose_to_array([0.0] * 6)
    with pytest.raises(ConfigError, match="4 components"):
        R.quat_to_matrix(np.zeros((3, 3)))
    with pytest.raises(ConfigError, match=r"\(\.\.\., 3, 3\)"):
        R.matrix_to_quat(np.eye(4))
    with pytest.raises(ConfigError, match="axis"):
        R.axis_angle_quat([1.0, 0.0], 0.3)
