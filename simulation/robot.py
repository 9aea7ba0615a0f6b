"""Baxter's arm as a kinematic model: forward kinematics, the rigid grasp, and inverse kinematics.

The model is pinocchio's, built from the same URDF that SAPIEN renders
(:func:`coactive.simulation.assets.baxter_urdf`), reduced to the 7 joints of one arm: every other
joint is locked at :data:`REST_POSE` (the other arm hanging aside, head straight, fingers open),
which the renderer uses as well so that both worlds agree.

The grasp is rigid: the item hangs from the gripper with its top at the fingertips (the
``<side>_gripper`` frame), upright when the gripper points straight down. An item quaternion of
identity means upright (item local z == world z).

The arm knows nothing of the world it moves in: :meth:`BaxterArm.ik` is given the collision
scene to check against (:class:`coactive.simulation.world.World` holds a task's arm and scene).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from coactive.errors import ConfigError, UnreachablePoseError
from coactive.simulation.assets import baxter_urdf, share_dir
from coactive.simulation.rotations import matrix_to_quat, pose_to_array, quat_to_matrix
from coactive.simulation.tasks import Pose, Task
from coactive.simulation.trajectory import ARM_JOINTS

if TYPE_CHECKING:  # pragma: no cover
    import pinocchio as pin

    from coactive.simulation.scene import CheckoutScene

SIDES = ("left", "right")

ASIDE: dict[str, tuple[float, ...]] = {
    "left": (1.0, 0.6, 0.0, 0.3, 0.0, 1.0, 0.0),
    "right": (-1.0, 0.6, 0.0, 0.3, 0.0, 1.0, 0.0),
}
"""The idle arm's pose, in :data:`ARM_JOINTS` order: hanging down at Baxter's side, gripper
about 0.7 m out to the side and 0.5 m below the shoulders, clear of the counter. (The SDK's
tuck pose puts the hand in front of the torso, right where the working arm checks out.)"""

FINGERS: dict[str, tuple[str, str]] = {
    "left": ("l_gripper_l_finger_joint", "l_gripper_r_finger_joint"),
    "right": ("r_gripper_l_finger_joint", "r_gripper_r_finger_joint"),
}
FINGER_OPEN = (0.020833, -0.020833)

NATURAL: dict[str, tuple[float, ...]] = {
    "left": (-0.3, -0.55, -0.2, 1.5, 0.2, 0.7, 0.0),
    "right": (0.3, -0.55, 0.2, 1.5, -0.2, 0.7, 0.0),
}
"""A relaxed arm posture reaching over the counter, elbow out and down; IK is pulled towards
it in the null space, so that start and goal configurations look natural."""


def rest_pose(side: str) -> dict[str, float]:
    """Joint values for every Baxter joint that the arm ``side`` does not move: the other arm
    aside (:data:`ASIDE`), head straight, both grippers open. SAPIEN uses the same values."""
    other = "right" if side == "left" else "left"
    out = {"head_pan": 0.0}
    out.update(dict(zip(ARM_JOINTS[other], ASIDE[other], strict=True)))
    for s in SIDES:
        out.update(dict(zip(FINGERS[s], FINGER_OPEN, strict=True)))
    return out


REST_POSE = {s: rest_pose(s) for s in SIDES}
"""``REST_POSE[side]``: the locked joints when arm ``side`` carries the item."""


@dataclass(frozen=True)
class ArmFrames:
    """World positions of the arm's landmarks for N configurations."""

    shoulder: np.ndarray
    """(N, 3) origin of the s0 joint (upper shoulder)."""
    elbow: np.ndarray
    """(N, 3) origin of the e1 joint (lower elbow)."""
    wrist: np.ndarray
    """(N, 3) origin of the w1 joint (lower forearm)."""
    gripper: np.ndarray
    """(N, 3) origin of the ``<side>_gripper`` frame (between the fingertips)."""
    gripper_rotation: np.ndarray
    """(N, 3, 3) orientation of the gripper frame; its z axis points out of the fingers."""

    def __post_init__(self) -> None:
        n = self.gripper.shape[0]
        for name in ("shoulder", "elbow", "wrist", "gripper"):
            a = getattr(self, name)
            if a.shape != (n, 3):
                raise ConfigError(f"ArmFrames.{name} must be ({n}, 3), got {a.shape}")
        if self.gripper_rotation.shape != (n, 3, 3):
            raise ConfigError(
                f"gripper_rotation must be ({n}, 3, 3), got {self.gripper_rotation.shape}"
            )


@dataclass(frozen=True)
class _Loaded:
    model: pin.Model
    collision: pin.GeometryModel
    frame_ids: dict[str, int]


