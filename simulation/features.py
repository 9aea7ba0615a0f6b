"""The paper's trajectory features phi(x, y) = [phi_O | phi_E] (sections 4.1-4.2).

Two layers:

- pure, batched array functions, one per feature group, that take geometric signals sampled
  uniformly in time over B trajectories (so they can be checked on hand-made signals):
  :func:`object_object_features`, :func:`object_environment_features`,
  :func:`object_trajectory_features`, :func:`robot_arm_features`;
- :func:`featurize`, which resamples a task's trajectories to a common time grid, asks
  :class:`~coactive.simulation.robot.BaxterArm` and
  :class:`~coactive.simulation.scene.CheckoutScene` for the geometry once for all of them, and
  concatenates the groups into a :class:`FeatureSet`.

The layout (group sizes and slices) is :mod:`coactive.simulation.feature_layout`;
:func:`feature_names` gives one name per column.

Time sampling
-------------
Every trajectory is resampled to ``n_samples`` (default :data:`N_SAMPLES` = 48) instants spaced
uniformly in *time* from 0 to its duration: joint angles and item positions linearly, item
quaternions by normalised linear interpolation (sign-aligned), which is within a fraction of a
degree of slerp at the waypoint spacings planners produce. "The three equal parts in time" of the
paper are then samples [0, 16), [16, 32), [32, 48). Because all trajectories share the grid,
the signal work is one batched scipy call over a (B, ...) array per feature kind. Frequencies
are in cycles per sample of that grid (``fs = 1``), i.e. they describe the *shape* of the motion
over the part, not its speed.

Units and scales (learners are scale-sensitive; every feature is O(1))
-----------------------------------------------------------------------
- distances and projections: metres; every distance is clipped to [-D_MAX, D_MAX] with
  D_MAX = 2 m, and a missing/infinite distance (nothing there, e.g. no person) reads D_MAX;
- angles: radians; orientation features are cosines in [-1, 1];
- power spectral densities: ``log1p(PSD / PSD_REF)`` with PSD_REF = 1e-6 (m^2 or rad^2 per
  cycle/sample, i.e. millimetre/milliradian amplitude scale): 0 for a constant or linear signal,
  about 7 for centimetre-scale wiggles;
- phi_O sums are divided by the number of time samples, so they are per-sample averages (the
  paper sums over waypoints, whose number is arbitrary): "below" reads as the fraction of the
  trajectory during which the object is below the item.

Within-group order, and the choices where the paper is ambiguous
-----------------------------------------------------------------
phi_O (144), ``[p, q, f]`` C order (p: attribute of o_k, q: attribute of the item,
f: dx, dy, dz, below). An edge (y_j, o_k) exists when the item's minimum distance to o_k is
below ``threshold`` (default 0.15 m) or o_k lies below the item; :func:`featurize` takes that
distance as the length of the minimum-distance vector (in contact: the penetration depth).
dx, dy, dz are the world-axis components of the minimum-distance vector from the item to o_k
(its nearest points), so a negative dz means the object is lower than the item.

Object-environment (20): for part i in 0..2, columns ``4 i + (0..3)`` are the minimum over the
part of (vertical clearance to the surface below, horizontal clearance to the surrounding
surfaces, distance to the counter, distance to the goal); then the mean over all samples of
horizontal and of vertical clearance (12, 13); then six spectrogram cells of the vertical
clearance (14..19): the spectrogram has one time bin per part (non-overlapping Hann windows of
one part each, linear detrend), and its non-DC frequencies split into a low half and a high
half: order (low, part 0), (low, 1), (low, 2), (high, 0), (high, 1), (high, 2).

Object-trajectory (28): for part i, columns ``9 i + (0..8)`` are: the cosine of the item's
maximum deviation in the part, where the deviation at a time is the angle between the item's
vertical (local z) axis and that axis in the trajectory's final pose (so an item held upright
throughout reads 1 and one tilted 90 degrees at some point reads 0); then low- and high-band
average PSD of x, y, z and of the deviation angle (x low, x high, y low, y high, z low, z high,
dev low, dev high), from a Welch spectrogram of the part (Hann segments of half a part, 50 %
overlap, linear detrend per segment, so a straight-line motion has no power; the band split is
as above). Column 27 is the maximum deviation over the whole trajectory, in radians (the
per-part maxima are already there as cosines).

Robot arm (27): elbow and wrist positions relative to the shoulder in cylindrical coordinates
(r, theta, z) about the world vertical through the shoulder; theta = atan2(dy, dx) measured
outwards from the robot's front (its sign is flipped for the right arm so that both arms read
alike). The paper's "maximum and minimum r, theta and z values for wrist and elbow ... giving
us 6 features" is read literally: per part, the max and the min of each coordinate over the
wrist and elbow points of the part together (max r, max theta, max z, min r, min theta, min z).
The "3 features for the location of robot's elbow whenever the end-effector attains its maximum
r, theta and z" are the elbow's r at the sample where the end effector's r is largest in the
part, the elbow's theta where the end effector's theta is largest, and the elbow's z where its
z is largest. Columns ``9 i + (0..8)`` in that order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from coactive.errors import ConfigError
from coactive.simulation.feature_layout import (
    FEATURE_GROUPS,
    N_ATTR,
    OBJ_ENV_DIM,
    OBJ_TRAJ_DIM,
    OO_EDGE_FEATURES,
    PHI_DIM,
    PHI_O_DIM,
    ROBOT_ARM_DIM,
    group_slice,
)
from coactive.simulation.robot import BaxterArm
from coactive.simulation.rotations import z_axes
from coactive.simulation.scene import CheckoutScene
from coactive.simulation.tasks import ATTRIBUTES, Task, attribute_vector
from coactive.simulation.trajectory import Trajectory
from coactive.simulation.world import world_with

N_SAMPLES = 48
"""Default number of uniform time samples per trajectory (three parts of 16)."""
N_PARTS = 3
"""The paper's "three equal parts in time"."""
EDGE_THRESHOLD = 0.15
"""Metres: an object closer than this to the item is connected to the waypoint (phi_O)."""
D_MAX = 2.0
"""Metres: distances are clipped to [-D_MAX, D_MAX]; a missing or infinite one reads D_MAX."""
PSD_REF = 1e-6
"""Reference power density for ``log1p(PSD / PSD_REF)`` (m^2 or rad^2 per cycle/sample)."""
WELCH_KWARGS: dict = {"fs": 1.0, "window": "hann", "detrend": "linear", "scaling": "density"}
"""The Welch settings of every PSD feature (shared with the one-call-per-signal benchmark)."""


