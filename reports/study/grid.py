"""The grid of a study: which tasks it runs on, and its cells (one learner learning one task
from one simulated user, for one alpha, noise level, persona and seed)."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from coactive.errors import DatasetError
from coactive.labeling import registry as users
from coactive.reports.study.config import STREAM, StudyConfig


@dataclass(frozen=True, order=True)
class Cell:
    """One independent run: an algorithm learning one task from one simulated user."""

    algorithm: str
    """Learner name (the ``algorithm`` column)."""
    user: str
    """Simulated user name (the ``user`` column)."""
    persona: str | None
    """The user's persona (None: a user without personas)."""
    alpha: float
    """Requested alpha."""
    noise: float
    """Feedback noise."""
    feedback: str
    """Feedback kind."""
    task_id: str
    """The task (a variant id in the generalisation study), or ``stream`` for a cell whose
    rounds draw their context from all of the study's tasks."""
    seed: int
    """The cell's seed (the ``seed`` column)."""
    c: float | None = None
    """The value of the learner's hyper-parameter chosen in hindsight (MMP-online's C) when the
    study chooses it over the whole study: each grid value is a cell of its own
    (``RUN/mmp-grid``) and the chosen one's rows are copied into the study's tables. None
    otherwise."""
    chosen: bool = False
    """``c`` is the value already chosen on the first seeds (``hindsight_seeds``): the cell
    plays it and its rows go straight to the study's tables."""

    @property
    def key(self) -> str:
        """A stable identifier (resume bookkeeping)."""
        return "|".join(str(v) for v in dataclasses.astuple(self))


def study_tasks(config: StudyConfig, dataset: Any) -> tuple[list[str], list[str]]:
    """(test task ids, base task ids available for pre-training) of ``config`` on ``dataset``.

    Raises :class:`DatasetError` naming what is missing (a variant study on a dataset built
    without variants stops here, before any work).
    """
    have = list(dataset.task_ids())
    base = [t for t in have if "~" not in t]
    if config.tasks is not None:
        missing = [t for t in config.tasks if t not in have]
        if missing:
            raise DatasetError(f"tasks {missing} are not in the dataset; it holds {have}")
        chosen = ([t for t in config.tasks if "~" not in t] if config.variants
                  else list(config.tasks))
    else:
        chosen = base
    if config.variants:
        if not dataset.has_variants():
            raise DatasetError(
                f"study {config.study!r} needs a dataset with the generalisation variants "
                f"(~object, ~env, ~both) and this one has none; build one with "
                f"`coactive generate --tasks all --out DIR` (all base tasks and their variants)"
            )
        test = [f"{t}~{k}" for t in chosen for k in config.variants]
        missing = [t for t in test if t not in have]
        if missing:
            raise DatasetError(f"variants {missing[:6]} are not in the dataset; build it with "
                               f"`coactive generate --tasks all --out DIR`")
    else:
        test = chosen
    if config.max_tasks:
        test = test[: config.max_tasks]
    if not test:
        raise DatasetError("the study selects no tasks from the dataset")
    return test, base


def cell_personas(config: StudyConfig) -> tuple[str | None, ...]:
    """The personas the study's user is played with ((None,) for a user without personas)."""
    return config.personas if users.spec(config.user).capabilities.personas else (None,)


def build_grid(config: StudyConfig, task_ids: Sequence[str]) -> list[Cell]:
    """Every cell of the study, in a fixed order (algorithm-major). A context stream has one
    cell per setting and seed, over all of ``task_ids``."""
    cells = []
    tasks = (STREAM,) if config.context == STREAM else tuple(task_ids)
    for a, p, al, n, t, s in itertools.product(
            config.algorithms, cell_personas(config), config.alphas, config.noises, tasks,
            config.seed_values()):
        cs: tuple[float | None, ...] = (None,)
        hind = config.hindsight(a)
        if hind is not None and config.mmp_c_selection == "study":
            if s not in choosing_seeds(config):
                continue  # played later, at the value chosen on the first seeds
            cs = hind[1]
        cells.extend(Cell(algorithm=a, user=config.user, persona=p, alpha=al, noise=n,
                          feedback=config.feedback, task_id=t, seed=s, c=c) for c in cs)
    return cells


def choosing_seeds(config: StudyConfig) -> tuple[int, ...]:
    """The seeds on which hyper-parameters are chosen in hindsight."""
    seeds = config.seed_values()
    return seeds[: config.hindsight_seeds] if config.hindsight_seeds else seeds


def deferred_cells(config: StudyConfig, task_ids: Sequence[str],
                   chosen: dict[str, float]) -> list[Cell]:
    """With ``hindsight_seeds``: the cells of the other seeds, each at the value chosen for its
    setting (``chosen``: ``{setting key: value}`` from
    :func:`coactive.reports.study.hindsight.select_in_hindsight`)."""
    if not config.hindsight_seeds:
        return []
    late = config.seed_values()[config.hindsight_seeds:]
    tasks = (STREAM,) if config.context == STREAM else tuple(task_ids)
    cells = []
    for a, p, al, n, t, s in itertools.product(
            config.algorithms, cell_personas(config), config.alphas, config.noises, tasks, late):
        if config.hindsight(a) is None:
            continue
        key = "|".join(str(k) for k in (a, config.user, p, al, n, config.feedback))
        cells.append(Cell(algorithm=a, user=config.user, persona=p, alpha=al, noise=n,
                          feedback=config.feedback, task_id=t, seed=s, c=chosen[key],
                          chosen=True))
    return cells


__all__ = ["Cell", "build_grid", "cell_personas", "choosing_seeds", "deferred_cells",
           "study_tasks"]
