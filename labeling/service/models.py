"""The bodies of the labelling service's HTTP API, as pydantic models: what a request may send,
what an answer holds, and every error an operation can answer with.

They are what ``/openapi.json`` documents, and that document is a contract: schemathesis run
over it with every check (``st run URL/openapi.json --checks all --mode all``) finds no answer
it does not describe and no request it allows that the server refuses (tests/labeling/service/
test_openapi.py). Two rules follow from that:

- A request the schema allows is one the server accepts (or answers 401/403/404/409 for):
  a rating of ``2.0`` is the integer 2 (JSON Schema's ``integer`` includes numbers with a zero
  fraction), and a skip names exactly the unit its mode needs (one schema per mode).
- Every status an operation can answer with is listed with its body: 401 on every route, 400
  for a body that is not JSON, and 422 whose ``detail`` is either a sentence (a rule the
  schema cannot state, such as "shown_id must be the top of the ranking") or pydantic's list of
  field errors.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Discriminator, Field, Tag

Id = Annotated[str, Field(min_length=1, max_length=256)]


def _whole_number(value: Any) -> Any:
    """2.0 -> 2: JSON has one number type and JSON Schema's ``integer`` accepts a number with a
    zero fraction, so a client that writes ``2.0`` sent the integer 2. Anything else (3.5,
    "4", true) is left for the strict integer check to refuse."""
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


class RatingIn(BaseModel):
    """A Likert rating of one trajectory."""

    model_config = ConfigDict(extra="forbid")
    trajectory_id: Id
    rating: Annotated[int, Field(strict=True, ge=1, le=5,
                                 description="Likert score 1 (bad) to 5 (good)"),
                      BeforeValidator(_whole_number)]


class RatingOut(BaseModel):
    """A stored rating."""

    label_id: str
    trajectory_id: str
    task_id: str
    labeller: str
    rating: int
    created_at: str = Field(description="ISO 8601, UTC")


class RerankIn(BaseModel):
    """Re-rank feedback: the first trajectory in the ranked list better than the top one."""

    model_config = ConfigDict(extra="forbid")
    task_id: Id
    shown_id: Id = Field(description="The top-ranked trajectory that was shown")
    feedback_id: Id = Field(description="The pick; equal to shown_id when none was better")


class PairwiseIn(BaseModel):
    """A side-by-side judgement: is shown_id better than, worse than or about equal to other_id."""

    model_config = ConfigDict(extra="forbid")
    shown_id: Id
    other_id: Id
    preference: Literal["better", "worse", "equal"]


class EventOut(BaseModel):
    """A stored feedback event (re-rank or pairwise)."""

    event_id: str
    kind: str
    task_id: str
    labeller: str
    shown_id: str
    feedback_id: str
    other_id: str | None
    preference: str | None
    created_at: str = Field(description="ISO 8601, UTC")


# /api/skip: one schema per mode, so that the schema says which ids each mode needs. The ids of
# the other modes stay allowed (and ignored), as they were before the split.
class SkipLikert(BaseModel):
    """Skip a trajectory offered for rating (``mode`` may be left out)."""

    model_config = ConfigDict(extra="forbid", title="SkipLikert")
    mode: Literal["likert"] = "likert"
    trajectory_id: Id
    task_id: Id | None = Field(default=None, description="Ignored in this mode")
    other_id: Id | None = Field(default=None, description="Ignored in this mode")


class SkipRerank(BaseModel):
    """Skip a task offered for re-ranking."""

    model_config = ConfigDict(extra="forbid", title="SkipRerank")
    mode: Literal["rerank"]
    task_id: Id
    trajectory_id: Id | None = Field(default=None, description="Ignored in this mode")
    other_id: Id | None = Field(default=None, description="Ignored in this mode")


class SkipPairwise(BaseModel):
    """Skip a pair offered for comparison."""

    model_config = ConfigDict(extra="forbid", title="SkipPairwise")
    mode: Literal["pairwise"]
    trajectory_id: Id
    other_id: Id
    task_id: Id | None = Field(default=None, description="Ignored in this mode")


def _skip_mode(value: Any) -> str | None:
    if isinstance(value, dict):
        mode = value.get("mode", "likert")
        return mode if isinstance(mode, str) else None
    return getattr(value, "mode", None)


SkipIn = Annotated[
    Annotated[SkipLikert, Tag("likert")] | Annotated[SkipRerank, Tag("rerank")]
    | Annotated[SkipPairwise, Tag("pairwise")],
    Discriminator(_skip_mode, custom_error_type="skip_mode",
                  custom_error_message="mode must be 'likert' (or left out), 'rerank' or "
                                       "'pairwise'"),
]
"""Skip a unit: a trajectory (likert), a task (rerank) or a pair (pairwise)."""


class SkipOut(BaseModel):
    skipped: Literal[True]
    mode: Literal["likert", "rerank", "pairwise"]


class MeOut(BaseModel):
    """Who a token belongs to."""

    name: str
    admin: bool
    can_label: bool = Field(description="False for the --admin-token, which reads statistics")


class ObjectInfo(BaseModel):
    name: str
    attributes: list[str]


class Progress(BaseModel):
    done: int
    total: int
    text: str = Field(description="For people, e.g. '3 of 12 rated'")


class ClipOut(BaseModel):
    trajectory_id: str
    rank: int = Field(description="1-based position in the task's ranking")
    video_url: str = Field(description="A signed /media URL (a <video> cannot send a header)")


class _TaskContext(BaseModel):
    task_id: str
    description: str
    activity: str
    item: str = Field(description="What the robot carries")
    attributes: list[str] = Field(description="The item's attributes (fragile, liquid, ...)")
    objects: list[ObjectInfo] = Field(description="What stands around")
    person_near: bool
    progress: Progress


class NextLikert(_TaskContext):
    mode: Literal["likert"]
    trajectory_id: str
    video_url: str


class NextRerank(_TaskContext):
    mode: Literal["rerank"]
    top: ClipOut
    ranking: list[ClipOut] = Field(description="Best first; the first is the top")


class NextPairwise(_TaskContext):
    mode: Literal["pairwise"]
    left: ClipOut = Field(description="shown_id of the judgement")
    right: ClipOut = Field(description="other_id of the judgement")


NextOut = Annotated[NextLikert | NextRerank | NextPairwise, Field(discriminator="mode")]


Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Quat = Annotated[list[float], Field(min_length=4, max_length=4, description="w, x, y, z")]


class ShapeOut(BaseModel):
    kind: Literal["box", "cylinder", "sphere", "capsule"]
    size: list[float] = Field(description="box: full extents; cylinder: radius, height; "
                                          "sphere: radius; capsule: radius, straight length "
                                          "(cylinders and capsules along local z)")


class PlacedOut(BaseModel):
    name: str
    shape: ShapeOut
    position: Vec3 = Field(description="Centre, world frame, metres")
    orientation: Quat
    color: list[float] = Field(description="RGB in [0, 1], as rendered")


class CounterOut(PlacedOut):
    top_z: float


class ObjectOut(PlacedOut):
    attributes: list[str]


class PersonOut(BaseModel):
    position: Vec3 = Field(description="On the floor between the feet")
    height: float
    parts: list[PlacedOut] = Field(description="legs, torso, head: the capsules the planner "
                                               "keeps clear of")


class ItemOut(BaseModel):
    name: str
    shape: ShapeOut
    attributes: list[str]
    color: list[float]


class PoseOut(BaseModel):
    position: Vec3
    orientation: Quat


class CameraOut(BaseModel):
    position: Vec3
    look_at: Vec3
    fovy_deg: float


class RobotOut(BaseModel):
    urdf: str = Field(description="URL of the browser's URDF (no token needed)")
    arm: Literal["left", "right"]
    joints: list[str] = Field(description="The 7 joints of joint_angles, in order")
    fixed_joints: dict[str, float] = Field(description="Every other joint, held still")


class SceneOut(BaseModel):
    """One trajectory's scene, in coactive's world frame (x forward, y left, z up, metres;
    quaternions w, x, y, z): the world, the item, and per time step the arm and item."""

    trajectory_id: str
    task_id: str
    description: str
    frame: str
    floor_z: float
    counter: CounterOut
    objects: list[ObjectOut]
    person: PersonOut | None
    item: ItemOut
    goal: PoseOut = Field(description="Where the item is put down")
    camera: CameraOut = Field(description="The video's camera")
    robot: RobotOut
    times: list[float] = Field(description="Seconds from the start, one per time step")
    joint_angles: list[list[float]] = Field(description="Per time step, radians (robot.joints)")
    item_positions: list[Vec3]
    item_orientations: list[Quat]


class ErrorOut(BaseModel):
    """Why a request was refused."""

    detail: str


class FieldError(BaseModel):
    """One field that failed validation (pydantic's error shape)."""

    loc: list[str | int]
    msg: str
    type: str
    input: Any = None
    ctx: dict[str, Any] | None = None


class InvalidOut(BaseModel):
    """A request that breaks the schema (a list of field errors) or a rule the schema cannot
    state (a sentence)."""

    detail: str | list[FieldError]


_AUTH_HEADER = {"WWW-Authenticate": {"description": "Bearer", "schema": {"type": "string"}}}
_ERRORS: dict[int, dict[str, Any]] = {
    400: {"model": ErrorOut, "description": "The body is not JSON"},
    401: {"model": ErrorOut, "headers": _AUTH_HEADER,
          "description": "No bearer token, or one this service does not know"},
    403: {"model": ErrorOut, "description": "This token may not do that"},
    404: {"model": ErrorOut, "description": "Unknown trajectory, task or pair"},
    409: {"model": ErrorOut, "description": "Already done by you, or it has its labels"},
    422: {"model": InvalidOut, "description": "The request breaks the schema or a rule"},
    503: {"model": ErrorOut, "description": "Not stored (the dataset could not be written); "
                                            "try again"},
}


def errors(*codes: int, **described: str) -> dict[int | str, dict[str, Any]]:
    """The ``responses`` entries of these error statuses (401 always); ``described`` overrides
    a description, keyed ``e404="..."``."""
    out: dict[int | str, dict[str, Any]] = {}
    for code in sorted({401, *codes}):
        entry = dict(_ERRORS[code])
        if f"e{code}" in described:
            entry["description"] = described[f"e{code}"]
        out[code] = entry
    return out


__all__ = ["CameraOut", "ClipOut", "CounterOut", "ErrorOut", "EventOut", "FieldError", "Id",
           "InvalidOut", "ItemOut", "MeOut", "NextLikert", "NextOut", "NextPairwise",
           "NextRerank", "ObjectInfo", "ObjectOut", "PairwiseIn", "PersonOut", "PlacedOut",
           "PoseOut", "Progress", "Quat", "RatingIn", "RatingOut", "RerankIn", "RobotOut",
           "SceneOut", "ShapeOut", "SkipIn", "SkipLikert", "SkipOut", "SkipPairwise",
           "SkipRerank", "Vec3", "errors"]
