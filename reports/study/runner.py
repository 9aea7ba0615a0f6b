"""Running a study: the cells not yet done in a RUN, in this process or as Ray tasks.

:func:`run_study` builds the study's context (:mod:`coactive.reports.study.context`), writes
``RUN/study.json``, skips the cells a previous run finished (resume), deals the others into
batches and plays them -- in this process with ``workers=-1``, else through
:func:`coactive.parallel.ray_map` (a local Ray instance on loopback, or ``--ray-address``;
a batch whose worker dies is retried), writing each batch's tables as it arrives -- then
chooses hyper-parameters in hindsight and writes the recording.

Learners and users that come from plugins are run through their contract checkers
(:mod:`coactive.learners.checks`, :mod:`coactive.labeling.checks`) before any cell, so that a
broken plugin stops the study with its name and the reason, not a traceback from a worker.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from coactive.errors import ConfigError, ContractError, DatasetError
from coactive.labeling.checks import check_user, synthetic_candidate_set
from coactive.labeling.feedback import SimulatedUser
from coactive.learners.checks import check_learner, synthetic_candidate_sets
from coactive.parallel import error_message, ray_map, ray_session
from coactive.reports.study.config import RunSettings, StudyConfig, differing
from coactive.reports.study.context import StudyContext, build_context
from coactive.reports.study.grid import Cell, deferred_cells
from coactive.reports.study.hindsight import grid_values, select_in_hindsight
from coactive.reports.study.rounds import run_batch
from coactive.reports.study.tables import (
    clean_partial,
    grid_dir,
    write_batch,
    write_manifest,
)


@dataclass(frozen=True)
class StudyRun:
    """What :func:`run_study` did."""

    run: Path
    """The RUN directory."""
    cells_total: int
    """Cells in the grid."""
    cells_run: int
    """Cells run now (the rest were already done)."""
    seconds: float
    """Wall time of the cells (not counting loading the dataset, starting Ray or the
    recording)."""
    ray_start_seconds: float = 0.0
    """Time spent connecting to or starting Ray."""


def batches(cells: Sequence[Cell], size: int) -> list[list[Cell]]:
    """Batches of about ``size`` cells, dealt round-robin: the grid is algorithm-major, and a
    batch of consecutive cells would hold one algorithm only (MMP-online's cells cost many
    times TPP's), leaving a worker idle behind the last heavy batch."""
    n = max(1, math.ceil(len(cells) / max(1, size)))
    return [list(cells[i::n]) for i in range(n) if cells[i::n]]


def batch_id(cells: Sequence[Cell]) -> str:
    return hashlib.sha1("\n".join(c.key for c in cells).encode()).hexdigest()[:16]


def check_plugins(ctx: StudyContext) -> None:
    """Run the contract checkers over the study's learners and user that are not built in."""
    rng = np.random.default_rng(0)
    for spec in ctx.learners.values():
        if spec.built_in:
            continue
        try:
            check_learner(spec.make, synthetic_candidate_sets(rng), rng)
        except ContractError as exc:
            raise ContractError(f"learner {spec.name!r} ({spec.source}) breaks the learner "
                                f"contract: {exc}") from None
    if not ctx.user.built_in:
        from coactive.simulation.catalogue import catalogue

        persona = ctx.persona_names[0]
        try:
            model = ctx.model(persona, 0)
            cs = synthetic_candidate_set(catalogue()[0], 8, rng)
            check_user(SimulatedUser(model, feedback="rerank", seed=0), cs, rng)
        except ContractError as exc:
            raise ContractError(f"user {ctx.user.name!r} ({ctx.user.source}) breaks the user "
                                f"contract: {exc}") from None
    if not ctx.user.capabilities.true_scores:
        raise ConfigError(f"user {ctx.user.name!r} declares no true scores, so regret is "
                          f"undefined; a study needs a user with true scores")


def run_study(
    config: StudyConfig,
    dataset_dir: str | Path,
    run: str | Path,
    settings: RunSettings | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    **settings_kw: Any,
) -> StudyRun:
    """Run the cells of ``config`` not yet done in ``run``; ``progress(done, total)`` is called
    as batches finish. Run-time settings come as ``settings`` or as its fields (``workers=-1``,
    ``record=False``, ``ray_address=...``, ``batch_size=...``). A RUN holding a study with a
    different config raises ConfigError."""
    if settings is None:
        settings = RunSettings(**settings_kw)
    elif settings_kw:
        raise ConfigError("give run settings either as settings= or as keywords, not both")
    run = Path(run)
    ctx, cells = build_context(config, dataset_dir)
    check_plugins(ctx)
    manifest = run / "study.json"
    if manifest.exists():
        old = json.loads(manifest.read_text())
        if old.get("fingerprint") != config.fingerprint():
            raise ConfigError(
                f"{run} holds study {old['config'].get('study')!r} with a different config; "
                f"use a new --out directory (differing: "
                f"{differing(old['config'], config.to_dict())})"
            )
        was = (old.get("people") or {}).get("fingerprint")
        now = ctx.people.get("fingerprint")
        if was != now:
            raise ConfigError(f"{run} was run on other people's ratings (fingerprint {was}, "
                              f"now {now}): the labels changed since; use a new --out "
                              f"directory")
    run.mkdir(parents=True, exist_ok=True)
    write_manifest(run, config, settings, dataset_dir, len(cells),
                   learners={a: s.describe() for a, s in ctx.learners.items()},
                   user=ctx.user.describe(), people=dict(ctx.people))
    done = clean_partial(run).union(
        *(clean_partial(grid_dir(run, c)) for c in grid_values(config)))
    todo = [c for c in cells if c.key not in done]
    total = len(cells) + n_deferred(config, ctx)
    finished = len(cells) - len(todo)
    if progress:
        progress(finished, total)
    start = time.perf_counter()
    ray_start = 0.0
    finished, ray_start = _play_cells(run, ctx, todo, settings, finished, total, progress)
    chosen = select_in_hindsight(run, config, ctx.user.capabilities.realisable)
    # With hindsight_seeds, the other seeds play the values just chosen on the first ones.
    late = [c for c in deferred_cells(config, ctx.test_ids, chosen) if c.key not in done]
    finished += n_deferred(config, ctx) - len(late)
    if late:
        finished, more = _play_cells(run, ctx, late, settings, finished, total, progress)
        ray_start += more
    cells_run = len(todo) + len(late)
    seconds = time.perf_counter() - start - ray_start
    if settings.record:
        from coactive.reports.recording import record_study

        record_study(run, ctx)
    return StudyRun(run=run, cells_total=total, cells_run=cells_run, seconds=seconds,
                    ray_start_seconds=ray_start)


def n_deferred(config: StudyConfig, ctx: StudyContext) -> int:
    """How many cells play a value chosen on the first seeds (``hindsight_seeds``)."""
    if not config.hindsight_seeds:
        return 0
    stub = dict.fromkeys(
        ("|".join(str(k) for k in (a, config.user, p, al, n, config.feedback))
         for a in config.algorithms for p in ctx.persona_names for al in config.alphas
         for n in config.noises), 1.0)
    return len(deferred_cells(config, ctx.test_ids, stub))


def _play_cells(run: Path, ctx: StudyContext, todo: Sequence[Cell], settings: RunSettings,
                finished: int, total: int,
                progress: Callable[[int, int], None] | None) -> tuple[int, float]:
    """Play ``todo`` in this process (``workers=-1``) or on Ray; (finished, Ray start s)."""
    if not todo:
        return finished, 0.0
    if settings.workers == -1:
        for batch in batches(todo, max(1, settings.batch_size or 8)):
            write_batch(run, batch_id(batch), run_batch(batch, ctx), batch)
            finished += len(batch)
            if progress:
                progress(finished, total)
        return finished, 0.0
    return _run_on_ray(run, ctx, todo, settings, finished, total, progress)


def _run_on_ray(run: Path, ctx: StudyContext, todo: Sequence[Cell], settings: RunSettings,
                finished: int, total: int,
                progress: Callable[[int, int], None] | None) -> tuple[int, float]:
    """Batches of cells as Ray tasks (:func:`coactive.parallel.ray_map`: retried when they fail
    or their worker dies), each batch's tables written as it arrives."""
    import ray

    workers = settings.workers or None
    # A new local instance on loopback unless an address is given (the same rule as
    # `coactive generate`); a Ray already initialised in this process is used as it is.
    with ray_session(workers, settings.ray_address) as session:
        n_cpus = session.cpus if not session.started else (workers or session.cpus)
        size = settings.batch_size or max(1, math.ceil(len(todo) / (4 * max(1, n_cpus))))
        ctx_ref = ray.put(ctx)
        work = batches(todo, size)
        jobs = ((i, (batch, ctx_ref), {}) for i, batch in enumerate(work))
        for res in ray_map(run_batch, jobs):
            if not res.ok:
                raise DatasetError(
                    f"a batch of {len(work[res.key])} study cells failed after its retries "
                    f"({error_message(res.error)}); the finished cells are kept: run the same "
                    f"command again to resume") from res.error
            batch = work[res.key]
            write_batch(run, batch_id(batch), res.value, batch)
            finished += len(batch)
            if progress:
                progress(finished, total)
    return finished, session.start_seconds


__all__ = ["StudyRun", "batch_id", "batches", "check_plugins", "run_study"]
