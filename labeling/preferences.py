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
``efficiency``    detours: item path length beyond the straight line;
``overhead``      (opt-in) any item carried over the other goods on the counter, whatever they
                  are (coverage times closeness, max and mean over time);
``berth``         (opt-in) the time the item spends within the persona's clearance of any object
                  (a mean over time, where ``clearance`` takes the closest moment).

Activity types weigh the terms differently (environment-centric tasks care most about the
objects, human-centric ones about the person), and named personas (:data:`PERSONAS`) scale
them again and move their thresholds, so that simulated users disagree as the paper's five
users did. The ``default`` persona is the paper's single expert; the five others
(:data:`USER_STUDY`) are people with conflicting, plausible priorities, each described in words
(:attr:`Persona.description`). Opt-in terms (:data:`OPT_IN_TERMS`) weigh 0 unless a persona
scales them, so adding one never changes an existing persona's judgement.

:class:`LinearUser` is the opposite on purpose: s* = w* . phi over the very phi the learners
see, with w* drawn from a recorded seed, so that TPP's model is realisable and the regret bound
can be checked exactly.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from coactive.errors import ConfigError
from coactive.labeling.base import PreferenceModel, UserCapabilities
from coactive.seeding import np_random
from coactive.simulation.feature_layout import PHI_DIM
from coactive.simulation.features import featurize
from coactive.simulation.robot import BaxterArm
from coactive.simulation.rotations import tilt as _tilt
from coactive.simulation.tasks import Shape, Task
from coactive.simulation.trajectory import Trajectory
from coactive.simulation.world import world_for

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
    "overhead",
    "berth",
)
"""The expert's cost terms, in report order."""

OPT_IN_TERMS: frozenset[str] = frozenset({"overhead", "berth"})
"""Terms that weigh 0 for a persona that does not scale them (the default expert ignores them)."""
_BASE = len(TERMS) - len(OPT_IN_TERMS)  # the opt-in terms come last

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
        "overhead": 0.8,
        "berth": 0.6,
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
        "overhead": 1.2,
        "berth": 1.2,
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
        "overhead": 1.0,
        "berth": 0.8,
    },
}
"""How much each activity type cares about each term, before the persona's scaling."""

@dataclass(frozen=True)
class Persona:
    """How one simulated user weighs the expert's terms and where their thresholds lie.

    The defaults are the paper's single expert (the ``default`` persona); every other persona
    says in :attr:`description` who they are and why they judge as they do."""

    name: str
    """Stable name (``default``, ``cautious``, ...), recorded in the labels table."""
    scale: Mapping[str, float] = field(default_factory=dict)
    """Multiplier per term of :data:`TERMS` (missing terms: 1.0; missing opt-in terms,
    :data:`OPT_IN_TERMS`: 0.0)."""
    safe_distance: float = 0.55
    """Metres: a sharp item closer than this to the person is penalised."""
    tilt_tolerance_deg: float = 12.0
    """Degrees off upright a fragile or liquid item may lean for free."""
    surface_height: float = 0.12
    """Metres above the surface below that a fragile item may travel for free."""
    clearance: float = 0.06
    """Metres: any item closer than this to any object is penalised."""
    description: str = ""
    """Who this user is and what they care about, in words (printed by the reports)."""
    detour_tolerance: float = 1.2
    """Item path length, as a multiple of the straight start-goal line, that is not yet a
    detour (the ``efficiency`` hinge; >= 1)."""
    level_everything: bool = False
    """Judge every item's tilt as if it were fragile (a user who carries a box of cereal like
    a full glass); False: only fragile and liquid items (others only past 60 degrees)."""
    low_everything: bool = False
    """Judge every item's height above the surface below as if it were fragile (a user who
    wants anything that might slip to fall short); False: only fragile and liquid items."""
    spill_cost: float = 2.0
    """The step added to the ``tilt`` cost when a liquid passes 35 degrees (it spills)."""
    plain_item_danger: float = 0.1
    """How much an item that is neither sharp (1.0) nor hot (0.5) counts near the person, in
    [0, 1]."""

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
        if not self.detour_tolerance >= 1.0:
            raise ConfigError(
                f"persona {self.name}: detour_tolerance must be >= 1 (a multiple of the "
                f"straight line), got {self.detour_tolerance}"
            )
        if not self.spill_cost >= 0:
            raise ConfigError(
                f"persona {self.name}: spill_cost must be >= 0, got {self.spill_cost}"
            )
        if not 0.0 <= self.plain_item_danger <= 1.0:
            raise ConfigError(
                f"persona {self.name}: plain_item_danger must be in [0, 1], "
                f"got {self.plain_item_danger}"
            )

    def weight(self, activity: str, term: str) -> float:
        default = 0.0 if term in OPT_IN_TERMS else 1.0
        return ACTIVITY_WEIGHTS[activity][term] * float(self.scale.get(term, default))


