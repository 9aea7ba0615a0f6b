"""Scripted people labelling through the real service (HTTP API, a server process).

A scenario: a synthetic dataset (real trajectories and features, one shared tiny video as
every render) with three personas saved as the dataset's persona files, three labellers, and
a ``coactive label serve`` process with unannounced repeats. Each labeller is a
:class:`ScriptedPerson`: their ratings are their persona's noiseless Likert rating plus their
own bias and fresh Gaussian noise on every showing (a repeat gets a new draw), rounded and
clipped -- with each persona's ratings first shifted to the personas' common mean rating, so
that a person's systematic offset from the others is exactly the bias they were given (the
personas differ in what they prefer, not in how lenient they are); their re-ranks pick the
first trajectory below the top that their persona scores higher; their side-by-side
answers say which one their persona scores higher ("equal" within 2% of the task's spread).
Everything they post is recorded, so tests can compute by hand what the service should
have stored.
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import numpy as np

from coactive.datasets import Dataset
from coactive.labeling.likert import LikertLabeller
from coactive.labeling.persona_files import PersonaFile, persona_path, save_persona
from coactive.labeling.preferences import TERMS, ExpertUser, Persona
from coactive.labeling.service.auth import add_labeller
from tests.labeling.service._util import ServerProcess, make_webm


def _low(x: float) -> dict[str, float]:
    return dict.fromkeys(TERMS, x)


PERSONAS = {
    # three people who care about different things (their rank correlations on the scenario's
    # tasks are printed by the tests: about 0.2, -0.1 and 0.3)
    "p-clear": Persona("p-clear", {**_low(0.05), "clearance": 3.0, "heavy_fragile": 2.0,
                                   "liquid_electronic": 2.0, "person": 1.0}),
    "p-smooth": Persona("p-smooth", {**_low(0.05), "smooth": 3.0, "arm": 0.5}),
    "p-eff": Persona("p-eff", {**_low(0.05), "efficiency": 4.0, "tilt": 1.0}),
}
TASKS = ("m01-cereal", "m02-tomatoes", "m03-soda", "m04-bread", "e01-eggs", "e02-wine",
         "e03-milk", "e04-vase", "h01-knife", "h02-scissors", "h03-soup")


@dataclass
class ScriptedPerson:
    """One labeller, scripted from a persona, with a bias and noise of their own."""

    name: str
    persona: str
    bias: float
    noise: float
    seed: int
    posted: list[dict] = field(default_factory=list)
    """Every rating posted: trajectory id, rating, and whether it was a second showing."""
    reranks: list[dict] = field(default_factory=list)
    pairwise: list[dict] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.continuous: dict[str, float] = {}
        self.score: dict[str, float] = {}
        self.spread: dict[str, float] = {}

    def learn(self, sets, shift: float = 0.0) -> None:
        """Judge every candidate once (noiselessly): what this person thinks of them (the
        continuous rating moved by ``shift``)."""
        model = ExpertUser(PERSONAS[self.persona])
        lab = LikertLabeller(model, noise=0.0)
        for cs in sets:
            s = model.score(cs)
            c = lab.continuous(cs, s) - shift
            self.spread[cs.task_id] = float(np.ptp(s)) or 1.0
            for tid, si, ci in zip(cs.trajectory_ids, s, c, strict=True):
                self.score[tid], self.continuous[tid] = float(si), float(ci)

    def rate(self, tid: str) -> int:
        c = self.continuous[tid] + self.bias + 4.0 * self.noise * self.rng.standard_normal()
        return int(np.clip(np.rint(c), 1, 5))

    def rerank(self, ranking: Sequence[str]) -> str:
        top = ranking[0]
        return next((t for t in ranking[1:] if self.score[t] > self.score[top]), top)

    def compare(self, a: str, b: str, task_id: str) -> str:
        d = self.score[a] - self.score[b]
        if abs(d) <= 0.02 * self.spread[task_id]:
            return "equal"
        return "better" if d > 0 else "worse"


PEOPLE = (("alice", "p-clear", +0.5), ("bob", "p-smooth", 0.0), ("carol", "p-eff", -0.5))
NOISE = 0.06


@dataclass
class Scenario:
    """What the scenario built."""

    path: Path
    people: dict[str, ScriptedPerson]
    tasks: tuple[str, ...]
    correlations: dict[tuple[str, str], float]
    """Mean Kendall tau over tasks between each two personas' scores."""
    repeat_fraction: float


