"""The labelling service's FastAPI application: the page and the HTTP API it uses.

The API is a contract (scripts call it too); every call carries ``Authorization: Bearer
TOKEN`` and labels are attributed to the token's labeller, never to anything the client says.

- ``GET /api/me``: who the token belongs to.
- ``GET /api/next?mode=likert|rerank|pairwise``: the next unit of work for this labeller
  (leased to them), or 204 when nothing is left for them.
- ``POST /api/ratings`` ``{"trajectory_id", "rating": 1..5}``: 201 with the stored label once
  it is durable. A small fraction of what ``/api/next?mode=likert`` hands out is, unannounced,
  a trajectory the labeller already rated (``--repeat-fraction``); its rating is stored with
  ``repeat`` true (test-retest agreement) and counts nowhere else.
- ``POST /api/rerank`` ``{"task_id", "shown_id", "feedback_id"}``: the first trajectory of the
  ranking the labeller found better than the top one (``feedback_id == shown_id``: none was).
- ``POST /api/pairwise`` ``{"shown_id", "other_id", "preference": better|worse|equal}``:
  whether ``shown_id`` is better than, worse than or about equal to ``other_id``.
- ``POST /api/skip`` ``{"mode": "likert" (the default), "trajectory_id"}``, ``{"mode": "rerank",
  "task_id"}`` or ``{"mode": "pairwise", "trajectory_id", "other_id"}``: do not offer this unit
  to me again.
- ``GET /api/stats``: admin only; counts per labeller and source, progress, agreement.
- ``GET /api/scene?trajectory_id=...``: one trajectory's scene for the 3D view
  (:mod:`.scene`): the world, the video's camera, and per time step the arm's joint angles and
  the item's pose. ``GET /robot/baxter.urdf`` and ``/robot/meshes/NAME``: Baxter's decimated
  model for the browser (public, no token; only the files the URDF names).
- ``GET /media/{path}?sig=...``: the videos. A ``<video>`` element cannot send a header, so
  the API hands out URLs signed with a per-process secret; the path is also resolved and must
  stay inside the dataset directory (no ``..``, no absolute paths, no symlinks out).

Bad input gets a 4xx whose ``detail`` says what was wrong, and changes nothing. Every status an
operation answers with is in ``/openapi.json`` with its body (:mod:`.models`).
"""



import gc
import hashlib
import hmac
import itertools
import json
import os
import secrets
import time
from collections.abc import Callable
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Annotated, Any, Literal
from urllib.parse import quote

import pyarrow.compute as pc
from fastapi import Depends, FastAPI, HTTPException, Query, Request
from fastapi.responses import FileResponse, JSONResponse, Response
from fastapi.security import HTTPBearer
from fastapi.staticfiles import StaticFiles

from coactive.errors import CoactiveError, ConfigError, DatasetError, UnknownTaskError
from coactive.labeling.service.agreement import label_stats
from coactive.labeling.service.assign import Assigner, AssignmentError, Repeats
from coactive.labeling.service.auth import Labeller, Registry
from coactive.labeling.service.catalog import Catalog
from coactive.labeling.service.models import (
    EventOut,
    MeOut,
    NextOut,
    PairwiseIn,
    RatingIn,
    RatingOut,
    RerankIn,
    SceneOut,
    SkipIn,
    SkipLikert,
    SkipOut,
    SkipRerank,
    errors,
)
from coactive.labeling.service.scene import (
    MESH_URL,
    ROBOT_URL,
    RobotModels,
    TrajectoryCache,
    scene_description,
)
from coactive.labeling.service.store import LabelStore, iso, utc_now_us

STATIC_DIR = Path(__file__).parent / "static"