# ---------------------------------------------------------------------------- helpers

def _as_float(name: str, a: np.ndarray, ndim: int) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim != ndim:
        raise ConfigError(f"{name} must have {ndim} dimensions, got shape {arr.shape}")
    return arr


def _check_parts(n: int, what: str) -> int:
    """Samples per part; the grid must split into three equal parts of at least 4 samples."""
    if n % N_PARTS or n < 4 * N_PARTS:
        raise ConfigError(
            f"{what}: the number of time samples must be a multiple of {N_PARTS} and at least "
            f"{4 * N_PARTS}, got {n}"
        )
    return n // N_PARTS


def _clip_distance(d: np.ndarray) -> np.ndarray:
    """Finite distances in [-D_MAX, D_MAX]: +inf/NaN (nothing there) read as D_MAX."""
    d = np.where(np.isnan(d), D_MAX, d)
    return np.clip(d, -D_MAX, D_MAX)


def _parts(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """Split the time axis into (…, 3, n/3) (time axis moved to the end)."""
    x = np.moveaxis(x, axis, -1)
    n = x.shape[-1]
    per = _check_parts(n, "signal")
    return x.reshape(*x.shape[:-1], N_PARTS, per)


def _band_means(psd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean PSD over the low and high half of the non-DC frequency bins (last axis)."""
    nondc = psd[..., 1:]
    half = (nondc.shape[-1] + 1) // 2  # the low band gets the extra bin when the count is odd
    return nondc[..., :half].mean(axis=-1), nondc[..., half:].mean(axis=-1)


def _log_psd(p: np.ndarray) -> np.ndarray:
    return np.log1p(np.maximum(p, 0.0) / PSD_REF)


def _part_psd(x: np.ndarray) -> np.ndarray:
    """Welch PSD of each part of each signal: x (..., T) -> (..., 3, F); one scipy call."""
    from scipy.signal import welch

    xp = _parts(x)
    per = xp.shape[-1]
    nperseg = max(4, per // 2)
    _, psd = welch(xp, nperseg=nperseg, noverlap=nperseg // 2, axis=-1, **WELCH_KWARGS)
    return psd


def item_vertical_axes(quaternions: np.ndarray) -> np.ndarray:
    """(..., 4) w,x,y,z -> (..., 3): the item's local z axis in the world (unit)."""
    return z_axes(quaternions)


def cylindrical(points: np.ndarray, origin: np.ndarray, *, side: str = "left") -> np.ndarray:
    """(..., 3) points relative to ``origin`` (..., 3) as (r, theta, z) about the world vertical;
    theta's sign is flipped for the right arm so that "outwards" is positive for both."""
    d = np.asarray(points, dtype=np.float64) - np.asarray(origin, dtype=np.float64)
    sign = -1.0 if side == "right" else 1.0
    r = np.hypot(d[..., 0], d[..., 1])
    theta = np.arctan2(sign * d[..., 1], d[..., 0])
    return np.stack([r, theta, d[..., 2]], axis=-1)


# ---------------------------------------------------------------------------- phi_O
def object_object_features(
    vectors: np.ndarray,
    distances: np.ndarray,
    below: np.ndarray,
    obj_attr: np.ndarray,
    item_attr: np.ndarray,
    threshold: float = EDGE_THRESHOLD,
) -> np.ndarray:
    """phi_O (B, 144) from the item-object geometry over time (paper 4.1).

    vectors (B, T, K, 3): minimum-distance vectors item -> o_k (m); distances (B, T, K): the
    item's minimum distance to o_k (m, may be negative in penetration); below (B, T, K) bool:
    o_k lies below the item; obj_attr (K, 6) and item_attr (6,): binary attribute vectors.
    """
    v = _as_float("vectors", vectors, 4)
    d = _as_float("distances", distances, 3)
    bl = np.asarray(below).astype(bool)
    oa = _as_float("obj_attr", obj_attr, 2)
    ia = np.asarray(item_attr, dtype=np.float64).reshape(-1)
    b, t, k = d.shape
    if v.shape != (b, t, k, 3) or bl.shape != (b, t, k):
        raise ConfigError(
            f"vectors must be (B, T, K, 3) = {(b, t, k, 3)} and below {(b, t, k)} to match "
            f"distances, got {v.shape} and {bl.shape}"
        )
    if oa.shape != (k, N_ATTR) or ia.shape != (N_ATTR,):
        raise ConfigError(
            f"obj_attr must be ({k}, {N_ATTR}), item_attr ({N_ATTR},); got {oa.shape}, {ia.shape}"
        )
    if t == 0 or k == 0:
        return np.zeros((b, PHI_O_DIM))
    v = np.clip(np.nan_to_num(v, nan=0.0, posinf=D_MAX, neginf=-D_MAX), -D_MAX, D_MAX)
    edge = (_clip_distance(d) < threshold) | bl
    per_edge = np.concatenate([v, bl[..., None].astype(np.float64)], axis=-1)  # (B,T,K,4)
    # per object: average over time of the edge features (the paper's sum, / T)
    s = np.einsum("btk,btkf->bkf", edge.astype(np.float64), per_edge) / t
    phi = np.einsum("kp,q,bkf->bpqf", oa, ia, s)
    return phi.reshape(b, PHI_O_DIM)


# ---------------------------------------------------------------------------- phi_E parts
def object_environment_features(
    vertical: np.ndarray, horizontal: np.ndarray, counter: np.ndarray, goal: np.ndarray
) -> np.ndarray:
    """Object-environment features (B, 20) from (B, T) distance signals in metres (paper 4.2)."""
    sig = np.stack(
        [
            _as_float(n, a, 2)
            for n, a in (
                ("vertical", vertical),
                ("horizontal", horizontal),
                ("counter", counter),
                ("goal", goal),
            )
        ],
        axis=1,
    )  # (B, 4, T)
    sig = _clip_distance(sig)
    b, _, t = sig.shape
    per = _check_parts(t, "object_environment_features")
    mins = _parts(sig).min(axis=-1)  # (B, 4, 3)
    part_mins = np.transpose(mins, (0, 2, 1)).reshape(b, 4 * N_PARTS)
    means = np.stack([sig[:, 1].mean(axis=-1), sig[:, 0].mean(axis=-1)], axis=1)
    from scipy.signal import spectrogram

    _, _, sxx = spectrogram(
        sig[:, 0],
        fs=1.0,
        window="hann",
        nperseg=per,
        noverlap=0,
        detrend="linear",
        scaling="density",
        axis=-1,
    )  # (B, F, 3)
    lo, hi = _band_means(np.moveaxis(sxx, -1, -2))  # (B, 3) each
    cells = _log_psd(np.concatenate([lo, hi], axis=1))
    out = np.concatenate([part_mins, means, cells], axis=1)
    if out.shape[1] != OBJ_ENV_DIM:  # pragma: no cover - layout guard
        raise ConfigError(
            f"object-environment produced {out.shape[1]} features, expected {OBJ_ENV_DIM}"
        )
    return out


def object_trajectory_features(item_poses: np.ndarray) -> np.ndarray:
    """Object orientation and temporal behaviour (B, 28) from item poses (B, T, 7) sampled
    uniformly in time (x, y, z, qw, qx, qy, qz; paper 4.2)."""
    p = _as_float("item_poses", item_poses, 3)
    if p.shape[-1] != 7:
        raise ConfigError(f"item_poses must be (B, T, 7), got {p.shape}")
    b, t, _ = p.shape
    _check_parts(t, "object_trajectory_features")
    axes = item_vertical_axes(p[..., 3:])  # (B, T, 3)
    cosdev = np.clip(np.einsum("btj,bj->bt", axes, axes[:, -1]), -1.0, 1.0)
    dev = np.arccos(cosdev)  # radians
    part_cos = _parts(cosdev).min(axis=-1)  # cos of the max deviation, (B, 3)
    signals = np.concatenate([np.moveaxis(p[..., :3], -1, 1), dev[:, None]], axis=1)  # (B,4,T)
    lo, hi = _band_means(_part_psd(signals))  # (B, 4, 3) each
    bands = _log_psd(np.stack([lo, hi], axis=-1))  # (B, 4 signals, 3 parts, 2 bands)
    bands = np.transpose(bands, (0, 2, 1, 3)).reshape(b, N_PARTS, 8)
    per_part = np.concatenate([part_cos[..., None], bands], axis=-1).reshape(b, 9 * N_PARTS)
    out = np.concatenate([per_part, dev.max(axis=-1, keepdims=True)], axis=1)
    if out.shape[1] != OBJ_TRAJ_DIM:  # pragma: no cover - layout guard
        raise ConfigError(
            f"object-trajectory produced {out.shape[1]} features, expected {OBJ_TRAJ_DIM}"
        )
    return out


def robot_arm_features(
    shoulder: np.ndarray,
    elbow: np.ndarray,
    wrist: np.ndarray,
    ee: np.ndarray,
    *,
    side: str = "left",
) -> np.ndarray:
    """Robot arm configuration features (B, 27) from landmark positions (B, T, 3) in the world
    frame, sampled uniformly in time (paper 4.2; see the module docstring for the reading)."""
    arrays = [
        _as_float(n, a, 3)
        for n, a in (("shoulder", shoulder), ("elbow", elbow), ("wrist", wrist), ("ee", ee))
    ]
    shp = arrays[0].shape
    if shp[-1] != 3 or any(a.shape != shp for a in arrays):
        raise ConfigError(
            f"shoulder, elbow, wrist, ee must all be (B, T, 3), got {[a.shape for a in arrays]}"
        )
    sh, el, wr, e = arrays
    b, t, _ = shp
    _check_parts(t, "robot_arm_features")
    cyl_el = _parts(cylindrical(el, sh, side=side), axis=1)  # (B, 3 coords, 3 parts, per)
    cyl_wr = _parts(cylindrical(wr, sh, side=side), axis=1)
    cyl_ee = _parts(cylindrical(e, sh, side=side), axis=1)
    both = np.concatenate([cyl_el, cyl_wr], axis=-1)  # (B, 3, 3, 2 per)
    mx = both.max(axis=-1)  # (B, coord, part)
    mn = both.min(axis=-1)
    idx = cyl_ee.argmax(axis=-1)  # (B, coord, part): sample of the EE's max per coordinate
    elbow_at = np.take_along_axis(cyl_el, idx[..., None], axis=-1)[..., 0]  # (B, coord, part)
    feats = np.concatenate([mx, mn, elbow_at], axis=1)  # (B, 9, part)
    out = np.transpose(feats, (0, 2, 1)).reshape(b, 9 * N_PARTS)
    if out.shape[1] != ROBOT_ARM_DIM:  # pragma: no cover - layout guard
        raise ConfigError(f"robot-arm produced {out.shape[1]} features, expected {ROBOT_ARM_DIM}")
    return out


# ---------------------------------------------------------------------------- names
def feature_names() -> tuple[str, ...]:
    """One name per column of phi (219), in layout order."""
    names: list[str] = [
        f"oo/{p}-{q}/{f}" for p in ATTRIBUTES for q in ATTRIBUTES for f in OO_EDGE_FEATURES
    ]
    for i in range(N_PARTS):
        names += [f"env/p{i}/min_{s}" for s in ("vertical", "horizontal", "counter", "goal")]
    names += ["env/mean_horizontal", "env/mean_vertical"]
    names += [f"env/spec_vertical/{band}/p{i}" for band in ("low", "high") for i in range(N_PARTS)]
    for i in range(N_PARTS):
        names.append(f"obj/p{i}/cos_max_dev")
        names += [
            f"obj/p{i}/psd_{s}_{band}" for s in ("x", "y", "z", "dev") for band in ("low", "high")
        ]
    names.append("obj/max_dev")
    for i in range(N_PARTS):
        names += [f"arm/p{i}/{m}_{c}" for m in ("max", "min") for c in ("r", "theta", "z")]
        names += [f"arm/p{i}/elbow_{c}_at_ee_max_{c}" for c in ("r", "theta", "z")]
    if len(names) != PHI_DIM:  # pragma: no cover - layout guard
        raise ConfigError(f"feature_names produced {len(names)} names, expected {PHI_DIM}")
    return tuple(names)


# ---------------------------------------------------------------------------- resampling
def resample(
    trajectories: Sequence[Trajectory], n_samples: int = N_SAMPLES
) -> tuple[np.ndarray, np.ndarray]:
    """Joint waypoints (B, n, 7) and item poses (B, n, 7) at ``n`` instants uniform in time.

    Vectorised over ragged trajectories: each one's normalised time is offset by its index so
    that one ``searchsorted`` finds every bracketing waypoint pair.
    """
    if not trajectories:
        raise ConfigError("resample needs at least one trajectory")
    lengths = np.array([tr.n_waypoints for tr in trajectories])
    u = np.concatenate([tr.times / tr.duration for tr in trajectories])
    offs = np.repeat(np.arange(len(trajectories)) * 2.0, lengths)
    key = u + offs
    wp = np.concatenate([tr.waypoints for tr in trajectories])
    ip = np.concatenate([tr.item_poses for tr in trajectories])
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    s = np.linspace(0.0, 1.0, n_samples)
    qkey = (np.arange(len(trajectories))[:, None] * 2.0 + s[None, :]).ravel()
    hi = np.searchsorted(key, qkey, side="right")
    # keep each bracket inside its trajectory: [start, start + len - 1]
    first = np.repeat(starts, n_samples)
    last = np.repeat(starts + lengths - 1, n_samples)
    hi = np.clip(hi, first + 1, last)
    lo = hi - 1
    w = ((qkey - key[lo]) / np.maximum(key[hi] - key[lo], 1e-12)).clip(0.0, 1.0)[:, None]
    q_out = wp[lo] * (1 - w) + wp[hi] * w
    pos = ip[lo, :3] * (1 - w) + ip[hi, :3] * w
    qa, qb = ip[lo, 3:], ip[hi, 3:]
    qb = np.where(np.sum(qa * qb, axis=1, keepdims=True) < 0, -qb, qb)
    quat = qa * (1 - w) + qb * w
    quat /= np.maximum(np.linalg.norm(quat, axis=1, keepdims=True), 1e-12)
    b = len(trajectories)
    return q_out.reshape(b, n_samples, 7), np.concatenate([pos, quat], axis=1).reshape(
        b, n_samples, 7
    )


# ---------------------------------------------------------------------------- records
@dataclass(frozen=True, eq=False)
class FeatureSet:
    """The features of one task's trajectories."""

    task_id: str
    """The task (context x) the trajectories solve."""
    trajectory_ids: tuple[str, ...]
    """Ids of the B trajectories, in the order of ``phi``'s rows."""
    phi: np.ndarray
    """(B, 219) [phi_O | phi_E], layout in :mod:`coactive.simulation.feature_layout`."""
    groups: dict[str, slice] = field(default_factory=lambda: dict(FEATURE_GROUPS))
    """Named column groups over ``phi`` (object-object, object-environment, ...)."""
    n_samples: int = N_SAMPLES
    """Time samples per trajectory the features were computed on."""
    threshold: float = EDGE_THRESHOLD
    """The phi_O edge distance threshold, metres."""

    def __post_init__(self) -> None:
        phi = np.asarray(self.phi, dtype=np.float64)
        object.__setattr__(self, "phi", phi)
        object.__setattr__(self, "trajectory_ids", tuple(self.trajectory_ids))
        n = len(self.trajectory_ids)
        if phi.shape != (n, PHI_DIM):
            raise ConfigError(f"phi must be ({n}, {PHI_DIM}) for {n} trajectories, got {phi.shape}")
        if not np.all(np.isfinite(phi)):
            raise ConfigError(f"phi of task {self.task_id} holds NaN or inf")

    @property
    def phi_O(self) -> np.ndarray:  # noqa: N802 - the paper's name
        """(B, 144) object-object features."""
        return self.phi[:, FEATURE_GROUPS["object-object"]]

    @property
    def phi_E(self) -> np.ndarray:  # noqa: N802 - the paper's name
        """(B, 75) environment features: object-environment | object-trajectory | robot-arm."""
        return self.phi[:, PHI_O_DIM:]

    @property
    def names(self) -> tuple[str, ...]:
        """One name per column of ``phi`` (:func:`feature_names`)."""
        return feature_names()

    def group(self, name: str) -> np.ndarray:
        """The columns of group ``name`` (or ``all``)."""
        return self.phi[:, group_slice(name)]


# ---------------------------------------------------------------------------- featurize
def featurize(
    task: Task,
    trajectories: Sequence[Trajectory],
    *,
    arm: BaxterArm | None = None,
    scene: CheckoutScene | None = None,
    n_samples: int = N_SAMPLES,
    threshold: float = EDGE_THRESHOLD,
) -> FeatureSet:
    """The features of ``trajectories`` (all of ``task``), computed in one batch.

    The geometry (forward kinematics and the scene's distance queries) is asked once for all
    B x ``n_samples`` samples; each feature group is then one batched array computation.
    """
    trajectories = list(trajectories)
    if not trajectories:
        raise ConfigError(f"featurize: no trajectories given for task {task.task_id}")
    _check_parts(n_samples, "featurize")
    for tr in trajectories:
        if tr.task_id != task.task_id:
            raise ConfigError(
                f"trajectory {tr.trajectory_id} is for task {tr.task_id}, not {task.task_id}"
            )
        if tr.arm != task.arm:
            raise ConfigError(
                f"trajectory {tr.trajectory_id} uses the {tr.arm} arm; "
                f"task {task.task_id} uses {task.arm}"
            )
    # by default the task's shared world: the scene the planner checked, built once
    world = world_with(task, arm, scene)
    arm, scene = world.arm, world.scene
    b = len(trajectories)
    q, poses = resample(trajectories, n_samples)
    flat = poses.reshape(b * n_samples, 7)
    frames = arm.fk(q.reshape(b * n_samples, 7))

    def per_traj(a: np.ndarray) -> np.ndarray:
        return np.asarray(a, dtype=np.float64).reshape(b, n_samples, *np.shape(a)[1:])

    obj_attr = np.asarray(scene.object_attributes(), dtype=np.float64).reshape(-1, N_ATTR)
    k = obj_attr.shape[0]
    if k:
        vec = per_traj(scene.item_object_vectors(flat))
        # The edge test only needs |d| < threshold: the vector's length is the distance (the
        # penetration depth when touching), which saves a second round of coal queries.
        dist = np.linalg.norm(vec, axis=-1)
        below = per_traj(scene.objects_below(flat)).astype(bool)
    else:
        vec = np.zeros((b, n_samples, 0, 3))
        dist = np.zeros((b, n_samples, 0))
        below = np.zeros((b, n_samples, 0), dtype=bool)
    phi_o = object_object_features(
        vec, dist, below, obj_attr, np.asarray(attribute_vector(task.item.attributes)), threshold
    )
    env = object_environment_features(
        per_traj(scene.vertical_clearance(flat)),
        per_traj(scene.horizontal_clearance(flat)),
        per_traj(scene.counter_distance(flat)),
        per_traj(scene.goal_distance(flat)),
    )
    obj = object_trajectory_features(poses)
    rob = robot_arm_features(
        per_traj(frames.shoulder),
        per_traj(frames.elbow),
        per_traj(frames.wrist),
        per_traj(frames.gripper),
        side=task.arm,
    )
    phi = np.concatenate([phi_o, env, obj, rob], axis=1)
    return FeatureSet(
        task_id=task.task_id,
        trajectory_ids=tuple(tr.trajectory_id for tr in trajectories),
        phi=phi,
        n_samples=n_samples,
        threshold=threshold,
    )


def featurize_one(
    task: Task,
    trajectory: Trajectory,
    *,
    arm: BaxterArm | None = None,
    scene: CheckoutScene | None = None,
    n_samples: int = N_SAMPLES,
    threshold: float = EDGE_THRESHOLD,
) -> np.ndarray:
    """phi (219,) of one trajectory."""
    return featurize(
        task, [trajectory], arm=arm, scene=scene, n_samples=n_samples, threshold=threshold
    ).phi[0]


__all__ = [
    "D_MAX",
    "EDGE_THRESHOLD",
    "N_PARTS",
    "N_SAMPLES",
    "PSD_REF",
    "FeatureSet",
    "cylindrical",
    "feature_names",
    "featurize",
    "featurize_one",
    "item_vertical_axes",
    "object_environment_features",
    "object_object_features",
    "object_trajectory_features",
    "resample",
    "robot_arm_features",
]