def build_scenario(root: Path, *, tasks: Sequence[str] = TASKS, per_task: int = 10,
                   repeat_fraction: float = 0.1, pairwise: int = 12, seed: int = 5) -> Scenario:
    from scipy.stats import kendalltau

    from coactive.reports.benchmarks.bench_study import synthetic_dataset

    synthetic_dataset(root, tasks, per_task=per_task, seed=seed)
    ds = Dataset(root)
    video = make_webm(root / "videos" / "shared.webm", frames=4)
    sets = ds.candidate_sets(list(tasks), with_trajectories=True)
    for cs in sets:
        ds.write_renders(cs.task_id, [
            {"trajectory_id": t, "task_id": cs.task_id,
             "video_path": str(video.relative_to(root)), "width": 64, "height": 48,
             "fps": 10.0, "frame_count": 4, "codec": "vp9"} for t in cs.trajectory_ids])
    for p in PERSONAS.values():
        save_persona(persona_path(root, p.name), PersonaFile(persona=p))
    people = {name: ScriptedPerson(name, persona, bias, NOISE, seed=seed * 100 + i)
              for i, (name, persona, bias) in enumerate(PEOPLE)}
    means = {n: float(np.mean(np.concatenate([LikertLabeller(ExpertUser(p), noise=0.0)
                                              .continuous(cs) for cs in sets])))
             for n, p in PERSONAS.items()}
    common = float(np.mean(list(means.values())))
    for p in people.values():
        p.learn(sets, shift=means[p.persona] - common)
    scores = {n: {cs.task_id: ExpertUser(p).score(cs) for cs in sets}
              for n, p in PERSONAS.items()}
    names = list(PERSONAS)
    corr = {(a, b): float(np.mean([kendalltau(scores[a][t], scores[b][t]).statistic
                                   for t in scores[a]]))
            for i, a in enumerate(names) for b in names[i + 1:]}
    tokens = {name: add_labeller(root, name) for name in people}
    server = ServerProcess(root, "--ratings-per-trajectory", "3", "--repeat-fraction",
                           str(repeat_fraction), "--repeat-seed", str(seed)).start()
    try:
        with httpx.Client(base_url=server.url, timeout=30.0) as http:
            for name, person in people.items():
                _label(http, {"Authorization": f"Bearer {tokens[name]}"}, person, pairwise)
    finally:
        server.stop()
    return Scenario(root, people, tuple(tasks), corr, repeat_fraction)


def _label(http: httpx.Client, auth: dict, person: ScriptedPerson, pairwise: int) -> None:
    seen: set[str] = set()
    while True:  # every Likert unit, repeats included (the service decides which)
        r = http.get("/api/next", params={"mode": "likert"}, headers=auth)
        if r.status_code == 204:
            break
        r.raise_for_status()
        tid = r.json()["trajectory_id"]
        again = tid in seen
        rating = person.rate(tid)
        out = http.post("/api/ratings", json={"trajectory_id": tid, "rating": rating},
                        headers=auth)
        assert out.status_code == 201, out.text
        person.posted.append({"trajectory_id": tid, "rating": rating, "again": again,
                              "label_id": out.json()["label_id"]})
        seen.add(tid)
    while True:  # one re-rank per task
        r = http.get("/api/next", params={"mode": "rerank"}, headers=auth)
        if r.status_code == 204:
            break
        unit = r.json()
        ranking = [c["trajectory_id"] for c in unit["ranking"]]
        pick = person.rerank(ranking)
        out = http.post("/api/rerank", json={"task_id": unit["task_id"], "shown_id": ranking[0],
                                             "feedback_id": pick}, headers=auth)
        assert out.status_code == 201, out.text
        person.reranks.append({"task_id": unit["task_id"], "shown": ranking[0], "pick": pick,
                               "event_id": out.json()["event_id"]})
    for _ in range(pairwise):
        r = http.get("/api/next", params={"mode": "pairwise"}, headers=auth)
        if r.status_code == 204:
            break
        unit = r.json()
        a, b = unit["left"]["trajectory_id"], unit["right"]["trajectory_id"]
        pref = person.compare(a, b, unit["task_id"])
        out = http.post("/api/pairwise", json={"shown_id": a, "other_id": b,
                                               "preference": pref}, headers=auth)
        assert out.status_code == 201, out.text
        person.pairwise.append({"task_id": unit["task_id"], "shown": a, "other": b,
                                "preference": pref, "event_id": out.json()["event_id"]})


def copy_dataset(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


__all__ = ["NOISE", "PEOPLE", "PERSONAS", "TASKS", "Scenario", "ScriptedPerson",
           "build_scenario", "copy_dataset"]
