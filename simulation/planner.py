"""Candidate trajectories for a checkout task: diverse, collision-free, reproducible.

Per candidate, a generator seeded with ``derive_seed(seed, task_id, i)`` draws a *family* of
behaviour a person would judge differently (paper section 5.1): the route (over the objects,
around them on the robot's side, or around them on the far side, towards the person), the
height (low or high), the item's tilt (upright, or up to 90 degrees about a random horizontal
axis in the middle of the motion), ups and downs (a wiggle on the height), and the arm's
posture (natural, or a contorted IK branch). The family becomes a chain of item key poses;
inverse kinematics turns them into joint configurations (each seeded by the previous one, so
the arm stays on one branch); OMPL (RRTConnect, or RRT) plans every segment in the arm's 7-D
joint space with the scene's collision check as validity checker (the straight motion is
tried first with OMPL's motion validator); the joint path is resampled to 40-60 waypoints,
time-parameterised with a minimum-jerk profile over 3-6 s, and checked densely where a
resampled step leaves the checked polyline (a cut corner) before it is returned.

A task's collision scene, its OMPL set-up (:mod:`coactive.simulation.joint_planner`) and the
arm's start and goal configurations come from its :class:`~coactive.simulation.world.World`,
built once per process and shared with the features and the simulated users.

Determinism: OMPL's global seed is set (``ou.RNG.setSeed``) before every planner is built, a
segment's search stops on a validity-check budget rather than on the clock, and only
iteration-bounded path simplification is used, so the same seed gives the same trajectories
in a fresh process and in a reused one, on a loaded machine as on an idle one. (The
``time_limit`` clock is a hard limit on top; only a candidate that runs into it is redrawn.)
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from coactive.errors import ConfigError, PlanningError, UnreachablePoseError
from coactive.seeding import derive_seed, np_random
from coactive.simulation.joint_planner import PLANNERS
from coactive.simulation.robot import BaxterArm
from coactive.simulation.rotations import axis_angle_quat, pose_to_array
from coactive.simulation.scene import CheckoutScene
from coactive.simulation.tasks import Task
from coactive.simulation.trajectory import Trajectory
from coactive.simulation.world import World, world_for, world_with

ROUTES = ("over", "near", "far")
MAX_ATTEMPTS = 8
"""Attempts per candidate (each with a fresh child seed) before :class:`PlanningError`."""
CHECK_STEP = 0.015
"""Radians: the largest joint step between two configurations checked densely."""
SEGMENT_CHECKS = 2500
"""Validity checks one segment's search may spend before the candidate is redrawn."""
NEAR_X, FAR_X, MAX_Z = 0.42, 0.80, 0.32
"""Limits of the key poses (world x of an around route on the robot's / the far side, item
centre height): the band where Baxter's arm reaches the item upright (see the catalogue)."""


def default_arm(task: Task) -> BaxterArm:
    """The arm of the task's shared :class:`~coactive.simulation.world.World`."""
    return world_for(task).arm


# ---------------------------------------------------------------------------- families
@dataclass(frozen=True)
class Family:
    """The behaviour one candidate is drawn to show."""

    route: str
    """``over`` the objects, around them on the robot's side (``near``), or on the far side,
    towards the person (``far``)."""
    clearance: float
    """Metres between the item's bottom and the tallest thing under the route at its peak."""
    tilt_deg: float
    """Peak tilt of the item in the middle of the motion, degrees (0 = upright)."""
    tilt_axis: float
    """Direction of the horizontal tilt axis, radians from world x."""
    wiggle_amp: float
    """Amplitude of up-and-down bumps on the height, metres (0 = smooth)."""
    wiggle_bumps: int
    """Number of bumps."""
    contorted: bool
    """Whether the arm takes a deliberately unnatural IK branch in the middle."""
    planner: str
    """``RRTConnect`` or ``RRT``."""
    lateral: float = 0.0
    """Extra lateral margin of an around route, metres."""

    def __post_init__(self) -> None:
        if self.route not in ROUTES:
            raise ConfigError(f"route must be one of {ROUTES}, got {self.route!r}")
        if self.planner not in PLANNERS:
            raise ConfigError(f"planner must be one of {PLANNERS}, got {self.planner!r}")
        if not 0.0 <= self.tilt_deg <= 180.0:
            raise ConfigError(f"tilt_deg must be within [0, 180], got {self.tilt_deg}")
        if min(self.clearance, self.wiggle_amp, self.lateral) < 0 or self.wiggle_bumps < 0:
            raise ConfigError("clearance, wiggle_amp, wiggle_bumps and lateral must be >= 0")

    @property
    def high(self) -> bool:
        return self.clearance >= 0.18

    @property
    def name(self) -> str:
        parts = [
            self.route,
            "high" if self.high else "low",
            "tilted" if self.tilt_deg > 10 else "upright",
        ]
        if self.wiggle_amp > 0:
            parts.append("wiggly")
        if self.contorted:
            parts.append("contorted")
        return "-".join(parts)