@lru_cache(maxsize=2)
def _load(side: str) -> _Loaded:
    """Load and reduce the URDF once per process and arm (1-2 s)."""
    import pinocchio as pin

    # collision geometry only: the visual DAE meshes would take 40x longer to load (1.7 s
    # against 0.04 s here), and every Ray worker pays the load once
    full, coll = pin.buildModelsFromUrdf(
        str(baxter_urdf()), package_dirs=[str(share_dir())], geometry_types=pin.COLLISION
    )
    q_ref = pin.neutral(full)
    locked = []
    for name, value in REST_POSE[side].items():
        jid = full.getJointId(name)
        q_ref[full.idx_qs[jid]] = value
        locked.append(jid)
    model, coll_red = pin.buildReducedModel(full, coll, locked, q_ref)
    names = [model.names[i] for i in range(1, model.njoints)]
    if tuple(names) != ARM_JOINTS[side]:
        raise ConfigError(f"reduced Baxter model has joints {names}, expected {ARM_JOINTS[side]}")
    # The URDF's fingertip collision boxes sit ~10 cm beyond the gripper frame, i.e. inside the
    # held item; they are not the real fingers (those are the *_finger_0/1 boxes).
    tips = [g.name for g in coll_red.geometryObjects if g.name.endswith("finger_tip_0")]
    for name in tips:
        coll_red.removeGeometryObject(name)
    frames = {
        "shoulder": model.getFrameId(f"{side}_s0", pin.JOINT),
        "elbow": model.getFrameId(f"{side}_e1", pin.JOINT),
        "wrist": model.getFrameId(f"{side}_w1", pin.JOINT),
        "gripper": model.getFrameId(f"{side}_gripper"),
    }
    return _Loaded(model, coll_red, frames)


# Item frame -> gripper frame rotation: the item's z is the gripper's -z (gripper points down
# when the item is upright), and its x the gripper's -x: a rotation of pi about y. This yaw keeps
# the wrist (w2) mid-range over the counter; rotated by pi about x, w2 sat near its limit.
_R_GRIP_ITEM = np.diag([-1.0, 1.0, -1.0])


