"""Regret studies: a grid of cells (algorithm x user x alpha x noise x task x seed) run on Ray.

A :class:`StudyConfig` says what to compute (a preset from :mod:`coactive.reports.presets`
gives the base, a TOML file refines it, flags win over both) and :class:`RunSettings` how to
run it here. The package, one module per job:

- :mod:`~coactive.reports.study.config`: the config, presets and run settings;
- :mod:`~coactive.reports.study.grid`: the study's tasks and its cells;
- :mod:`~coactive.reports.study.context`: what every cell reads (scaled candidate sets, the
  user's scores and gains, the learners' and user's registry specs);
- :mod:`~coactive.reports.study.env`: the round loop as a Gymnasium-style environment
  (``coactive.env.make`` for a researcher's own loop);
- :mod:`~coactive.reports.study.rounds`: one cell, played through the environment;
- :mod:`~coactive.reports.study.runner`: the cells not yet done, locally or on Ray (resume);
- :mod:`~coactive.reports.study.hindsight`: hyper-parameters chosen in hindsight;
- :mod:`~coactive.reports.study.tables`: the RUN directory's tables (what reports read).

Seeds: seed index i of a study with base seed S is ``derive_seed(S, "seed", i)`` (the ``seed``
column). Within a cell the user's randomness depends on the seed, task, alpha, noise and
persona but not on the algorithm, so algorithms are compared on the same random user
(common random numbers); a linear user's w* depends on the seed only (one user per seed).
"""

from coactive.reports.study.config import (
    DEFAULT_MMP_C_GRID,
    FEEDBACKS,
    RunSettings,
    StudyConfig,
    config_fields,
    load_config,
)
from coactive.reports.study.context import StudyContext, build_context
from coactive.reports.study.env import CoactiveEnv, Context, make
from coactive.reports.study.grid import Cell, build_grid, study_tasks
from coactive.reports.study.hindsight import select_in_hindsight
from coactive.reports.study.rounds import CellResult, run_batch, run_cell
from coactive.reports.study.runner import StudyRun, run_study
from coactive.reports.study.tables import (
    MMP_GRID_DIR,
    read_cells,
    read_rounds,
    read_study,
    read_trace,
)

__all__ = [
    "DEFAULT_MMP_C_GRID",
    "FEEDBACKS",
    "MMP_GRID_DIR",
    "Cell",
    "CellResult",
    "CoactiveEnv",
    "Context",
    "RunSettings",
    "StudyConfig",
    "StudyContext",
    "StudyRun",
    "build_context",
    "build_grid",
    "config_fields",
    "load_config",
    "make",
    "read_cells",
    "read_rounds",
    "read_study",
    "read_trace",
    "run_batch",
    "run_cell",
    "run_study",
    "select_in_hindsight",
    "study_tasks",
]