def draw_family(rng: np.random.Generator) -> Family:
    """Draw a candidate's family: route over / near / far with probabilities 0.4 / 0.3 / 0.3;
    high (18-32 cm clearance) or low (2-8 cm) evenly; tilted (20-90 degrees) with probability
    0.45; ups and downs (5-12 cm, 2-3 bumps) 0.3; a contorted arm 0.25; RRT (else RRTConnect)
    0.3. Every draw comes from ``rng``, in a fixed order."""
    route = ROUTES[int(rng.choice(3, p=[0.4, 0.3, 0.3]))]
    high = rng.random() < 0.5
    clearance = float(rng.uniform(0.18, 0.32) if high else rng.uniform(0.02, 0.08))
    tilted = rng.random() < 0.45
    tilt = float(rng.uniform(20.0, 90.0)) if tilted else 0.0
    axis = float(rng.uniform(0, 2 * np.pi))
    wiggly = rng.random() < 0.3
    amp = float(rng.uniform(0.05, 0.12)) if wiggly else 0.0
    bumps = int(rng.integers(2, 4))
    contorted = rng.random() < 0.25
    planner = "RRT" if rng.random() < 0.3 else "RRTConnect"
    lateral = float(rng.uniform(0.02, 0.08))
    return Family(route, clearance, tilt, axis, amp, bumps, contorted, planner, lateral)


def _plateau(u: np.ndarray, ramp: float = 0.25) -> np.ndarray:
    """0 at both ends, 1 in the middle, smooth ramps of width ``ramp``."""

    def smooth(x):
        x = np.clip(x, 0.0, 1.0)
        return x * x * (3 - 2 * x)

    return smooth(u / ramp) * smooth((1 - u) / ramp)


def key_poses(task: Task, fam: Family, rng: np.random.Generator) -> np.ndarray:
    """(K, 7) item poses strictly between start and goal that realise ``fam``."""
    s = np.asarray(task.start.position)
    g = np.asarray(task.goal.position)
    hh = task.item.shape.half_height
    r_item = (
        float(np.hypot(*task.item.shape.size[:2]) / 2)
        if task.item.shape.kind == "box"
        else task.item.shape.size[0]
    )
    length = float(np.linalg.norm(g - s))
    k = int(np.clip(round(length / 0.09), 6, 10)) + (3 if fam.wiggle_amp > 0 else 0)
    u = np.linspace(0.0, 1.0, k + 2)[1:-1]
    line = s[None, :] + (g - s)[None, :] * u[:, None]
    pl = _plateau(u)
    top = task.counter.top_z
    lo_x, hi_x = s[0], s[0]
    tallest = top
    for o in task.objects:
        ox, _, oz = o.pose.position
        hx = o.shape.size[0] / 2 if o.shape.kind == "box" else o.shape.size[0]
        lo_x, hi_x = min(lo_x, ox - hx), max(hi_x, ox + hx)
        tallest = max(tallest, oz + o.shape.half_height)
    x_off = np.zeros_like(u)
    if fam.route == "over" or not task.objects:
        base_bottom = tallest + fam.clearance
    else:
        # around: low routes skim the counter, high ones clear it by the drawn amount
        base_bottom = top + (fam.clearance if fam.high else rng.uniform(0.03, 0.07))
        if fam.route == "near":
            target_x = max(lo_x - r_item - fam.lateral, NEAR_X)
        else:
            target_x = min(hi_x + r_item + fam.lateral, FAR_X)
        x_off = (target_x - line[:, 0]) * pl
    # the upright item's reach shrinks with height: cap it, but never below the tallest object
    z_centre = max(min(base_bottom + hh, MAX_Z), min(tallest + hh + 0.03, base_bottom + hh))
    z = line[:, 2] + (z_centre - line[:, 2]) * _plateau(u, 0.2)
    if fam.wiggle_amp > 0:
        z = z + fam.wiggle_amp * 0.5 * (1 - np.cos(2 * np.pi * fam.wiggle_bumps * u)) * pl
    pos = np.stack([line[:, 0] + x_off, line[:, 1], np.maximum(z, line[:, 2])], axis=1)
    axis = np.array([np.cos(fam.tilt_axis), np.sin(fam.tilt_axis), 0.0])
    quat = axis_angle_quat(axis, np.deg2rad(fam.tilt_deg) * _plateau(u, 0.35))
    return np.concatenate([pos, quat], axis=1)


