"""Tests for simulation.features: each feature group on hand-made signals whose answer is known,
the layout, and (marked ``sim``) featurize on real scenes and sampled trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from coactive.errors import ConfigError
from coactive.simulation import features as F
from coactive.simulation.feature_layout import (
    FEATURE_GROUPS,
    OBJ_ENV_DIM,
    OBJ_TRAJ_DIM,
    PHI_DIM,
    PHI_E_DIM,
    PHI_O_DIM,
    ROBOT_ARM_DIM,
)
from coactive.simulation.tasks import ATTRIBUTES, attribute_vector
from coactive.simulation.trajectory import Trajectory

T = F.N_SAMPLES
PER = T // 3
S = np.linspace(0.0, 1.0, T)


def _oo_index(obj_attr: str, item_attr: str, f: str) -> int:
    p, q = ATTRIBUTES.index(obj_attr), ATTRIBUTES.index(item_attr)
    return (p * len(ATTRIBUTES) + q) * 4 + ("dx", "dy", "dz", "below").index(f)


def _quat_about_x(angle: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(angle / 2), np.sin(angle / 2), 0 * angle, 0 * angle], axis=-1)


def _poses(xyz: np.ndarray, quat: np.ndarray | None = None) -> np.ndarray:
    if quat is None:
        quat = np.tile([1.0, 0.0, 0.0, 0.0], (*xyz.shape[:-1], 1))
    return np.concatenate([xyz, quat], axis=-1)


def _line(b: int = 1) -> np.ndarray:
    """(b, T, 3) straight motion from (0.6, 0.45, 0) to (0.6, -0.1, 0)."""
    xyz = np.stack([np.full(T, 0.6), 0.45 - 0.55 * S, np.zeros(T)], axis=-1)
    return np.repeat(xyz[None], b, axis=0)


# ---------------------------------------------------------------------------- layout
def test_dimensions_of_every_group(rng):
    b, k = 5, 3
    vec = rng.normal(size=(b, T, k, 3)) * 0.1
    oo = F.object_object_features(
        vec,
        np.linalg.norm(vec, axis=-1),
        rng.random((b, T, k)) < 0.2,
        rng.integers(0, 2, (k, 6)),
        rng.integers(0, 2, 6),
    )
    env = F.object_environment_features(*(rng.random((b, T)) for _ in range(4)))
    obj = F.object_trajectory_features(
        _poses(rng.normal(size=(b, T, 3)), rng.normal(size=(b, T, 4)))
    )
    arm = F.robot_arm_features(*(rng.normal(size=(b, T, 3)) for _ in range(4)))
    assert oo.shape == (b, PHI_O_DIM) == (b, 144)
    assert env.shape == (b, OBJ_ENV_DIM) == (b, 20)
    assert obj.shape == (b, OBJ_TRAJ_DIM) == (b, 28)
    assert arm.shape == (b, ROBOT_ARM_DIM) == (b, 27)
    assert env.shape[1] + obj.shape[1] + arm.shape[1] == PHI_E_DIM == 75
    assert PHI_DIM == 219
    names = F.feature_names()
    assert len(names) == PHI_DIM and len(set(names)) == PHI_DIM
    # the names fall in the groups that the layout declares
    prefixes = {
        "object-object": "oo/",
        "object-environment": "env/",
        "object-trajectory": "obj/",
        "robot-arm": "arm/",
    }
    for g, sl in FEATURE_GROUPS.items():
        assert all(n.startswith(prefixes[g]) for n in names[sl]), g


def test_grid_must_split_in_three_parts():
    with pytest.raises(ConfigError, match="multiple of 3"):
        F.object_environment_features(*(np.zeros((1, 47)) for _ in range(4)))


def test_featureset_checks_shape_and_finiteness():
    with pytest.raises(ConfigError, match=r"\(2, 219\)"):
        F.FeatureSet("t", ("a", "b"), np.zeros((2, 75)))
    bad = np.zeros((1, PHI_DIM))
    bad[0, 3] = np.nan
    with pytest.raises(ConfigError, match="NaN"):
        F.FeatureSet("t", ("a",), bad)
    fs = F.FeatureSet("t", ("a",), np.arange(PHI_DIM, dtype=float)[None])
    assert fs.phi_O.shape == (1, 144) and fs.phi_E.shape == (1, 75)
    assert fs.names[FEATURE_GROUPS["robot-arm"].start] == "arm/p0/max_r"
    assert fs.group("robot-arm")[0, 0] == FEATURE_GROUPS["robot-arm"].start


# ---------------------------------------------------------------------------- orientation
def test_upright_item_has_cosine_one_and_tilted_item_cosine_zero():
    # tilt ramps to 90 degrees in the middle part and back: the final pose is upright
    angle = np.where((S > 0.4) & (S < 0.6), np.pi / 2, 0.0)
    tilted = _poses(_line()[0], _quat_about_x(angle))
    upright = _poses(_line()[0])
    out = F.object_trajectory_features(np.stack([upright, tilted]))
    cos_cols = [0, 9, 18]
    np.testing.assert_allclose(out[0, cos_cols], 1.0, atol=1e-12)
    assert out[0, 27] == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(out[1, [0, 18]], 1.0, atol=1e-12)
    assert out[1, 9] == pytest.approx(0.0, abs=1e-12)
    assert out[1, 27] == pytest.approx(np.pi / 2)


def test_orientation_is_measured_against_the_final_pose():
    # held at a constant 30 degree tilt, ending tilted: no deviation from the final pose
    q = _quat_about_x(np.full(T, np.pi / 6))
    out = F.object_trajectory_features(_poses(_line(), q[None]))
    np.testing.assert_allclose(out[0, [0, 9, 18]], 1.0, atol=1e-12)
    # tilted 45 degrees at the start only, upright at the end
    q2 = _quat_about_x(np.where(S < 0.1, np.pi / 4, 0.0))
    out2 = F.object_trajectory_features(_poses(_line(), q2[None]))
    assert out2[0, 0] == pytest.approx(np.cos(np.pi / 4))


# ---------------------------------------------------------------------------- spectra
def test_ups_and_downs_have_more_high_band_power_than_a_smooth_path():
    smooth = _line()[0].copy()
    smooth[:, 2] = 0.15 * np.sin(np.pi * S)  # one gentle arc over the whole motion
    bumpy = smooth.copy()
    bumpy[:, 2] += 0.03 * np.sin(2 * np.pi * 6 * S * 3)  # six bumps per part
    out = F.object_trajectory_features(np.stack([_poses(smooth), _poses(bumpy)]))
    z_hi = [9 * i + 6 for i in range(3)]
    z_lo = [9 * i + 5 for i in range(3)]
    assert np.all(out[1, z_hi] > out[0, z_hi] + 3.0), (out[0, z_hi], out[1, z_hi])
    # the smooth arc has its power in the low band
    assert np.all(out[0, z_lo] > out[0, z_hi])
    # a straight line at constant speed has (numerically) no power at all: x and y columns
    straight = F.object_trajectory_features(_poses(_line()))
    assert np.all(straight[0, [1, 2, 3, 4]] < 1e-6)


def test_grazing_an_edge_shows_in_the_high_band_of_the_vertical_spectrogram():
    # vertical clearance: a steep drop (grazing the counter's edge) vs a smooth descent
    steep = np.where(S < 0.5, 0.30, 0.02)
    smooth = 0.02 + 0.28 * (1 - S) ** 2
    zeros = np.zeros(T)
    out = F.object_environment_features(
        np.stack([smooth, steep]),
        np.stack([zeros, zeros]) + 0.2,
        np.stack([zeros, zeros]) + 0.1,
        np.stack([zeros, zeros]) + 0.3,
    )
    high_middle = 14 + 3 + 1  # (high band, part 1): the part holding the step
    assert out[1, high_middle] > out[0, high_middle] + 2.0
    # per-part minima and means are the plain statistics of the signals
    np.testing.assert_allclose(out[1, [0, 4, 8]], [0.30, steep[PER : 2 * PER].min(), 0.02])
    np.testing.assert_allclose(out[0, [1, 2, 3]], [0.2, 0.1, 0.3])
    assert out[1, 12] == pytest.approx(0.2) and out[1, 13] == pytest.approx(steep.mean())


def test_batched_signal_features_equal_one_at_a_time(rng):
    poses = _poses(rng.normal(size=(6, T, 3)) * 0.1, rng.normal(size=(6, T, 4)))
    batched = F.object_trajectory_features(poses)
    single = np.concatenate([F.object_trajectory_features(poses[i : i + 1]) for i in range(6)])
    np.testing.assert_allclose(batched, single, rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------------------- object-object
def test_heavy_item_over_fragile_object_sets_the_below_feature():
    b, k = 2, 2
    # object 0 fragile, object 1 electronic; item heavy
    obj_attr = np.array([attribute_vector(["fragile"]), attribute_vector(["electronic"])])
    item_attr = np.array(attribute_vector(["heavy"]))
    vec = np.zeros((b, T, k, 3))
    vec[..., 2] = -0.4  # objects far below
    below = np.zeros((b, T, k), dtype=bool)
    below[0, PER : 2 * PER, 0] = True  # trajectory 0 passes over the fragile object in part 1
    out = F.object_object_features(vec, np.linalg.norm(vec, axis=-1), below, obj_attr, item_attr)
    i_below = _oo_index("fragile", "heavy", "below")
    assert out[0, i_below] == pytest.approx(1 / 3)
    assert out[0, _oo_index("fragile", "heavy", "dz")] == pytest.approx(-0.4 / 3)
    assert out[1, i_below] == 0.0
    # nothing for attribute pairs the item or the objects do not have
    mask = np.ones(PHI_O_DIM, dtype=bool)
    mask[[_oo_index("fragile", "heavy", f) for f in ("dx", "dy", "dz", "below")]] = False
    assert np.all(out[:, mask] == 0.0)


def test_near_objects_make_edges_and_far_ones_do_not():
    vec = np.zeros((1, T, 1, 3))
    vec[0, :, 0, 0] = np.where(S < 0.5, 0.05, 0.5)  # near for the first half, then far
    out = F.object_object_features(
        vec,
        np.linalg.norm(vec, axis=-1),
        np.zeros((1, T, 1), bool),
        np.array([attribute_vector(["sharp"])]),
        np.array(attribute_vector(["liquid"])),
    )
    near = (S < 0.5).sum()
    assert out[0, _oo_index("sharp", "liquid", "dx")] == pytest.approx(0.05 * near / T)
    assert out[0, _oo_index("sharp", "liquid", "below")] == 0.0


def test_no_objects_give_zero_phi_o():
    out = F.object_object_features(
        np.zeros((3, T, 0, 3)),
        np.zeros((3, T, 0)),
        np.zeros((3, T, 0), bool),
        np.zeros((0, 6)),
        np.ones(6),
    )
    assert out.shape == (3, 144) and np.all(out == 0)


# ---------------------------------------------------------------------------- robot arm
def _arm_signals(b: int = 1):
    sh = np.zeros((b, T, 3))
    wr = np.stack([0.5 + 0.1 * S, 0.3 - 0.6 * S, -0.2 + 0.05 * np.sin(np.pi * S)], -1)[None].repeat(
        b, 0
    )
    el = np.stack([0.3 + 0 * S, 0.25 - 0.2 * S, 0.05 + 0 * S], -1)[None].repeat(b, 0)
    ee = wr + np.array([0.05, 0.0, -0.15])
    return sh, el, wr, ee


def test_arm_features_change_when_the_elbow_is_raised():
    sh, el, wr, ee = _arm_signals()
    base = F.robot_arm_features(sh, el, wr, ee)
    raised = el.copy()
    raised[..., 2] += 0.12
    up = F.robot_arm_features(sh, raised, wr, ee)
    for i in range(3):
        # max z over wrist and elbow (the elbow is the higher one here) and the elbow's z where
        # the end effector is highest both rise by exactly the lift
        assert up[0, 9 * i + 2] - base[0, 9 * i + 2] == pytest.approx(0.12)
        assert up[0, 9 * i + 8] - base[0, 9 * i + 8] == pytest.approx(0.12)
        # the minimum z is the wrist's: unchanged
        assert up[0, 9 * i + 5] == pytest.approx(base[0, 9 * i + 5])
    # features are relative to the shoulder: moving everything together changes nothing
    shift = np.array([0.3, -0.2, 0.5])
    moved = F.robot_arm_features(sh + shift, el + shift, wr + shift, ee + shift)
    np.testing.assert_allclose(moved, base, atol=1e-12)


def test_cylindrical_coordinates_mirror_the_right_arm():
    p = np.array([[0.0, 1.0, 0.5]])
    left = F.cylindrical(p, np.zeros(3), side="left")
    right = F.cylindrical(p * np.array([1.0, -1.0, 1.0]), np.zeros(3), side="right")
    np.testing.assert_allclose(left, [[1.0, np.pi / 2, 0.5]])
    np.testing.assert_allclose(right, [[1.0, np.pi / 2, 0.5]])  # (0, -1, 0.5): outwards, right


def test_elbow_at_end_effector_extremes():
    sh, el, wr, ee = _arm_signals()
    el = el.copy()
    el[0, :, 0] = 0.3 + 0.05 * np.cos(7 * S)  # vary elbow r so argmax picks a definite sample
    out = F.robot_arm_features(sh, el, wr, ee)
    cyl_ee = F.cylindrical(ee[0], sh[0])
    cyl_el = F.cylindrical(el[0], sh[0])
    for i in range(3):
        part = slice(i * PER, (i + 1) * PER)
        for c in range(3):
            j = np.argmax(cyl_ee[part, c])
            assert out[0, 9 * i + 6 + c] == pytest.approx(cyl_el[part][j, c])


# ---------------------------------------------------------------------------- robustness
def test_constant_infinite_and_nan_signals_give_finite_features():
    b = 2
    inf = np.full((b, T), np.inf)
    nan = np.full((b, T), np.nan)
    const = np.zeros((b, T))
    env = F.object_environment_features(const, inf, nan, const)
    assert np.all(np.isfinite(env))
    assert np.all(env[:, [1, 5, 9]] == F.D_MAX) and np.all(env[:, 14:] == 0.0)
    obj = F.object_trajectory_features(np.tile([0.5, 0, 0, 1, 0, 0, 0], (b, T, 1)))
    assert np.all(np.isfinite(obj)) and np.all(obj[:, [1, 2, 3, 4, 5, 6, 7, 8]] < 1e-12)
    z = np.zeros((b, T, 3))
    assert np.all(np.isfinite(F.robot_arm_features(z, z, z, z)))


# ---------------------------------------------------------------------------- resampling
def _traj(task_id: str, n: int, times: np.ndarray | None = None, arm: str = "left") -> Trajectory:
    t = np.linspace(0.0, 2.0, n) if times is None else times
    wp = np.stack([t * (j + 1) for j in range(7)], axis=1)
    xyz = np.stack([t, 2 * t, 3 * t], axis=1)
    return Trajectory(f"{task_id}/{n}", task_id, arm, wp, t, _poses(xyz), "RRT", 0)


def test_resample_is_uniform_in_time_for_ragged_trajectories():
    warped = np.array([0.0, 0.1, 0.15, 1.0, 1.9, 2.0])  # non-uniform spacing
    trs = [_traj("t", 5), _traj("t", 11), _traj("t", 6, warped)]
    q, poses = F.resample(trs, 12)
    assert q.shape == (3, 12, 7) and poses.shape == (3, 12, 7)
    tgrid = np.linspace(0.0, 2.0, 12)
    for b in range(3):
        # every signal is linear in time, so the resampled values are exact
        np.testing.assert_allclose(q[b, :, 2], 3 * tgrid, atol=1e-12)
        np.testing.assert_allclose(
            poses[b, :, :3], np.stack([tgrid, 2 * tgrid, 3 * tgrid], 1), atol=1e-12
        )
        np.testing.assert_allclose(poses[b, :, 3:], np.tile([1, 0, 0, 0], (12, 1)))


def test_resample_interpolates_quaternions_on_the_short_arc():
    t = np.array([0.0, 1.0])
    qa = np.array([1.0, 0.0, 0.0, 0.0])
    qb = -np.array([np.cos(0.2), np.sin(0.2), 0.0, 0.0])  # same rotation as +q, opposite sign
    poses = np.stack([np.r_[0, 0, 0, qa], np.r_[0, 0, 0, qb]])
    tr = Trajectory("t/0", "t", "left", np.zeros((2, 7)), t, poses, "RRT", 0)
    _, out = F.resample([tr], 3)
    ang = 2 * np.arccos(np.clip(np.abs(out[0, :, 3]), 0, 1))
    np.testing.assert_allclose(ang, [0.0, 0.2, 0.4], atol=2e-3)


# ---------------------------------------------------------------------------- with the scene
def _hand_path(task, xy: np.ndarray, z: np.ndarray, natural: np.ndarray, tid: str) -> Trajectory:
    n = len(z)
    xyz = np.concatenate([xy, z[:, None]], axis=1)
    return Trajectory(
        f"{task.task_id}/{tid}",
        task.task_id,
        task.arm,
        np.tile(natural, (n, 1)),
        np.linspace(0.0, 4.0, n),
        _poses(xyz),
        "RRT",
        0,
    )


@pytest.mark.sim
def test_heavy_pot_over_the_egg_carton_in_a_real_scene():
    from coactive.simulation.catalogue import BASE_TASKS
    from coactive.simulation.robot import BaxterArm
    from coactive.simulation.world import World

    task = next(
        t for t in BASE_TASKS if t.task_id == "m05-pot"
    )  # heavy cast-iron pot; fragile egg carton at (0.65, 0.18)
    arm = BaxterArm(task.arm)
    scene = World(task, arm).scene
    n = 60
    s = np.linspace(0.0, 1.0, n)
    (x0, y0, z0), (_, y1, _) = task.start.position, task.goal.position
    y = y0 + (y1 - y0) * s
    lift = z0 + 0.20 * np.sin(np.pi * s)  # high enough to clear the carton's top
    over = _hand_path(task, np.stack([np.full(n, x0), y], 1), lift, arm.natural, "over")
    around_x = x0 - 0.32 * np.sin(np.pi * s)  # swing towards the robot, past the carton
    around = _hand_path(
        task, np.stack([around_x, y], 1), np.full(n, z0 + 0.02), arm.natural, "around"
    )
    fs = F.featurize(task, [over, around], arm=arm, scene=scene)
    i_below = _oo_index("fragile", "heavy", "below")
    assert fs.phi[0, i_below] > 0.1
    assert fs.phi[1, i_below] == 0.0
    assert np.all(np.isfinite(fs.phi)) and fs.trajectory_ids == (
        over.trajectory_id,
        around.trajectory_id,
    )
    # the pot is never tilted: orientation cosines are 1
    obj = fs.group("object-trajectory")
    np.testing.assert_allclose(obj[:, [0, 9, 18]], 1.0, atol=1e-9)
    # batched rows equal one trajectory at a time
    np.testing.assert_allclose(
        F.featurize_one(task, around, arm=arm, scene=scene), fs.phi[1], atol=1e-12
    )


@pytest.mark.sim
def test_no_nan_or_inf_on_sampled_trajectories_of_every_base_task():
    from coactive.simulation.catalogue import catalogue
    from coactive.simulation.planner import sample_candidates
    from coactive.simulation.robot import BaxterArm
    from coactive.simulation.world import World

    arms = {}
    for task in catalogue():
        arm = arms.setdefault(task.arm, BaxterArm(task.arm))
        trs = list(sample_candidates(task, 2, seed=7, arm=arm))
        fs = F.featurize(task, trs, arm=arm, scene=World(task, arm).scene)
        assert fs.phi.shape == (len(trs), PHI_DIM)
        assert np.all(np.isfinite(fs.phi)), task.task_id
        # O(1) scales: distances clipped at D_MAX, log-PSDs of a few units at most
        assert np.abs(fs.phi).max() < 25.0, (
            task.task_id,
            F.feature_names()[np.abs(fs.phi).max(0).argmax()],
        )


@pytest.mark.slow
@pytest.mark.ray
@pytest.mark.sim
def test_no_nan_or_inf_on_the_default_dataset(tmp_path):
    """`coactive generate`'s default (16 tasks x 80) with COACTIVE_FULL_SCALE=1; CI runs it
    reduced (16 tasks x 6). Every feature of every candidate is finite."""
    import os

    from coactive.datasets import Dataset
    from coactive.datasets.build import generate

    per_task = 80 if os.environ.get("COACTIVE_FULL_SCALE") == "1" else 6
    rep = generate(tmp_path / "ds", per_task=per_task, seed=0, workers=2, progress=False)
    assert rep.ok, rep.failed
    sets = Dataset(tmp_path / "ds").candidate_sets()
    assert len(sets) == 16 and all(cs.n == per_task for cs in sets)
    phi = np.vstack([cs.phi for cs in sets])
    assert phi.shape == (16 * per_task, PHI_DIM)
    assert np.all(np.isfinite(phi))