PERSONAS: dict[str, Persona] = {
    p.name: p
    for p in (
        Persona(
            "default",
            description=(
                "The paper's expert labeller: keeps sharp items away from the person, fragile "
                "and liquid items upright and low, heavy items off fragile ones and liquids off "
                "electronics, the motion smooth and the arm natural; detours matter little."
            ),
        ),
        # The five user-study personas. Each has one or two concerns that dominate and that
        # conflict with another persona's on these tasks (high vs low, over the goods vs round
        # them, short vs wide berth, level vs anything else); each still minds the disasters
        # everyone minds (a collision, a knife at the customer, a spill), through the terms it
        # keeps at a smaller weight.
        Persona(
            "cautious",
            {
                "clearance": 3.0,
                "berth": 3.0,
                "person": 1.5,
                "heavy_fragile": 1.5,
                "liquid_electronic": 1.5,
                "tilt": 0.5,
                "height": 0.0,
                "smooth": 0.5,
                "arm": 0.5,
                "efficiency": 0.0,
            },
            clearance=0.20,
            safe_distance=0.7,
            plain_item_danger=0.5,
            spill_cost=6.0,
            description=(
                "Nervous about bumps: wants the item to keep about 20 cm of air from everything "
                "on the counter for as much of the motion as it can, so lifts it high over the "
                "goods, and keeps any item, not only a blade, 70 cm from the customer; a long "
                "or slow way round is fine, and a liquid may lean as long as it does not spill."
            ),
        ),
        Persona(
            "efficient",
            {
                "efficiency": 25.0,
                "tilt": 0.5,
                "height": 0.0,
                "heavy_fragile": 0.5,
                "liquid_electronic": 0.5,
                "clearance": 0.3,
                "smooth": 0.0,
                "arm": 0.3,
            },
            detour_tolerance=1.0,
            safe_distance=0.3,
            clearance=0.02,
            description=(
                "In a hurry, like a cashier with a queue: wants the shortest, most direct "
                "path, every centimetre beyond the straight line counting; low and close past "
                "other things is fine as long as nothing is touched, a blade stays 30 cm from "
                "the customer and nothing spills; bumps and a busy arm hardly matter."
            ),
        ),
        Persona(
            "smooth",
            {
                "smooth": 3.0,
                "arm": 3.0,
                "tilt": 0.2,
                "height": 0.3,
                "person": 0.5,
                "clearance": 0.5,
                "heavy_fragile": 0.5,
                "liquid_electronic": 0.5,
                "efficiency": 0.0,
            },
            description=(
                "Watches the robot rather than the groceries: wants fluid motion without ups "
                "and downs or sharp turns, and a natural, relaxed arm (elbow above the wrist, "
                "the wrist not winding, joints away from their limits); route, height and path "
                "length matter little."
            ),
        ),
        Persona(
            "safety-first",
            {
                "person": 3.0,
                "overhead": 3.0,
                "height": 6.0,
                "heavy_fragile": 2.0,
                "liquid_electronic": 2.0,
                "tilt": 0.7,
                "smooth": 0.5,
                "arm": 0.5,
                "efficiency": 0.0,
            },
            safe_distance=0.9,
            plain_item_danger=0.6,
            low_everything=True,
            surface_height=0.05,
            description=(
                "Thinks about what could go wrong: keeps whatever is carried on the robot's "
                "side, 90 cm from the customer whatever it is, never over the other goods (a "
                "dropped item would land on them) and low over the surface below so that a drop "
                "falls short; accepts detours, and some tilt, to get that."
            ),
        ),
        Persona(
            "upright",
            {
                "tilt": 2.5,
                "height": 0.0,
                "clearance": 0.5,
                "person": 0.5,
                "smooth": 0.1,
                "arm": 0.2,
            },
            level_everything=True,
            tilt_tolerance_deg=3.0,
            clearance=0.04,
            description=(
                "Keeps things level: every item, a cereal box as much as a wine glass, should "
                "stay within a few degrees of upright all the way, as a person carrying a tray "
                "would; route, height, path length and the arm hardly matter."
            ),
        ),
    )
}
"""The named personas; ``default`` is the paper's single expert."""

