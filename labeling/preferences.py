"""Hidden preference models s*(x, y) of simulated users.

:class:`ExpertUser` judges a trajectory the way the paper's expert labeller did: from what the
item and the arm actually do in the scene (the item's poses, the objects' attributes and
positions, the person, the arm's joints and, optionally, its forward kinematics). It never reads
phi, and its terms are deliberately nonlinear (hinges at thresholds, maxima over time,
products of attributes and geometry, a spill step), so that it is not a linear function of the
learners' features and the benchmark is not circular. Its geometry is computed here from the
task's primitives, independently of :mod:`coactive.simulation.features`.

Terms (each a non-negative cost, 0 for a perfect trajectory; s* = -sum_g weight_g cost_g):

``person``        a sharp (or hot) item near the person: squared hinge on the closest approach,
                  and speed times proximity (a fast knife near someone is worse);
``tilt``          fragile and liquid items off upright: hinge beyond a tolerance, plus a spill
                  step for liquids past 35 degrees; other items barely care;
``height``        fragile and liquid items carried high above the surface below them;
``heavy_fragile`` a heavy item over a fragile object (coverage times closeness, max over time);
``liquid_electronic`` a liquid (or hot) item over or near an electronic object;
``clearance``     any item skimming any object (hinge on the 3-D gap);
``smooth``        ups and downs of the item's height beyond one lift-and-lower hump, and jerky
                  direction changes;
``arm``           a contorted arm: joints near their limits, wrist spinning, and (with forward
                  kinematics) the elbow dropping below the wrist;
``efficiency``    detours: item path length beyond the straight line.

Activity types weigh the terms differently (environment-centric tasks care most about the
objects, human-centric ones about the person), and named personas (:data:`PERSONAS`) scale
them again, so that simulated users disagree as the paper's five users did.

:class:`LinearUser` is the opposite on purpose: s* = w* . phi over the very phi the learners
see, with w* drawn from a recorded seed, so that TPP's model is realisable and the regret bound
can be checked exactly.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from coactive.errors import ConfigError
from coactive.labeling.base import PreferenceModel, UserCapabilities
from coactive.seeding import np_random
from coactive.simulation.feature_layout import PHI_DIM
from coactive.simulation.tasks import Shape, Task
from coactive.simulation.trajectory import Trajectory

if TYPE_CHECKING:  # pragma: no cover
    from coactive.datasets.candidates import CandidateSet

TERMS: tuple[str, ...] = (
    "person",
    "tilt",
    "height",
    "heavy_fragile",
    "liquid_electronic",
    "clearance",
    "smooth",
    "arm",
    "efficiency",
)
"""The expert's cost terms, in report order."""

ACTIVITY_WEIGHTS: dict[str, dict[str, float]] = {
    "manipulation": {
        "person": 1.0,
        "tilt": 1.2,
        "height": 0.8,
        "heavy_fragile": 0.8,
        "liquid_electronic": 0.8,
        "clearance": 0.6,
        "smooth": 1.2,
        "arm": 0.8,
        "efficiency": 0.5,
    },
    "environment": {
        "person": 1.0,
        "tilt": 1.0,
        "height": 0.8,
        "heavy_fragile": 2.0,
        "liquid_electronic": 2.0,
        "clearance": 1.2,
        "smooth": 0.6,
        "arm": 0.5,
        "efficiency": 0.3,
    },
    "human": {
        "person": 3.0,
        "tilt": 0.8,
        "height": 0.5,
        "heavy_fragile": 1.0,
        "liquid_electronic": 1.0,
        "clearance": 0.8,
        "smooth": 0.8,
        "arm": 0.5,
        "efficiency": 0.3,
    },
}
"""How much each activity type cares about each term, before the persona's scaling."""

# Baxter's arm joint limits (s0 s1 e0 e1 w0 w1 w2), from the URDF; the same for both arms.
JOINT_LOWER = np.array(
    [-1.70167993878, -2.147, -3.05417993878, -0.05, -3.059, -1.57079632679, -3.059]
)
JOINT_UPPER = np.array([1.70167993878, 1.047, 3.05417993878, 2.618, 3.059, 2.094, 3.059])