# ---------------------------------------------------------------------------- OMPL
def plan_between(
    task: Task,
    q_start: np.ndarray,
    q_goal: np.ndarray,
    rng_seed: int,
    *,
    time_limit: float = 0.5,
    planner: str = "RRTConnect",
    arm: BaxterArm | None = None,
    scene: CheckoutScene | None = None,
) -> np.ndarray:
    """A collision-free joint path (K, 7) from ``q_start`` to ``q_goal`` (its vertices, ends
    included) planned with OMPL. Raises :class:`PlanningError` when either end is in collision
    or nothing is found within ``time_limit`` seconds. ``arm`` and ``scene`` default to the
    task's shared :class:`~coactive.simulation.world.World`."""
    world = world_with(task, arm, scene)
    arm, scene = world.arm, world.scene
    qa = np.asarray(q_start, dtype=np.float64)
    qb = np.asarray(q_goal, dtype=np.float64)
    if qa.shape != (7,) or qb.shape != (7,):
        raise ConfigError(f"q_start and q_goal must be (7,), got {qa.shape} and {qb.shape}")
    for name, q in (("start", qa), ("goal", qb)):
        if np.any(q < arm.lower - 1e-9) or np.any(q > arm.upper + 1e-9):
            raise PlanningError(
                f"task {task.task_id}: the {name} configuration is outside the joint limits"
            )
        if scene.in_collision(q):
            raise PlanningError(
                f"task {task.task_id}: the {name} configuration is in collision: "
                f"{scene.colliding_pairs(q)}"
            )
    return world.planner.plan(qa, qb, rng_seed, time_limit, planner)


def first_collision(scene: CheckoutScene, q: np.ndarray, step: float = CHECK_STEP) -> int | None:
    """Index i of the first waypoint segment (q[i], q[i+1]) in collision when interpolated with
    joint steps of at most ``step`` radians, or None when the whole path is free."""
    q = np.asarray(q, dtype=np.float64)
    if scene.in_collision(q[0]):
        return 0
    for i in range(len(q) - 1):
        n = max(1, int(np.ceil(np.max(np.abs(q[i + 1] - q[i])) / step)))
        for t in np.arange(1, n + 1) / n:
            if scene.in_collision(q[i] + (q[i + 1] - q[i]) * t):
                return i
    return None


def _arc(path: np.ndarray) -> np.ndarray:
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def _corner_segments(path: np.ndarray, s: np.ndarray) -> list[int]:
    """Indices i where the straight motion between the waypoints at arc lengths s[i] and
    s[i+1] along the polyline ``path`` skips one of its interior vertices."""
    inner = _arc(path)[1:-1]
    return [i for i in range(len(s) - 1) if np.any((inner > s[i]) & (inner < s[i + 1]))]


def _resample(path: np.ndarray, n_waypoints: int) -> tuple[np.ndarray, np.ndarray]:
    arc = _arc(path)
    tau = np.linspace(0.0, 1.0, n_waypoints)
    s = (10 * tau**3 - 15 * tau**4 + 6 * tau**5) * arc[-1]
    if arc[-1] <= 0:
        q = np.repeat(path[:1], n_waypoints, axis=0)
    else:
        q = np.stack([np.interp(s, arc, path[:, j]) for j in range(7)], axis=1)
    q[0], q[-1] = path[0], path[-1]
    return q, s


