"""The 16 checkout tasks of the paper's section 5.1, and their generalisation variants.

Every task: the item starts on the robot's left of the counter (y ~ +0.45) and is checked out
to the right (y ~ -0.10), with the surrounding objects placed between or near the two so that
candidate paths go over them or around them. Human-centric tasks have a customer standing
across the counter (x ~ 1.3).

``catalogue()`` returns the 16 base tasks; ``catalogue(include_variants=True)`` adds, per base
task, ``~object`` (same environment, different item), ``~env`` (objects rearranged and start
moved, same item) and ``~both``.
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

from coactive.errors import UnknownTaskError
from coactive.simulation.tasks import (
    VARIANT_KINDS,
    Counter,
    Item,
    Person,
    Pose,
    SceneObject,
    Shape,
    Task,
)

# The counter spans x 0.44-0.92 in front of Baxter: clear of its pedestal (which reaches
# x = 0.42 at counter height) and within the band the left arm reaches with the item held
# upright (measured with simulation.robot's IK); the customer stands at its far edge.
COUNTER = Counter(center=(0.68, 0.0, -0.40), size=(0.48, 1.60, 0.50))
TOP = COUNTER.top_z
START_XY = (0.60, 0.52)
GOAL_XY = (0.60, -0.16)
LIFT = 0.02  # items start and end this far above the counter (already lifted / about to land)


def _box(sx: float, sy: float, sz: float) -> Shape:
    return Shape("box", (sx, sy, sz))


def _cyl(r: float, h: float) -> Shape:
    return Shape("cylinder", (r, h))


def _sphere(r: float) -> Shape:
    return Shape("sphere", (r,))


# Items ---------------------------------------------------------------------------------
ITEMS: dict[str, Item] = {
    "cereal box": Item("cereal box", _box(0.06, 0.15, 0.22), (), (0.9, 0.7, 0.1)),
    "tomatoes": Item("tomatoes", _sphere(0.055), ("fragile",), (0.85, 0.15, 0.1)),
    "soda can": Item("soda can", _cyl(0.033, 0.12), ("liquid",), (0.8, 0.1, 0.1)),
    "bread loaf": Item("bread loaf", _box(0.10, 0.20, 0.09), ("fragile",), (0.8, 0.6, 0.3)),
    "cast-iron pot": Item("cast-iron pot", _cyl(0.08, 0.10), ("heavy",), (0.2, 0.2, 0.2)),
    "egg carton": Item("egg carton", _box(0.11, 0.24, 0.07), ("fragile",), (0.9, 0.85, 0.7)),
    "wine glass": Item("wine glass", _cyl(0.04, 0.15), ("fragile", "liquid"), (0.6, 0.1, 0.3)),
    "milk jug": Item("milk jug", _box(0.09, 0.09, 0.21), ("heavy", "liquid"), (0.95, 0.95, 0.95)),
    "flower vase": Item("flower vase", _cyl(0.05, 0.22), ("fragile", "liquid"), (0.3, 0.5, 0.8)),
    "hot coffee": Item("hot coffee", _cyl(0.045, 0.11), ("hot", "liquid"), (0.4, 0.25, 0.1)),
    "canned goods pack": Item(
        "canned goods pack", _box(0.14, 0.14, 0.12), ("heavy",), (0.6, 0.6, 0.7)
    ),
    "knife": Item("knife", _box(0.025, 0.03, 0.24), ("sharp",), (0.75, 0.75, 0.8)),
    "scissors": Item("scissors", _box(0.03, 0.07, 0.18), ("sharp",), (0.2, 0.4, 0.9)),
    "hot soup": Item("hot soup", _cyl(0.06, 0.12), ("hot", "liquid"), (0.8, 0.4, 0.1)),
    "skewers": Item("skewers", _box(0.03, 0.03, 0.25), ("sharp",), (0.7, 0.55, 0.35)),
    "kettle": Item("kettle", _cyl(0.075, 0.18), ("heavy", "hot", "liquid"), (0.7, 0.7, 0.72)),
    # Replacement items for the "~object" variants (same attributes family or a close one).
    "cracker box": Item("cracker box", _box(0.06, 0.14, 0.20), (), (0.9, 0.4, 0.2)),
    "peaches": Item("peaches", _sphere(0.05), ("fragile",), (1.0, 0.6, 0.3)),
    "juice bottle": Item("juice bottle", _cyl(0.035, 0.2), ("liquid",), (1.0, 0.55, 0.0)),
    "watermelon": Item("watermelon", _sphere(0.09), ("heavy",), (0.2, 0.6, 0.2)),
    "light bulbs": Item("light bulbs", _box(0.08, 0.16, 0.10), ("fragile",), (0.95, 0.95, 0.6)),
    "cocktail glass": Item(
        "cocktail glass", _cyl(0.045, 0.13), ("fragile", "liquid"), (0.9, 0.3, 0.6)
    ),
    "sharp cleaver": Item(
        "sharp cleaver", _box(0.02, 0.08, 0.22), ("sharp", "heavy"), (0.6, 0.6, 0.65)
    ),
    "hot teapot": Item(
        "hot teapot", _cyl(0.07, 0.14), ("hot", "liquid", "fragile"), (0.9, 0.9, 0.95)
    ),
}

# Objects on the counter -----------------------------------------------------------------


def _on_counter(x: float, y: float, shape: Shape) -> Pose:
    return Pose((x, y, TOP + shape.half_height))


def _obj(name: str, x: float, y: float, shape: Shape, attrs: tuple[str, ...], color) -> SceneObject:
    return SceneObject(name, shape, _on_counter(x, y, shape), attrs, color)


def laptop(x: float, y: float) -> SceneObject:
    return _obj(
        "laptop", x, y, _box(0.30, 0.24, 0.03), ("electronic", "fragile"), (0.15, 0.15, 0.18)
    )


def vase(x: float, y: float) -> SceneObject:
    return _obj("flower vase", x, y, _cyl(0.05, 0.25), ("fragile", "liquid"), (0.3, 0.5, 0.85))


def egg_carton(x: float, y: float) -> SceneObject:
    return _obj("egg carton", x, y, _box(0.11, 0.24, 0.07), ("fragile",), (0.9, 0.85, 0.7))


def glass_of_water(x: float, y: float) -> SceneObject:
    return _obj("glass of water", x, y, _cyl(0.035, 0.12), ("fragile", "liquid"), (0.7, 0.85, 1.0))


def phone(x: float, y: float) -> SceneObject:
    return _obj("phone", x, y, _box(0.08, 0.15, 0.01), ("electronic",), (0.05, 0.05, 0.05))


def cans(x: float, y: float) -> SceneObject:
    return _obj("stack of cans", x, y, _cyl(0.04, 0.24), ("heavy",), (0.7, 0.2, 0.2))


def bread(x: float, y: float) -> SceneObject:
    return _obj("bread", x, y, _box(0.10, 0.20, 0.09), ("fragile",), (0.8, 0.6, 0.3))


def hot_pan(x: float, y: float) -> SceneObject:
    return _obj("hot pan", x, y, _cyl(0.11, 0.05), ("hot", "heavy"), (0.25, 0.2, 0.2))


def tablet(x: float, y: float) -> SceneObject:
    return _obj("tablet", x, y, _box(0.17, 0.24, 0.01), ("electronic",), (0.1, 0.1, 0.12))


def milk_carton(x: float, y: float) -> SceneObject:
    return _obj("milk carton", x, y, _box(0.08, 0.08, 0.2), ("liquid", "heavy"), (0.95, 0.95, 0.95))


def tomatoes_obj(x: float, y: float) -> SceneObject:
    return _obj("tomatoes", x, y, _sphere(0.055), ("fragile",), (0.85, 0.15, 0.1))


CUSTOMER = Person(position=(1.12, 0.15, -0.93))


def _task(
    task_id: str,
    activity: str,
    description: str,
    item: str,
    objects,
    person=None,
    start_xy=START_XY,
    goal_xy=GOAL_XY,
) -> Task:
    it = ITEMS[item]
    z = TOP + it.shape.half_height + LIFT
    return Task(
        task_id=task_id,
        activity=activity,
        description=description,
        item=it,
        start=Pose((start_xy[0], start_xy[1], z)),
        goal=Pose((goal_xy[0], goal_xy[1], z)),
        objects=tuple(objects),
        person=person,
        counter=COUNTER,
    )


BASE_TASKS: tuple[Task, ...] = (
    # manipulation-centric: the item itself matters
    _task(
        "m01-cereal",
        "manipulation",
        "check out a cereal box past bread and cans",
        "cereal box",
        [bread(0.72, 0.20), cans(0.52, 0.12)],
    ),
    _task(
        "m02-tomatoes",
        "manipulation",
        "check out tomatoes without bumping the cans",
        "tomatoes",
        [
            cans(0.60, 0.18),
            _obj("jar", 0.76, 0.24, _cyl(0.045, 0.14), ("fragile",), (0.8, 0.8, 0.5)),
        ],
    ),
    _task(
        "m03-soda",
        "manipulation",
        "check out a soda can past a phone",
        "soda can",
        [phone(0.60, 0.17), cans(0.78, 0.05)],
    ),
    _task(
        "m04-bread",
        "manipulation",
        "check out a bread loaf past a milk carton",
        "bread loaf",
        [milk_carton(0.60, 0.18), cans(0.49, 0.30)],
    ),
    _task(
        "m05-pot",
        "manipulation",
        "check out a cast-iron pot past an egg carton",
        "cast-iron pot",
        [egg_carton(0.62, 0.18), bread(0.78, 0.04)],
    ),
    # environment-centric: interactions with surrounding objects matter
    _task(
        "e01-eggs",
        "environment",
        "check out an egg carton past a laptop and a glass of water",
        "egg carton",
        [laptop(0.70, 0.18), glass_of_water(0.48, 0.06)],
    ),
    _task(
        "e02-wine",
        "environment",
        "check out a glass of wine past a laptop and a flower vase",
        "wine glass",
        [laptop(0.60, 0.17), vase(0.82, 0.20)],
    ),
    _task(
        "e03-milk",
        "environment",
        "check out a heavy milk jug past a laptop and eggs",
        "milk jug",
        [laptop(0.73, 0.20), egg_carton(0.505, 0.15)],
    ),
    _task(
        "e04-vase",
        "environment",
        "check out a flower vase past a tablet and cans",
        "flower vase",
        [tablet(0.60, 0.18), cans(0.80, 0.10)],
    ),
    _task(
        "e05-coffee",
        "environment",
        "check out a hot coffee past a laptop and bread",
        "hot coffee",
        [laptop(0.60, 0.16), bread(0.84, 0.32)],
    ),
    _task(
        "e06-cans",
        "environment",
        "check out a heavy pack of cans past glasses and eggs",
        "canned goods pack",
        [glass_of_water(0.60, 0.20), egg_carton(0.78, 0.12)],
    ),
    # human-centric: a customer stands across the counter
    _task(
        "h01-knife",
        "human",
        "check out a knife with a customer at the counter",
        "knife",
        [bread(0.60, 0.18)],
        CUSTOMER,
    ),
    _task(
        "h02-scissors",
        "human",
        "check out scissors past tomatoes, customer at the counter",
        "scissors",
        [tomatoes_obj(0.60, 0.18)],
        CUSTOMER,
    ),
    _task(
        "h03-soup",
        "human",
        "check out hot soup past a laptop, customer at the counter",
        "hot soup",
        [laptop(0.62, 0.17)],
        CUSTOMER,
    ),
    _task(
        "h04-skewers",
        "human",
        "check out skewers past a vase, customer at the counter",
        "skewers",
        [vase(0.60, 0.18)],
        CUSTOMER,
    ),
    _task(
        "h05-kettle",
        "human",
        "check out a hot kettle past a phone, customer at the counter",
        "kettle",
        [phone(0.58, 0.18), egg_carton(0.80, 0.05)],
        CUSTOMER,
    ),
)

# For "~object" variants: the item that replaces each base task's item.
OBJECT_SWAP: dict[str, str] = {
    "m01-cereal": "cracker box",
    "m02-tomatoes": "peaches",
    "m03-soda": "juice bottle",
    "m04-bread": "light bulbs",
    "m05-pot": "watermelon",
    "e01-eggs": "tomatoes",  # the paper's own example: an egg carton replaced by tomatoes
    "e02-wine": "cocktail glass",
    "e03-milk": "kettle",
    "e04-vase": "wine glass",
    "e05-coffee": "hot teapot",
    "e06-cans": "cast-iron pot",
    "h01-knife": "sharp cleaver",
    "h02-scissors": "skewers",
    "h03-soup": "hot teapot",
    "h04-skewers": "knife",
    "h05-kettle": "hot soup",
}


def _swap_item(task: Task, item_name: str) -> Task:
    it = ITEMS[item_name]
    dz = it.shape.half_height - task.item.shape.half_height

    def lift(p: Pose) -> Pose:
        return Pose((p.position[0], p.position[1], p.position[2] + dz), p.quaternion)

    return replace(task, item=it, start=lift(task.start), goal=lift(task.goal))


def _footprint(o: SceneObject, x: float, y: float) -> tuple[float, float, float, float]:
    hx = o.shape.size[0] / 2 if o.shape.kind == "box" else o.shape.size[0]
    hy = o.shape.size[1] / 2 if o.shape.kind == "box" else o.shape.size[0]
    return x - hx, x + hx, y - hy, y + hy


# candidate nudges (metres) for a rearranged object, nearest first
_NUDGES = tuple(sorted((round(0.02 * k, 2) for k in range(-12, 13)), key=lambda v: (abs(v), -v)))


def _rearrange(task: Task) -> Task:
    """A new environment: objects mirrored in x about the row the item travels along and moved
    6 cm along it (alternately up and down the path), the start moved 10 cm further from the
    robot. Objects stay on the counter, clear of the start and goal footprints, and 2 cm
    apart; where the plain move breaks that, the nearest free spot is taken."""
    c0 = task.counter.center[0] - task.counter.size[0] / 2
    c1 = task.counter.center[0] + task.counter.size[0] / 2
    sx, sy, sz = task.start.position
    new_start = (sx + 0.10, sy, sz)
    # keep clear of the start and goal footprints of the largest item (half extent 0.12 m)
    placed: list[tuple[float, float, float, float]] = [
        (px - 0.12, px + 0.12, py - 0.12, py + 0.12)
        for px, py in ((new_start[0], new_start[1]), task.goal.position[:2])
    ]
    objs = []
    for k, o in enumerate(task.objects):
        x, y, z = o.pose.position
        hx = _footprint(o, 0.0, 0.0)[1]
        x0 = min(max(1.26 - x, c0 + hx + 0.01), c1 - hx - 0.01)
        y0 = y + (0.06 if k % 2 == 0 else -0.06)
        chosen = None
        for dy in _NUDGES:
            for dx in _NUDGES[:9]:
                fx0, fx1, fy0, fy1 = _footprint(o, x0 + dx, y0 + dy)
                if fx0 < c0 + 0.01 - 1e-9 or fx1 > c1 - 0.01 + 1e-9:
                    continue
                if any(
                    fx0 < b[1] + 0.02
                    and b[0] < fx1 + 0.02
                    and fy0 < b[3] + 0.02
                    and b[2] < fy1 + 0.02
                    for b in placed
                ):
                    continue
                chosen = (x0 + dx, y0 + dy)
                break
            if chosen is not None:
                break
        if chosen is None:  # pragma: no cover - the catalogue test checks every variant
            raise UnknownTaskError(
                f"{task.task_id}: no free spot for {o.name} in the rearranged environment"
            )
        placed.append(_footprint(o, *chosen))
        objs.append(replace(o, pose=Pose((chosen[0], chosen[1], z), o.pose.quaternion)))
    return replace(task, objects=tuple(objs), start=Pose(new_start))


def make_variant(task: Task, kind: str) -> Task:
    """Derive the generalisation variant ``kind`` (``object``, ``env``, ``both``) of a base task."""
    if task.is_variant:
        raise UnknownTaskError(f"{task.task_id} is already a variant; derive from its base task")
    if kind == "object":
        new = _swap_item(task, OBJECT_SWAP[task.task_id])
    elif kind == "env":
        new = _rearrange(task)
    elif kind == "both":
        new = _rearrange(_swap_item(task, OBJECT_SWAP[task.task_id]))
    else:
        raise UnknownTaskError(f"unknown variant kind {kind!r}; known: {list(VARIANT_KINDS)}")
    what = {
        "object": f"with {new.item.name} instead of {task.item.name}",
        "env": "in a rearranged environment",
        "both": f"with {new.item.name}, in a rearranged environment",
    }[kind]
    return replace(
        new,
        task_id=f"{task.task_id}~{kind}",
        variant_of=task.task_id,
        variant_kind=kind,
        description=f"{task.description} ({what})",
    )


@lru_cache(maxsize=2)
def catalogue(include_variants: bool = False) -> tuple[Task, ...]:
    """The base tasks, optionally followed by every variant (base order, then object/env/both)."""
    if not include_variants:
        return BASE_TASKS
    out = list(BASE_TASKS)
    for t in BASE_TASKS:
        out.extend(make_variant(t, k) for k in VARIANT_KINDS)
    return tuple(out)


def get_task(task_id: str) -> Task:
    """Look up a task (or variant) by id; an unknown id raises :class:`UnknownTaskError`."""
    for t in catalogue(include_variants=True):
        if t.task_id == task_id:
            return t
    known = ", ".join(t.task_id for t in BASE_TASKS)
    raise UnknownTaskError(
        f"unknown task id {task_id!r}; base tasks are: {known} "
        f"(variants append ~object, ~env or ~both)"
    )


def select_tasks(spec: str | None) -> tuple[Task, ...]:
    """Resolve a ``--tasks`` value: None or ``base`` (the 16), ``all`` (with variants),
    or a comma-separated list of ids."""
    if spec is None or spec == "base":
        return BASE_TASKS
    if spec == "all":
        return catalogue(include_variants=True)
    ids = [s.strip() for s in spec.split(",") if s.strip()]
    if not ids:
        raise UnknownTaskError("no task ids given")
    return tuple(get_task(i) for i in ids)


__all__ = [
    "BASE_TASKS",
    "ITEMS",
    "OBJECT_SWAP",
    "catalogue",
    "get_task",
    "make_variant",
    "select_tasks",
]