@dataclass(frozen=True)
class Persona:
    """How one simulated user weighs the expert's terms and where their thresholds lie."""

    name: str
    """Stable name (``default``, ``cautious``, ...), recorded in the labels table."""
    scale: Mapping[str, float] = field(default_factory=dict)
    """Multiplier per term of :data:`TERMS` (missing terms: 1.0)."""
    safe_distance: float = 0.55
    """Metres: a sharp item closer than this to the person is penalised."""
    tilt_tolerance_deg: float = 12.0
    """Degrees off upright a fragile or liquid item may lean for free."""
    surface_height: float = 0.12
    """Metres above the surface below that a fragile item may travel for free."""
    clearance: float = 0.06
    """Metres: any item closer than this to any object is penalised."""

    def __post_init__(self) -> None:
        unknown = sorted(set(self.scale) - set(TERMS))
        if unknown:
            raise ConfigError(f"persona {self.name}: unknown terms {unknown}; known: {list(TERMS)}")
        if any(v < 0 for v in self.scale.values()):
            raise ConfigError(
                f"persona {self.name}: term scales must be >= 0, got {dict(self.scale)}"
            )
        for f in ("safe_distance", "tilt_tolerance_deg", "surface_height", "clearance"):
            if getattr(self, f) <= 0:
                raise ConfigError(f"persona {self.name}: {f} must be > 0, got {getattr(self, f)}")

    def weight(self, activity: str, term: str) -> float:
        return ACTIVITY_WEIGHTS[activity][term] * float(self.scale.get(term, 1.0))


PERSONAS: dict[str, Persona] = {
    p.name: p
    for p in (
        Persona("default"),
        Persona(
            "cautious",
            {
                "person": 2.0,
                "heavy_fragile": 2.0,
                "liquid_electronic": 2.0,
                "clearance": 2.5,
                "efficiency": 0.2,
            },
            safe_distance=0.7,
            clearance=0.10,
        ),
        Persona(
            "efficient",
            {"efficiency": 5.0, "smooth": 0.5, "height": 0.4, "clearance": 0.5},
            safe_distance=0.45,
            surface_height=0.2,
        ),
        Persona("smooth", {"smooth": 4.0, "arm": 2.5, "efficiency": 1.5, "tilt": 0.7}),
        Persona(
            "safety-first",
            {"person": 4.0, "tilt": 2.0, "height": 2.0, "efficiency": 0.0},
            safe_distance=0.8,
            tilt_tolerance_deg=6.0,
            surface_height=0.08,
        ),
        Persona(
            "upright",
            {"tilt": 4.0, "height": 2.5, "arm": 0.5, "person": 0.7},
            tilt_tolerance_deg=4.0,
        ),
    )
}
"""The named personas; ``default`` is the paper's single expert."""


def get_persona(name: str | Persona, search: Sequence[str | Path] = ()) -> Persona:
    """A named persona: built in (:data:`PERSONAS`), else a persona file found in ``search``
    (dataset directories and persona files, :mod:`coactive.labeling.persona_files`)."""
    if isinstance(name, Persona):
        return name
    if name in PERSONAS:
        return PERSONAS[name]
    if search:
        from coactive.labeling.persona_files import find_persona

        found = find_persona(name, search)
        if found is not None:
            return found.persona
    where = f" (nor a persona file in {', '.join(str(s) for s in search)})" if search else ""
    raise ConfigError(f"unknown persona {name!r}{where}; known: {', '.join(PERSONAS)}")


# ----------------------------------------------------------------------------- geometry
def _footprint_radius(shape: Shape) -> float:
    """Radius of the disc that covers the shape seen from above (upright)."""
    if shape.kind == "box":
        return 0.5 * float(np.hypot(shape.size[0], shape.size[1]))
    return float(shape.size[0])


def _tilt(quats: np.ndarray) -> np.ndarray:
    """(N,) angle between the item's local z and world z, radians; quats (N, 4) wxyz."""
    q = quats / np.linalg.norm(quats, axis=1, keepdims=True)
    cos = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def _hinge(x: np.ndarray | float) -> np.ndarray:
    return np.maximum(x, 0.0)


@dataclass(frozen=True)
class _Scene:
    """The task's static geometry, as arrays."""

    centres: np.ndarray  # (K, 3)
    tops: np.ndarray  # (K,)
    radii: np.ndarray  # (K,)
    fragile: np.ndarray  # (K,) bool
    electronic: np.ndarray  # (K,) bool
    counter_top: float
    person_xy: np.ndarray | None
    person_radius: float
    item_half_height: float
    item_radius: float
    attrs: frozenset[str]