USER_STUDY: tuple[str, ...] = ("cautious", "efficient", "smooth", "safety-first", "upright")
"""The five personas that stand in for the paper's five users (the user-study preset's)."""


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

    The arm term reads the joint limits of Baxter's model (pinocchio, loaded once per process,
    the task's :func:`~coactive.simulation.world.world_for` arm); ``use_fk`` adds the
    elbow-height term from its forward kinematics, without which the arm term uses joint-limit
    proximity and wrist spin only.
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
        # The base terms alone, as before the opt-in terms existed, so that a persona that opts
        # into none (the paper's expert) scores bit for bit as it always has.
        s = -(costs[:, :_BASE] @ w[:_BASE])
        if np.any(w[_BASE:]):
            s = s - costs[:, _BASE:] @ w[_BASE:]
        return s

    def costs(
        self, task: Task, trajectories: Sequence[Trajectory], *, gamma: float = 1.0
    ) -> np.ndarray:
        """(m, len(TERMS)) the unweighted cost terms of each trajectory."""
        if not 0.0 < gamma <= 1.0:
            raise ConfigError(f"gamma must be in (0, 1], got {gamma}")
        sc = _scene(task)
        arm = world_for(task).arm
        out = np.empty((len(trajectories), len(TERMS)))
        for i, tr in enumerate(trajectories):
            if tr.task_id != task.task_id or tr.arm != task.arm:
                raise ConfigError(
                    f"trajectory {tr.trajectory_id} is for {tr.task_id} with the {tr.arm} arm, "
                    f"not {task.task_id} with the {task.arm} arm"
                )
            out[i] = self._costs_one(sc, tr, gamma, arm)
        return out

    # The whole judgement of one trajectory.
    def _costs_one(self, sc: _Scene, tr: Trajectory, gamma: float, arm: BaxterArm) -> np.ndarray:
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
            danger = 1.0 if sharp else (max(0.5, pr.plain_item_danger) if hot
                                        else pr.plain_item_danger)
            near = _hinge(pr.safe_distance - dp) / pr.safe_distance  # 0..1
            c["person"] = danger * (4.0 * wmax(near) ** 2 + wmean(near) + 2.0 * wmax(speed * near))
        # tilt: fragile and liquid items; a liquid spills past 35 degrees
        tilt = _tilt(tr.item_poses[:, 3:])
        tol = np.deg2rad(pr.tilt_tolerance_deg)
        if fragile or liquid or pr.level_everything:
            c["tilt"] = 3.0 * wmean(_hinge(tilt - tol)) + wmax(_hinge(tilt - tol))
            if liquid and wmax((tilt > np.deg2rad(35.0)).astype(float)) > 0.5:
                c["tilt"] += pr.spill_cost
        else:
            c["tilt"] = 0.2 * wmax(_hinge(tilt - np.deg2rad(60.0)))
        # height above the surface below, for what would break or spill if dropped
        if fragile or liquid or pr.low_everything:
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
            # overhead: the item's centre above the other goods (where a dropped item lands),
            # however high, fragile ones counting double
            above = np.clip(1.0 - dxy / sc.radii[None, :], 0.0, 1.0) * (gap_z > -0.01)
            under = (np.sqrt(above) * fragile_k).max(axis=1)
            c["overhead"] = wmax(under) + 3.0 * wmean(under)
            # berth: how long the item spends within the persona's clearance of anything (the
            # clearance term above only sees the closest moment)
            c["berth"] = 3.0 * wmean((skim * fragile_k).max(axis=1))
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
        u = (q - arm.lower) / (arm.upper - arm.lower)
        margin = np.minimum(u, 1.0 - u).min(axis=1)
        spin = float(np.sum(np.abs(np.diff(q[:, [4, 6]], axis=0))))
        c["arm"] = 2.0 * wmax(_hinge(0.06 - margin) / 0.06) + 0.5 * _hinge(spin - np.pi)
        if self.use_fk:
            fr = arm.fk(q)
            drop = _hinge(fr.wrist[:, 2] - fr.elbow[:, 2] + 0.03)
            c["arm"] += 3.0 * wmax(drop)
        # efficiency: detour relative to the straight line
        length = float(np.sum(np.linalg.norm(step, axis=1)))
        straight = float(np.linalg.norm(p[-1] - p[0]))
        c["efficiency"] = (
            _hinge(length / max(straight, 0.05) - pr.detour_tolerance) * 0.5
            + 0.1 * tr.duration / max(straight, 0.05) / 20.0
        )
        return np.array([c[t] for t in TERMS])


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
    "OPT_IN_TERMS",
    "PERSONAS",
    "TERMS",
    "USER_STUDY",
    "ExpertUser",
    "LinearUser",
    "Persona",
    "get_persona",
    "make_user",
]