@dataclass
class Service:
    """Everything a request handler needs."""

    dataset_dir: Path
    catalog: Catalog
    registry: Registry
    store: LabelStore
    likert: Assigner
    rerank: Assigner
    pairwise: Assigner
    pair_of: dict[frozenset, tuple[str, str]]
    robot: RobotModels
    trajectories: TrajectoryCache
    repeats: Repeats = field(default_factory=lambda: Repeats(0.0))
    secret: bytes = field(default_factory=lambda: secrets.token_bytes(32))
    id_prefix: str = field(default_factory=lambda: secrets.token_hex(8))
    counter: itertools.count = field(default_factory=itertools.count)

    def new_id(self) -> str:
        """A new label / event id: this process's random prefix and a counter (cheaper than a
        uuid4 per request, which reads the system's random source each time)."""
        return f"h-{self.id_prefix}-{next(self.counter):09d}"

    def sign(self, path: str) -> str:
        return hmac.new(self.secret, path.encode(), hashlib.sha256).hexdigest()[:32]

    def video_url(self, trajectory_id: str) -> str:
        path = self.catalog.by_id[trajectory_id].video_path
        return f"/media/{quote(path)}?sig={self.sign(path)}"

    def clip_json(self, trajectory_id: str) -> dict[str, Any]:
        c = self.catalog.by_id[trajectory_id]
        return {"trajectory_id": c.trajectory_id, "rank": c.rank + 1,
                "video_url": self.video_url(c.trajectory_id)}

    def load_history(self) -> None:
        """Tell the assigners what earlier runs stored (human rows only)."""
        labels = self.store.read("labels")
        labels = labels.filter(pc.equal(labels.column("source"), "human"))
        for lab, tid, again in zip(labels.column("labeller").to_pylist(),
                                   labels.column("trajectory_id").to_pylist(),
                                   labels.column("repeat").to_pylist(), strict=True):
            if again:
                self.repeats.record_repeat(lab, tid)
            else:
                self.likert.record(lab, tid)
                self.repeats.record_rating(lab, tid)
        fb = self.store.read("feedback")
        fb = fb.filter(pc.equal(fb.column("source"), "human"))
        for lab, kind, task, shown, other in zip(
            *(fb.column(c).to_pylist() for c in ("labeller", "kind", "task_id", "shown_id",
                                                 "other_id")), strict=True,
        ):
            if kind == "rerank":
                self.rerank.record(lab, task)
            elif kind == "pairwise" and other is not None:
                pair = self.pair_of.get(frozenset((shown, other)))
                if pair is not None:
                    self.pairwise.record(lab, pair)


def _fail(status: int, detail: str) -> HTTPException:
    return HTTPException(status_code=status, detail=detail)