def _scene(task: Task) -> _Scene:
    objs = task.objects
    k = len(objs)
    centres = np.array([o.pose.position for o in objs], dtype=np.float64).reshape(k, 3)
    tops = np.array([o.pose.position[2] + o.shape.half_height for o in objs], dtype=np.float64)
    radii = np.array([_footprint_radius(o.shape) for o in objs], dtype=np.float64)
    fragile = np.array(["fragile" in o.attributes for o in objs], dtype=bool)
    electronic = np.array(["electronic" in o.attributes for o in objs], dtype=bool)
    person = task.person
    return _Scene(
        centres=centres,
        tops=tops,
        radii=radii,
        fragile=fragile,
        electronic=electronic,
        counter_top=float(task.counter.top_z),
        person_xy=None if person is None else np.array(person.position[:2], dtype=np.float64),
        person_radius=0.0 if person is None else float(person.radius),
        item_half_height=float(task.item.shape.half_height),
        item_radius=_footprint_radius(task.item.shape),
        attrs=frozenset(task.item.attributes),
    )


def _time_weights(n: int, gamma: float) -> np.ndarray:
    """Myopic weights gamma^(N-1-t), largest (1.0) at the last waypoint."""
    return gamma ** np.arange(n - 1, -1, -1, dtype=np.float64)