class BaxterArm:
    """One Baxter arm (7 joints) with the item held rigidly in its gripper."""

    def __init__(self, side: str = "left") -> None:
        if side not in SIDES:
            raise ConfigError(f"side must be 'left' or 'right', got {side!r}")
        self.side = side
        loaded = _load(side)
        self.model = loaded.model
        """The reduced pinocchio model (nq = 7)."""
        self.collision_model = loaded.collision
        """Its collision geometry (coal shapes from the URDF's collision elements)."""
        self.data = self.model.createData()
        self._frames = loaded.frame_ids
        self.joint_names: tuple[str, ...] = ARM_JOINTS[side]
        self.lower = np.array(self.model.lowerPositionLimit, dtype=np.float64)
        """(7,) lower joint limits, radians."""
        self.upper = np.array(self.model.upperPositionLimit, dtype=np.float64)
        """(7,) upper joint limits, radians."""
        self.natural = np.asarray(NATURAL[side], dtype=np.float64)
        self.gripper_frame_id = self._frames["gripper"]
        self.gripper_joint_id = int(self.model.frames[self.gripper_frame_id].parentJoint)

    # ------------------------------------------------------------------ kinematics
    def _check_q(self, q: np.ndarray | Sequence[float]) -> tuple[np.ndarray, bool]:
        q = np.asarray(q, dtype=np.float64)
        single = q.ndim == 1
        q2 = q[None] if single else q
        if q2.ndim != 2 or q2.shape[1] != 7:
            raise ConfigError(f"joint configurations must be (7,) or (N, 7), got {q.shape}")
        return q2, single

    def fk(self, q: np.ndarray | Sequence[float]) -> ArmFrames:
        """Landmark positions and gripper orientation for configurations ``q`` (N, 7) or (7,)."""
        import pinocchio as pin

        q2, _ = self._check_q(q)
        n = q2.shape[0]
        out = {k: np.empty((n, 3)) for k in self._frames}
        rot = np.empty((n, 3, 3))
        m, d = self.model, self.data
        for i in range(n):
            pin.forwardKinematics(m, d, q2[i])
            for k, fid in self._frames.items():
                pl = pin.updateFramePlacement(m, d, fid)
                out[k][i] = pl.translation
                if k == "gripper":
                    rot[i] = pl.rotation
        return ArmFrames(out["shoulder"], out["elbow"], out["wrist"], out["gripper"], rot)

    def grasp(self, task: Task) -> tuple[np.ndarray, np.ndarray]:
        """The item's pose in the gripper frame: (R (3,3), t (3,)). Its top is at the gripper
        origin; its centre ``half_height`` further along the gripper's z."""
        return _R_GRIP_ITEM.copy(), np.array([0.0, 0.0, task.item.shape.half_height])

    def item_poses(self, q: np.ndarray | Sequence[float], task: Task) -> np.ndarray:
        """(N, 7) item poses (x,y,z,qw,qx,qy,qz) for configurations ``q`` under the rigid grasp."""
        fr = self.fk(q)
        return self.item_poses_from_frames(fr, task)

    def item_poses_from_frames(self, fr: ArmFrames, task: Task) -> np.ndarray:
        r_gi, t_gi = self.grasp(task)
        pos = fr.gripper + np.einsum("nij,j->ni", fr.gripper_rotation, t_gi)
        rot = fr.gripper_rotation @ r_gi
        return np.concatenate([pos, matrix_to_quat(rot)], axis=1)

    def gripper_target(self, item_pose: Pose | Sequence[float] | np.ndarray, task: Task) -> pin.SE3:
        """The gripper pose that holds the item at ``item_pose``."""
        import pinocchio as pin

        p = pose_to_array(item_pose)
        r_wi = quat_to_matrix(p[3:])
        r_gi, t_gi = self.grasp(task)
        r_wg = r_wi @ r_gi.T
        t_wg = p[:3] - r_wg @ t_gi
        return pin.SE3(r_wg, t_wg)

    # ------------------------------------------------------------------ inverse kinematics
    def _dls(
        self,
        target: pin.SE3,
        q0: np.ndarray,
        posture: np.ndarray,
        *,
        iters: int = 120,
        damping: float = 1e-1,
        tol: float = 1e-4,
        posture_gain: float = 0.05,
        posture_iters: int = 0,
    ) -> tuple[np.ndarray, float]:
        """Damped least squares on the 6-D frame error, pulled towards ``posture`` in the null
        space. Returns (q, residual), residual = |log6 error| (m / rad mix)."""
        import pinocchio as pin

        m, d, fid = self.model, self.data, self.gripper_frame_id
        q = np.clip(q0.astype(np.float64), self.lower, self.upper)
        eye6 = np.eye(6)
        err_norm = np.inf
        best, since_best = np.inf, 0
        for it in range(iters + posture_iters):
            walking = it < posture_iters  # keep drifting towards the posture in the null space
            pin.forwardKinematics(m, d, q)
            cur = pin.updateFramePlacement(m, d, fid)
            err = pin.log6(cur.actInv(target)).vector  # in the local frame
            err_norm = float(np.linalg.norm(err))
            if err_norm < tol and not walking:
                break
            # stalled (against a joint limit or out of reach): give up early, a restart is cheaper
            if err_norm < 0.98 * best:
                best, since_best = err_norm, 0
            elif not walking:
                since_best += 1
                if since_best >= 5:
                    break
            jac = pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL)
            # damping shrinks with the error: robust far away, quadratic convergence near
            a = jac @ jac.T + (damping * min(1.0, err_norm) ** 2 + 1e-9) * eye6
            if err_norm > 10 * tol or walking:
                # null-space pull towards the preferred posture (keeps solutions natural or,
                # with a contorted posture, deliberately not); N z = z - J^T A^-1 J z
                z = posture_gain * (posture - q)
                sol = np.linalg.solve(a, np.column_stack([err, jac @ z]))
                dq = jac.T @ sol[:, 0] + z - jac.T @ sol[:, 1]
            else:
                dq = jac.T @ np.linalg.solve(a, err)
            step = np.max(np.abs(dq))
            if step > 0.5:
                dq *= 0.5 / step
            q = np.clip(q + dq, self.lower, self.upper)
        return q, err_norm

    def ik(
        self,
        item_pose: Pose | Sequence[float] | np.ndarray,
        task: Task,
        rng: np.random.Generator,
        *,
        scene: CheckoutScene,
        seeds: Iterable[np.ndarray] = (),
        posture: np.ndarray | None = None,
        restarts: int = 12,
        tol: float = 1e-4,
        iters: int = 120,
        posture_gain: float = 0.05,
        posture_iters: int = 0,
    ) -> np.ndarray:
        """A configuration holding the item at ``item_pose`` that is collision-free in ``scene``
        (the task's :class:`~coactive.simulation.scene.CheckoutScene` for this arm, e.g.
        ``world_for(task).scene``).

        Tries ``seeds`` first, then ``restarts`` random configurations drawn from ``rng``
        within the joint limits. ``posture`` (default: a natural reach) is the null-space
        preference. Raises :class:`UnreachablePoseError` naming the pose and the best residual.
        """
        target = self.gripper_target(item_pose, task)
        posture = self.natural if posture is None else np.asarray(posture, dtype=np.float64)
        guesses = [np.asarray(s, dtype=np.float64) for s in seeds] + [posture]
        best = np.inf
        best_collides = False
        for k in range(len(guesses) + restarts):
            q0 = guesses[k] if k < len(guesses) else rng.uniform(self.lower, self.upper)
            q, res = self._dls(
                target,
                q0,
                posture,
                tol=tol,
                iters=iters,
                posture_gain=posture_gain,
                posture_iters=posture_iters,
            )
            if res < 10 * tol:
                if not scene.in_collision(q):
                    return q
                best_collides = True
            best = min(best, res)
        p = pose_to_array(item_pose)
        why = "every solution found was in collision" if best_collides else "no solution converged"
        raise UnreachablePoseError(
            f"task {task.task_id}: no collision-free IK for item pose "
            f"xyz=({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) quat=({p[3]:.3f}, {p[4]:.3f}, {p[5]:.3f}, "
            f"{p[6]:.3f}) with the {self.side} arm: {why}; best residual {best:.2e} "
            f"(tolerance {10 * tol:.0e}) after {len(guesses) + restarts} attempts"
        )


__all__ = [
    "NATURAL",
    "REST_POSE",
    "ASIDE",
    "ArmFrames",
    "BaxterArm",
    "rest_pose",
]