def create_app(
    dataset_dir: str | os.PathLike[str],
    *,
    ratings_per_trajectory: int = 3,
    admin_token: str | None = None,
    lease_seconds: float = 600.0,
    flush_rows: int = 5000,
    flush_interval_s: float = 5.0,
    compact_parts: int = 32,
    robot_urdf: str | os.PathLike[str] | None = None,
    clock: Callable[[], float] = time.monotonic,
    repeat_fraction: float = 0.0,
    repeat_seed: int | None = None,
) -> FastAPI:
    """The service for the dataset in ``dataset_dir``. ``ratings_per_trajectory`` is the
    number of distinct labellers wanted per unit (trajectory, task or pair);
    ``repeat_fraction`` of the Likert units handed out are unannounced repeats (``coactive label
    serve`` asks for 0.05). The label store opens (replaying what a crash left) when the app
    starts, before it serves requests. ``robot_urdf`` is the render-only URDF the 3D scene
    shows (default: coactive's decimated :func:`~coactive.simulation.meshes.visual_urdf`, built
    on first request). ``clock`` (seconds, monotonic) times the assignment leases; tests pass a
    fake one."""
    dataset_dir = Path(dataset_dir)
    if ratings_per_trajectory < 1:
        raise ConfigError(f"ratings per trajectory must be >= 1, got {ratings_per_trajectory}")
    catalog = Catalog.from_dataset(dataset_dir)
    pairs = catalog.pairs()
    svc = Service(
        dataset_dir=dataset_dir,
        catalog=catalog,
        registry=Registry(dataset_dir, admin_token=admin_token),
        store=LabelStore(dataset_dir, flush_rows=flush_rows, flush_interval_s=flush_interval_s,
                         compact_parts=compact_parts),
        likert=Assigner(catalog.trajectory_ids(), ratings_per_trajectory,
                        lease_seconds=lease_seconds, clock=clock),
        rerank=Assigner([t for t, c in catalog.tasks.items() if len(c) >= 2],
                        ratings_per_trajectory, lease_seconds=lease_seconds, clock=clock),
        pairwise=Assigner(pairs, ratings_per_trajectory, lease_seconds=lease_seconds,
                          clock=clock),
        pair_of={frozenset(p): p for p in pairs},
        robot=RobotModels(None if robot_urdf is None else Path(robot_urdf)),
        trajectories=TrajectoryCache(dataset_dir),
        repeats=Repeats(repeat_fraction, seed=repeat_seed),
    )

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        svc.store.open()
        svc.load_history()
        # Everything loaded so far lives as long as the server: keep the cyclic garbage
        # collector from walking it again and again (its full passes showed up as p99 stalls).
        gc.collect()
        gc.freeze()
        try:
            yield
        finally:
            svc.store.close()

    app = FastAPI(
        title="coactive labelling service",
        version="1",
        description=__doc__,
        lifespan=lifespan,
    )
    app.state.service = svc
    # One dependency per endpoint (a HTTPBearer subclass, so the OpenAPI schema still
    # declares the bearer scheme): FastAPI's dependency solving costs per level, per request.
    class TokenAuth(HTTPBearer):
        def __init__(self, role: Literal["any", "label", "admin"]):
            super().__init__(auto_error=False, scheme_name="bearer",
                             description="A labeller token from `coactive labellers add`")
            self.role = role

        async def __call__(self, request: Request) -> Labeller:  # type: ignore[override]
            scheme, _, token = (request.headers.get("authorization") or "").partition(" ")
            token = token.strip()
            if scheme.lower() != "bearer" or not token:
                raise HTTPException(401, "missing 'Authorization: Bearer TOKEN' header",
                                    headers={"WWW-Authenticate": "Bearer"})
            lab = svc.registry.authenticate(token)
            if lab is None:
                raise HTTPException(401, "unknown token: ask for one with "
                                         "`coactive labellers add`",
                                    headers={"WWW-Authenticate": "Bearer"})
            if self.role == "label" and not lab.can_label:
                raise _fail(403, "the --admin-token reads statistics only; "
                                 "label with a labeller token")
            if self.role == "admin" and not lab.admin:
                raise _fail(403, f"labeller {lab.name!r} is not an admin; "
                                 "/api/stats needs an admin token")
            return lab

    who, labeller, admin = TokenAuth("any"), TokenAuth("label"), TokenAuth("admin")

    def clip(tid: str) -> Any:
        c = svc.catalog.by_id.get(tid)
        if c is None:
            raise _fail(404, f"unknown trajectory {tid!r}: it has no render in this dataset")
        return c

    def progress(a: Assigner, name: str, verb: str) -> dict[str, Any]:
        p = a.progress(name)
        return {"done": p.done, "total": p.total, "text": f"{p.done} of {p.total} {verb}"}

    @app.get("/", include_in_schema=False)
    def page() -> FileResponse:
        return FileResponse(STATIC_DIR / "index.html", media_type="text/html")

    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")

    @app.get("/api/me", response_model=MeOut, responses=errors())
    async def me(lab: Annotated[Labeller, Depends(who)]) -> dict[str, Any]:
        """Who this token belongs to."""
        return {"name": lab.name, "admin": lab.admin, "can_label": lab.can_label}

    @app.get("/api/next", response_model=None,
             responses={200: {"model": NextOut, "description": "The unit, leased to you"},
                        204: {"description": "Nothing is left for this labeller"},
                        **errors(403, 422)})
    async def next_unit(
        lab: Annotated[Labeller, Depends(labeller)],
        mode: Literal["likert", "rerank", "pairwise"] = "likert",
    ) -> Any:
        """The next trajectory (likert), task with its ranking (rerank) or pair (pairwise)."""
        if mode == "likert":
            tid = svc.likert.next_for(lab.name)
            if tid is None:
                return Response(status_code=204)
            tid = svc.repeats.choose(lab.name, tid) or tid  # unannounced: the same answer
            c = svc.catalog.by_id[tid]
            # JSONResponse directly: plain JSON types already, no encoder pass needed
            return JSONResponse({"mode": mode, **svc.catalog.info(c.task_id),
                                 "trajectory_id": tid, "video_url": svc.video_url(tid),
                                 "progress": progress(svc.likert, lab.name, "rated")})
        if mode == "rerank":
            task = svc.rerank.next_for(lab.name)
            if task is None:
                return Response(status_code=204)
            ranking = [svc.clip_json(c.trajectory_id) for c in svc.catalog.tasks[task]]
            return {"mode": mode, **svc.catalog.info(task), "top": ranking[0],
                    "ranking": ranking, "progress": progress(svc.rerank, lab.name, "re-ranked")}
        pair = svc.pairwise.next_for(lab.name)
        if pair is None:
            return Response(status_code=204)
        task = svc.catalog.by_id[pair[0]].task_id
        return {"mode": mode, **svc.catalog.info(task), "left": svc.clip_json(pair[0]),
                "right": svc.clip_json(pair[1]),
                "progress": progress(svc.pairwise, lab.name, "compared")}

    async def store_judgement(a: Assigner, unit: Any, name: str, table: str,
                              row: dict[str, Any]) -> None:
        try:
            a.reserve(name, unit)
        except AssignmentError as exc:
            raise _fail(exc.status, str(exc)) from None
        try:
            await svc.store.append(table, row)
        except (DatasetError, OSError) as exc:
            a.cancel(name, unit)
            raise _fail(503, f"not stored, try again: {exc}") from None
        a.confirm(name, unit)

    @app.post("/api/ratings", status_code=201, response_model=None,
              responses={201: {"model": RatingOut, "description": "Stored durably"},
                         **errors(400, 403, 404, 409, 422, 503, e404="Unknown trajectory",
                                  e409="Already rated by you, or it has its ratings")})
    async def post_rating(body: RatingIn, lab: Annotated[Labeller, Depends(labeller)]) -> Any:
        """Store a Likert rating; answers once it is durable."""
        c = clip(body.trajectory_id)
        now = utc_now_us()
        again = svc.repeats.take(lab.name, c.trajectory_id)
        row = {"label_id": svc.new_id(), "trajectory_id": c.trajectory_id,
               "task_id": c.task_id, "labeller": lab.name, "source": "human",
               "rating": body.rating, "created_at": now, "persona": None, "seed": None,
               "repeat": again}
        if again:  # a repeat: stored, never a judgement of the assigner
            try:
                await svc.store.append("labels", row)
            except (DatasetError, OSError) as exc:
                svc.repeats.untake(lab.name, c.trajectory_id)
                raise _fail(503, f"not stored, try again: {exc}") from None
        else:
            await store_judgement(svc.likert, c.trajectory_id, lab.name, "labels", row)
            svc.repeats.record_rating(lab.name, c.trajectory_id)
        out = {k: row[k] for k in ("label_id", "trajectory_id", "task_id", "labeller", "rating")}
        return JSONResponse({**out, "created_at": iso(now)}, status_code=201)

    def event(kind: str, task: str, name: str, shown: str, feedback: str, other: str | None,
              preference: str | None, meta: dict[str, Any]) -> dict[str, Any]:
        return {"event_id": svc.new_id(), "task_id": task, "labeller": name,
                "source": "human", "kind": kind, "shown_id": shown, "feedback_id": feedback,
                "other_id": other, "preference": preference, "created_at": utc_now_us(),
                "alpha_achieved": None, "xi": None, "meta": json.dumps(meta)}

    def event_out(row: dict[str, Any]) -> dict[str, Any]:
        out = {k: row[k] for k in ("event_id", "kind", "task_id", "labeller", "shown_id",
                                   "feedback_id", "other_id", "preference")}
        return {**out, "created_at": iso(row["created_at"])}

    @app.post("/api/rerank", status_code=201, response_model=EventOut,
              responses=errors(400, 403, 404, 409, 422, 503,
                               e404="Unknown task or trajectory",
                               e409="Already re-ranked by you, or it has its re-ranks"))
    async def post_rerank(body: RerankIn, lab: Annotated[Labeller, Depends(labeller)]) -> Any:
        """Store re-rank feedback for a task."""
        clips = svc.catalog.tasks.get(body.task_id)
        if clips is None:
            raise _fail(404, f"unknown task {body.task_id!r}: no renders of it in this dataset")
        if body.task_id not in svc.rerank:
            raise _fail(422, f"task {body.task_id!r} has a single trajectory: nothing to re-rank")
        for name in ("shown_id", "feedback_id"):
            c = clip(getattr(body, name))
            if c.task_id != body.task_id:
                raise _fail(422, f"{name} {c.trajectory_id!r} belongs to task {c.task_id!r}, "
                                 f"not {body.task_id!r}")
        top = clips[0].trajectory_id
        if body.shown_id != top:
            raise _fail(422, f"shown_id must be the top of the ranking shown ({top!r}), got "
                             f"{body.shown_id!r}")
        pick = svc.catalog.by_id[body.feedback_id]
        row = event("rerank", body.task_id, lab.name, body.shown_id, body.feedback_id, None,
                    None, {"pick_rank": pick.rank + 1, "ranking": "planner order",
                           "none_better": body.feedback_id == body.shown_id})
        await store_judgement(svc.rerank, body.task_id, lab.name, "feedback", row)
        return event_out(row)

    @app.post("/api/pairwise", status_code=201, response_model=EventOut,
              responses=errors(400, 403, 404, 409, 422, 503, e404="Unknown trajectory",
                               e409="Already compared by you, or it has its comparisons"))
    async def post_pairwise(body: PairwiseIn, lab: Annotated[Labeller, Depends(labeller)]) -> Any:
        """Store a side-by-side preference between two trajectories of the same task."""
        a, b = clip(body.shown_id), clip(body.other_id)
        if a.trajectory_id == b.trajectory_id:
            raise _fail(422, "shown_id and other_id must be two different trajectories")
        if a.task_id != b.task_id:
            raise _fail(422, f"both trajectories must be of the same task; {a.trajectory_id!r} "
                             f"is of {a.task_id!r}, {b.trajectory_id!r} of {b.task_id!r}")
        pair = svc.pair_of[frozenset((a.trajectory_id, b.trajectory_id))]
        winner = b.trajectory_id if body.preference == "worse" else a.trajectory_id
        row = event("pairwise", a.task_id, lab.name, a.trajectory_id, winner, b.trajectory_id,
                    body.preference, {})
        await store_judgement(svc.pairwise, pair, lab.name, "feedback", row)
        return event_out(row)

    @app.post("/api/skip", response_model=SkipOut,
              responses=errors(400, 403, 404, 409, 422, e404="Unknown unit"))
    async def post_skip(body: SkipIn,
                        lab: Annotated[Labeller, Depends(labeller)]) -> dict[str, Any]:
        """Do not offer this trajectory / task / pair to me again."""
        if isinstance(body, SkipLikert):
            unit: Any = clip(body.trajectory_id).trajectory_id
            assigner = svc.likert
            if svc.repeats.drop(lab.name, unit):
                return {"skipped": True, "mode": body.mode}
        elif isinstance(body, SkipRerank):
            unit, assigner = body.task_id, svc.rerank
        else:
            unit = svc.pair_of.get(frozenset((body.trajectory_id, body.other_id)))
            if unit is None:
                raise _fail(404, "no such pair of trajectories of one task")
            assigner = svc.pairwise
        try:
            assigner.skip(lab.name, unit)
        except AssignmentError as exc:
            raise _fail(exc.status, str(exc)) from None
        return {"skipped": True, "mode": body.mode}

    @app.get("/api/stats", responses=errors(403, 503, e403="Not an admin token"))
    def stats(lab: Annotated[Labeller, Depends(admin)]) -> dict[str, Any]:
        """Counts per labeller and source, each labeller's progress, and ordinal alpha."""
        out = label_stats(svc.store.read("labels"), svc.store.read("feedback"))
        names = svc.registry.names()
        out["progress"] = [
            {"labeller": n,
             "likert": progress(svc.likert, n, "rated"),
             "rerank": progress(svc.rerank, n, "re-ranked"),
             "pairwise": progress(svc.pairwise, n, "compared")}
            for n in names
        ]
        made, wanted = svc.likert.overall()
        out["overall"] = {"ratings": made, "wanted": wanted,
                          "ratings_per_trajectory": svc.likert.k,
                          "trajectories": len(svc.catalog.by_id)}
        return out

    @app.get("/api/scene", response_model=SceneOut,
             responses=errors(403, 404, 422, 503,
                              e404="Unknown trajectory, or no joint angles of it here"))
    def scene(lab: Annotated[Labeller, Depends(labeller)],
              trajectory_id: Annotated[str, Query(min_length=1, max_length=256)]) -> Any:
        """One trajectory's scene for the 3D view: the counter, objects, person and item, the
        video's camera, and per time step the arm's joint angles and the item's pose (world
        frame: x forward, y left, z up, metres; quaternions w, x, y, z)."""
        from coactive.simulation.catalogue import get_task

        c = svc.catalog.by_id.get(trajectory_id)
        task_id = c.task_id if c is not None else trajectory_id.rpartition("/")[0]
        if task_id not in svc.catalog.tasks:  # a task id names a part file: known ones only
            raise _fail(404, f"unknown trajectory {trajectory_id!r}: no task of it in this "
                             "dataset")
        try:
            task = get_task(task_id)
        except UnknownTaskError:
            raise _fail(404, f"task {task_id!r} is not in this version's catalogue") from None
        traj = svc.trajectories.get(task_id, trajectory_id)
        if traj is None:
            raise _fail(404, f"this dataset has no joint angles of trajectory "
                             f"{trajectory_id!r} (its trajectories table lacks it)")
        return scene_description(task, traj)

    def robot_model() -> Any:
        try:
            return svc.robot.get()
        except CoactiveError as exc:
            raise _fail(503, f"the robot model is not available: {exc}") from None

    # Baxter's model for the browser: public data (no token), read-only, from an allow-list.
    @app.get(ROBOT_URL, include_in_schema=False)
    def robot_urdf_file() -> Response:
        return Response(robot_model().urdf, media_type="application/xml",
                        headers={"Cache-Control": "public, max-age=3600"})

    @app.get(MESH_URL + "{name}", include_in_schema=False)
    def robot_mesh(name: str) -> FileResponse:
        path = robot_model().meshes.get(name)  # looked up, never joined to a path
        if path is None:
            raise _fail(404, f"no robot mesh {name!r}")
        return FileResponse(path, media_type="model/gltf-binary",
                            headers={"Cache-Control": "public, max-age=3600"})

    @app.get("/media/{path:path}", include_in_schema=False)
    def media(path: str, request: Request, sig: Annotated[str, Query(max_length=64)] = "") -> Any:
        parts = PurePosixPath(path).parts
        if (not path or path.startswith("/") or "\\" in path or "\x00" in path
                or any(p in ("..", ".") for p in parts)):
            raise _fail(400, "media paths are relative to the dataset, without '..'")
        if not hmac.compare_digest(sig, svc.sign(path)):
            raise _fail(403, "media URLs come from /api/next; this one is not signed")
        root = svc.dataset_dir.resolve()
        target = (root / path).resolve()
        if not target.is_relative_to(root):
            raise _fail(403, "media path leaves the dataset directory")
        if not target.is_file():
            raise _fail(404, f"no media file {path!r}")
        return FileResponse(target, media_type="video/webm" if target.suffix == ".webm" else None)

    @app.exception_handler(DatasetError)
    async def dataset_error(request: Request, exc: DatasetError) -> JSONResponse:
        return JSONResponse({"detail": f"dataset error: {exc}"}, status_code=503)

    return app


__all__ = ["EventOut", "PairwiseIn", "RatingIn", "RatingOut", "RerankIn", "Service", "SkipIn",
           "create_app"]  # the models are re-exported from coactive.labeling.service.models