def retime(path: np.ndarray, n_waypoints: int, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Resample a joint path to ``n_waypoints`` equally spaced in time along a minimum-jerk
    profile of its arc length (at rest at both ends). Returns (q (n,7), times (n,))."""
    path = np.asarray(path, dtype=np.float64)
    if path.ndim != 2 or path.shape[1] != 7 or len(path) < 2:
        raise ConfigError(f"a joint path must be (K>=2, 7), got {path.shape}")
    if n_waypoints < 2:
        raise ConfigError(f"n_waypoints must be >= 2, got {n_waypoints}")
    q, _ = _resample(path, n_waypoints)
    return q, np.linspace(0.0, duration, n_waypoints)


def trajectory_from_waypoints(
    task: Task,
    q: np.ndarray,
    times: np.ndarray,
    *,
    arm: BaxterArm | None = None,
    trajectory_id: str | None = None,
    planner: str = "RRTConnect",
    seed: int = 0,
    family: str = "",
    meta: dict | None = None,
) -> Trajectory:
    """A :class:`Trajectory` whose item poses come from forward kinematics of ``q``."""
    arm = arm if arm is not None else world_for(task).arm
    q = np.asarray(q, dtype=np.float64)
    return Trajectory(
        trajectory_id=trajectory_id or f"{task.task_id}/custom",
        task_id=task.task_id,
        arm=task.arm,
        waypoints=q,
        times=np.asarray(times, dtype=np.float64),
        item_poses=arm.item_poses(q, task),
        planner=planner,
        seed=int(seed),
        family=family,
        meta=dict(meta or {}),
    )


# ---------------------------------------------------------------------------- endpoints
def endpoint_configs(task: Task, arm: BaxterArm | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Natural, collision-free joint configurations holding the item at the task's start and
    goal (the same for every candidate: the goal is reached by continuation from the start,
    so both lie on one IK branch): :meth:`World.endpoints
    <coactive.simulation.world.World.endpoints>`. Raises :class:`UnreachablePoseError`."""
    return world_with(task, arm).endpoints()


# ---------------------------------------------------------------------------- sampling
def _contorted_posture(arm: BaxterArm, rng: np.random.Generator) -> np.ndarray:
    """A posture far from the natural one, drawn at random: shoulder swung, upper arm and
    forearm rolled, so that walking towards it in the null space swivels the elbow (in across
    the body, or out and down) while the item keeps its pose."""
    q = arm.natural.copy()
    q[0] += rng.uniform(-1.0, 1.0)  # s0: shoulder swing
    q[1] += rng.uniform(-0.5, 0.8)  # s1: shoulder pitch
    q[2] += rng.choice([-1.0, 1.0]) * rng.uniform(1.2, 2.5)  # e0: upper-arm roll
    q[4] += rng.uniform(-2.0, 2.0)  # w0: forearm roll
    return np.clip(q, arm.lower, arm.upper)


def _blend_pose(a: np.ndarray, b: np.ndarray, w: float) -> np.ndarray:
    """Pose ``w`` of the way from ``a`` to ``b``: positions linearly, orientations by nlerp."""
    pos = a[:3] + w * (b[:3] - a[:3])
    qa, qb = a[3:], b[3:] * (1.0 if np.dot(a[3:], b[3:]) >= 0 else -1.0)
    quat = qa + w * (qb - qa)
    return np.concatenate([pos, quat / np.linalg.norm(quat)])


def _sample_one(
    task: Task,
    world: World,
    q_start: np.ndarray,
    q_goal: np.ndarray,
    seed: int,
    time_limit: float,
) -> tuple[np.ndarray, np.ndarray, Family, dict]:
    arm, scene = world.arm, world.scene
    t0 = time.perf_counter()
    checks0 = scene.n_checks
    rng, _ = np_random(seed)
    fam = draw_family(rng)
    poses = key_poses(task, fam, rng)
    posture = _contorted_posture(arm, rng) if fam.contorted else arm.natural
    chain = [q_start]
    q = q_start
    mid = range(len(poses) // 4, len(poses) - len(poses) // 4)
    skipped = 0
    line = np.linspace(pose_to_array(task.start), pose_to_array(task.goal), len(poses) + 2)[1:-1]
    for k, p in enumerate(poses):
        contort_here = fam.contorted and k in mid
        seeds = [q]
        # the first contorted pose walks far along the null space; later ones keep the pull
        walk = (40 if k == mid.start else 8) if contort_here else 0
        # an unreachable key pose is pulled towards the straight start-goal line (its tilt
        # shrinking with it) and, failing that, left out: the planner joins its neighbours
        for blend in (1.0, 0.6, 0.3):
            target = p if blend == 1.0 else _blend_pose(line[k], p, blend)
            try:
                q = arm.ik(
                    target,
                    task,
                    rng,
                    seeds=seeds,
                    posture=posture if contort_here else arm.natural,
                    restarts=0,
                    scene=scene,
                    iters=60,
                    posture_gain=0.3 if contort_here else 0.05,
                    posture_iters=walk,
                )
            except UnreachablePoseError:
                continue
            chain.append(q)
            break
        else:
            skipped += 1
    if skipped > len(poses) // 2:
        raise UnreachablePoseError(
            f"task {task.task_id}: {skipped} of {len(poses)} key poses of a {fam.name} "
            "candidate are unreachable"
        )
    chain.append(q_goal)
    pieces = [chain[0][None]]
    for k in range(len(chain) - 1):
        # a segment that needs more than SEGMENT_CHECKS usually joins two IK branches that no
        # short motion connects: redrawing the candidate is cheaper than searching on
        left = time_limit - (time.perf_counter() - t0)
        seg = world.planner.plan(
            chain[k],
            chain[k + 1],
            derive_seed(seed, "segment", k),
            left,
            fam.planner,
            max_checks=SEGMENT_CHECKS,
        )
        pieces.append(seg[1:])
    path = np.concatenate(pieces, axis=0)
    length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    duration = float(np.clip(2.0 + length / 1.2, 3.0, 6.0))
    n_wp = int(rng.integers(40, 61))
    wq, arc_s = _resample(path, n_wp)
    times = np.linspace(0.0, duration, n_wp)
    # Every waypoint lies on the planned polyline. A waypoint-to-waypoint motion inside one
    # polyline edge was checked by OMPL's motion validator (0.02 rad steps); one that cuts a
    # corner was not, so it is checked here, densely.
    for i in _corner_segments(path, arc_s):
        if first_collision(scene, wq[i : i + 2]) is not None:
            raise PlanningError(
                f"task {task.task_id}: resampled waypoints {i}-{i + 1} are in collision"
            )
    meta = {
        "planning_time_s": time.perf_counter() - t0,
        "validity_checks": scene.n_checks - checks0,
        "route": fam.route,
        "clearance_m": fam.clearance,
        "tilt_deg": fam.tilt_deg,
        "wiggle_amp_m": fam.wiggle_amp,
        "contorted": fam.contorted,
        "joint_path_length_rad": length,
    }
    return wq, times, fam, meta


def sample_candidates(
    task: Task, n: int, seed: int, *, time_limit: float = 1.0, arm: BaxterArm | None = None
) -> list[Trajectory]:
    """``n`` diverse, collision-free trajectories from ``task.start`` to ``task.goal``.

    Candidate ``i`` is drawn with the child seed ``derive_seed(seed, task_id, i)`` (recorded on
    the trajectory); a candidate that fails (unreachable key pose, no path within
    ``time_limit`` seconds, a dense-check failure) is redrawn with a further child seed, up to
    :data:`MAX_ATTEMPTS` times, after which :class:`PlanningError` names the task.
    """
    if n < 0:
        raise ConfigError(f"n must be >= 0, got {n}")
    if time_limit <= 0:
        raise ConfigError(f"time_limit must be positive seconds, got {time_limit}")
    world = world_with(task, arm)
    arm = world.arm
    q_start, q_goal = world.endpoints()
    out: list[Trajectory] = []
    for i in range(n):
        errors: list[str] = []
        for attempt in range(MAX_ATTEMPTS):
            child = (
                derive_seed(seed, task.task_id, i)
                if attempt == 0
                else derive_seed(seed, task.task_id, i, "retry", attempt)
            )
            try:
                wq, times, fam, meta = _sample_one(task, world, q_start, q_goal, child, time_limit)
            except (PlanningError, UnreachablePoseError) as exc:
                errors.append(str(exc))
                continue
            meta["attempt"] = attempt
            out.append(
                trajectory_from_waypoints(
                    task,
                    wq,
                    times,
                    arm=arm,
                    trajectory_id=f"{task.task_id}/{i:03d}",
                    planner=fam.planner,
                    seed=child,
                    family=fam.name,
                    meta=meta,
                )
            )
            break
        else:
            raise PlanningError(
                f"task {task.task_id}: candidate {i} failed {MAX_ATTEMPTS} times "
                f"(time limit {time_limit:g} s per candidate); last error: {errors[-1]}"
            )
    return out


__all__ = [
    "CHECK_STEP",
    "MAX_ATTEMPTS",
    "PLANNERS",
    "Family",
    "default_arm",
    "draw_family",
    "endpoint_configs",
    "first_collision",
    "key_poses",
    "plan_between",
    "retime",
    "sample_candidates",
    "trajectory_from_waypoints",
]