class ExpertUser(PreferenceModel):
    """The simulated expert: geometry and attributes, judged directly, per activity type.

    ``use_fk`` adds the elbow-height term from Baxter's forward kinematics (pinocchio, loaded
    once per process); without it the arm term uses joint-limit proximity and wrist spin only.
    ``cs.trajectories`` must be loaded: the expert looks at motion, not at features.
    """

    name = "expert"
    capabilities = UserCapabilities(myopia=True, personas=True, needs_trajectories=True)

    def __init__(self, persona: str | Persona = "default", *, use_fk: bool = True) -> None:
        self.persona = get_persona(persona)
        self.use_fk = bool(use_fk)
        self.name = "expert"

    def __repr__(self) -> str:
        return f"ExpertUser(persona={self.persona.name!r}, use_fk={self.use_fk})"

    @property
    def labeller_id(self) -> str:
        return f"sim:expert:{self.persona.name}"

    def score(self, cs: CandidateSet) -> np.ndarray:
        if cs.trajectories is None:
            raise ConfigError(
                f"task {cs.task_id}: the expert user judges trajectories, load them "
                "(candidate_set(..., with_trajectories=True))"
            )
        return self.score_trajectories(cs.task, cs.trajectories)

    def score_trajectories(
        self,
        task: Task,
        trajectories: Sequence[Trajectory],
        phi: np.ndarray | None = None,
        *,
        time_weights: str | None = None,
        gamma: float = 1.0,
    ) -> np.ndarray:
        del phi, time_weights  # the expert never reads features
        costs = self.costs(task, trajectories, gamma=gamma)
        w = np.array([self.persona.weight(task.activity, t) for t in TERMS])
        return -(costs @ w)

    def costs(
        self, task: Task, trajectories: Sequence[Trajectory], *, gamma: float = 1.0
    ) -> np.ndarray:
        """(m, len(TERMS)) the unweighted cost terms of each trajectory."""
        if not 0.0 < gamma <= 1.0:
            raise ConfigError(f"gamma must be in (0, 1], got {gamma}")
        sc = _scene(task)
        out = np.empty((len(trajectories), len(TERMS)))
        for i, tr in enumerate(trajectories):
            if tr.task_id != task.task_id:
                raise ConfigError(
                    f"trajectory {tr.trajectory_id} is for {tr.task_id}, not {task.task_id}"
                )
            out[i] = self._costs_one(sc, tr, gamma)
        return out

    # The whole judgement of one trajectory.
    def _costs_one(self, sc: _Scene, tr: Trajectory, gamma: float) -> np.ndarray:
        pr = self.persona
        p = tr.item_poses[:, :3]
        n = p.shape[0]
        w = _time_weights(n, gamma)
        wrel = w / w.max()

        def wmean(c: np.ndarray) -> float:
            return float(np.sum(w * c) / np.sum(w))

        def wmax(c: np.ndarray) -> float:
            return float(np.max(wrel * c)) if c.size else 0.0

        dt = np.diff(tr.times)
        step = np.diff(p, axis=0)
        speed = np.concatenate([[0.0], np.linalg.norm(step, axis=1) / dt])
        bottom = p[:, 2] - sc.item_half_height
        attrs = sc.attrs
        fragile, liquid = "fragile" in attrs, "liquid" in attrs
        sharp, hot, heavy = "sharp" in attrs, "hot" in attrs, "heavy" in attrs

        # distances to objects
        k = sc.centres.shape[0]
        if k:
            dxy = np.linalg.norm(p[:, None, :2] - sc.centres[None, :, :2], axis=2)  # (N, K)
            reach = sc.radii[None, :] + sc.item_radius
            coverage = np.clip(1.0 - dxy / reach, 0.0, 1.0)  # 1 right above the centre
            gap_z = bottom[:, None] - sc.tops[None, :]  # item bottom above object top
            gap_xy = _hinge(dxy - reach)
            gap3 = np.sqrt(gap_xy**2 + _hinge(gap_z) ** 2)  # 0 when touching or beside-and-below
            over = coverage > 0
            surface = np.where(over, sc.tops[None, :], -np.inf).max(axis=1)
            surface = np.maximum(surface, sc.counter_top)
        else:
            surface = np.full(n, sc.counter_top)
        above_surface = bottom - surface

        c = dict.fromkeys(TERMS, 0.0)
        # person: sharp items strongly, hot items less, anything a little
        if sc.person_xy is not None:
            dp = _hinge(np.linalg.norm(p[:, :2] - sc.person_xy[None], axis=1) - sc.person_radius)
            danger = 1.0 if sharp else (0.5 if hot else 0.1)
            near = _hinge(pr.safe_distance - dp) / pr.safe_distance  # 0..1
            c["person"] = danger * (4.0 * wmax(near) ** 2 + wmean(near) + 2.0 * wmax(speed * near))
        # tilt: fragile and liquid items; a liquid spills past 35 degrees
        tilt = _tilt(tr.item_poses[:, 3:])
        tol = np.deg2rad(pr.tilt_tolerance_deg)
        if fragile or liquid:
            c["tilt"] = 3.0 * wmean(_hinge(tilt - tol)) + wmax(_hinge(tilt - tol))
            if liquid and wmax((tilt > np.deg2rad(35.0)).astype(float)) > 0.5:
                c["tilt"] += 2.0
        else:
            c["tilt"] = 0.2 * wmax(_hinge(tilt - np.deg2rad(60.0)))
        # height above the surface below, for what would break or spill if dropped
        if fragile or liquid:
            hi = _hinge(above_surface - pr.surface_height)
            c["height"] = 3.0 * wmean(hi) + 2.0 * wmax(_hinge(above_surface - 0.35))
        if k:
            closeness = np.exp(-_hinge(gap_z) / 0.25)
            if heavy and sc.fragile.any():
                c["heavy_fragile"] = 2.0 * wmax((coverage * closeness)[:, sc.fragile].max(axis=1))
            if (liquid or hot) and sc.electronic.any():
                e = sc.electronic
                near_e = np.maximum(coverage[:, e], _hinge(0.3 - gap3[:, e]) / 0.3).max(axis=1)
                c["liquid_electronic"] = (1.0 if liquid else 0.5) * (
                    2.0 * wmax(near_e) + wmean(near_e)
                )
            skim = _hinge(pr.clearance - gap3) / pr.clearance  # (N, K)
            fragile_k = np.where(sc.fragile, 2.0, 1.0)[None, :]
            c["clearance"] = wmax((skim * fragile_k).max(axis=1)) + 5.0 * wmean(
                (gap3 < 1e-3).any(axis=1).astype(float)
            )
        # smoothness: height ups and downs beyond one hump, and direction reversals
        z = p[:, 2]
        dz = np.diff(z)
        hump = 2.0 * (z.max() - max(z[0], z[-1])) + abs(z[-1] - z[0])
        travel = float(np.sum(np.abs(dz)))
        # the excess vertical travel, discounted by where along the path it happens (myopia)
        frac = float(np.sum(np.abs(dz) * wrel[1:])) / travel if travel > 0 else 1.0
        wig = frac * max(travel - hump, 0.0)
        sig = np.sign(dz[np.abs(dz) > 0.004])
        reversals = int(np.sum(sig[1:] != sig[:-1])) if sig.size > 1 else 0
        dirs = step / np.maximum(np.linalg.norm(step, axis=1, keepdims=True), 1e-9)
        moving = np.linalg.norm(step, axis=1) > 0.003
        turn = np.zeros(n)
        if n > 2:
            cosang = np.sum(dirs[1:] * dirs[:-1], axis=1)
            sharp_turn = np.where(moving[1:] & moving[:-1], _hinge(0.5 - cosang), 0.0)  # > 60 deg
            turn[2:] = sharp_turn
        c["smooth"] = (
            5.0 * wig + 0.3 * _hinge(reversals - 1) ** 1.5 + wmax(turn) + wmean(turn) * 3.0
        )
        # arm: joints near their limits, wrist spin, elbow below wrist
        q = tr.waypoints
        u = (q - JOINT_LOWER) / (JOINT_UPPER - JOINT_LOWER)
        margin = np.minimum(u, 1.0 - u).min(axis=1)
        spin = float(np.sum(np.abs(np.diff(q[:, [4, 6]], axis=0))))
        c["arm"] = 2.0 * wmax(_hinge(0.06 - margin) / 0.06) + 0.5 * _hinge(spin - np.pi)
        if self.use_fk:
            fr = _arm(tr.arm).fk(q)
            drop = _hinge(fr.wrist[:, 2] - fr.elbow[:, 2] + 0.03)
            c["arm"] += 3.0 * wmax(drop)
        # efficiency: detour relative to the straight line
        length = float(np.sum(np.linalg.norm(step, axis=1)))
        straight = float(np.linalg.norm(p[-1] - p[0]))
        c["efficiency"] = (
            _hinge(length / max(straight, 0.05) - 1.2) * 0.5
            + 0.1 * tr.duration / max(straight, 0.05) / 20.0
        )
        return np.array([c[t] for t in TERMS])


@lru_cache(maxsize=2)
def _arm(side: str):
    from coactive.simulation.robot import BaxterArm

    return BaxterArm(side)


class LinearUser(PreferenceModel):
    """s* = w* . phi: realisable by TPP, for checking the regret bound exactly.

    ``w``: the hidden weights (219,), or None to draw them from ``seed`` (a standard normal
    vector scaled to unit norm, so ``norm_w_ == 1``). The seed is recorded in ``seed_``.
    """

    name = "linear"
    capabilities = UserCapabilities(realisable=True, seeded=True)

    def __init__(self, w: np.ndarray | None = None, seed: int | None = 0) -> None:
        if w is None:
            gen, used = np_random(seed)
            v = gen.standard_normal(PHI_DIM)
            w = v / np.linalg.norm(v)
            self.seed_: int | None = used
        else:
            w = np.asarray(w, dtype=np.float64)
            if w.shape != (PHI_DIM,):
                raise ConfigError(f"w must be ({PHI_DIM},), got {w.shape}")
            if not np.all(np.isfinite(w)):
                raise ConfigError("w holds NaN or inf")
            self.seed_ = None
        self.w_ = np.array(w, dtype=np.float64)
        self.w_.setflags(write=False)
        self.norm_w_ = float(np.linalg.norm(self.w_))

    def __repr__(self) -> str:
        return f"LinearUser(seed={self.seed_}, norm_w={self.norm_w_:.3g})"

    @property
    def labeller_id(self) -> str:
        return "sim:linear:given" if self.seed_ is None else f"sim:linear:seed{self.seed_}"

    def score(self, cs: CandidateSet) -> np.ndarray:
        return cs.phi @ self.w_

    def score_trajectories(
        self,
        task: Task,
        trajectories: Sequence[Trajectory],
        phi: np.ndarray | None = None,
        *,
        time_weights: str | None = None,
        gamma: float = 1.0,
    ) -> np.ndarray:
        if gamma != 1.0:
            raise ConfigError("the linear user scores whole trajectories only (no myopia)")
        if phi is None:
            from coactive.simulation.features import featurize

            phi = featurize(task, list(trajectories)).phi
        phi = np.asarray(phi, dtype=np.float64)
        if phi.shape != (len(trajectories), PHI_DIM):
            raise ConfigError(f"phi must be ({len(trajectories)}, {PHI_DIM}), got {phi.shape}")
        return phi @ self.w_


def make_user(
    kind: str, *, persona: str = "default", seed: int | None = 0, use_fk: bool = True
) -> PreferenceModel:
    """``expert`` (with ``persona``) or ``linear`` (w* from ``seed``)."""
    if kind == "expert":
        return ExpertUser(persona, use_fk=use_fk)
    if kind == "linear":
        return LinearUser(seed=seed)
    raise ConfigError(f"user must be 'expert' or 'linear', got {kind!r}")


__all__ = [
    "ACTIVITY_WEIGHTS",
    "PERSONAS",
    "TERMS",
    "ExpertUser",
    "LinearUser",
    "Persona",
    "get_persona",
    "make_user",
]
