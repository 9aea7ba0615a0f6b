"""The tables of a study's RUN directory: written as cells finish, read by reports and
recordings.

- ``RUN/rounds``: the shared ``rounds`` table (:mod:`coactive.datasets.schemas`), one row per
  cell and round;
- ``RUN/trace``: per cell and round, what the robot showed and what the user answered (top
  trajectory id, feedback kind and id, satisfied);
- ``RUN/cells``: one row per finished cell (hyper-parameter chosen in hindsight, feedback
  counts, the final top trajectory and its self and cross scores);
- ``RUN/study.json``: the config, the run settings, ``coactive.__version__``, the seeds, and the
  study's learners and user with their labels and capabilities (so that a report needs no
  plugin installed); with people's ratings or feedback, ``people``: the source, consensus,
  agreement, labellers, coverage and skipped tasks, pre-training events
  (:mod:`coactive.reports.study.gains`);
- ``RUN/mmp-grid/C=<value>/``: the same three tables for each grid value of a hyper-parameter
  chosen in hindsight over the whole study.

All three tables are directories of part files, one per Ray batch, written atomically; the
``cells`` part of a batch is written last, so a cell counts as done exactly when its ``cells``
row exists (:func:`clean_partial` removes parts of batches that died half-written).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pyarrow as pa
import pyarrow.parquet as pq

from coactive import __version__
from coactive.atomic import atomic_write_json
from coactive.datasets.io import (
    part_files,
    part_key,
    part_name,
    read_table,
    write_parquet_atomic,
    write_table,
)
from coactive.datasets.schemas import schema
from coactive.errors import DatasetError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from coactive.reports.study.config import RunSettings, StudyConfig
    from coactive.reports.study.grid import Cell

KEY_COLUMNS = ("algorithm", "persona", "alpha", "noise", "task_id", "seed")
"""The columns that identify a cell within a study (with ``user`` and ``feedback`` fixed)."""
MMP_GRID_DIR = "mmp-grid"
"""Sub-directory of a RUN holding every grid value's cells when a hyper-parameter is chosen in
hindsight over the whole study."""
SELECTED_BATCH = "mmp-selected"
"""The part holding the rows of the values chosen in hindsight."""


def grid_dir(run: Path, value: float) -> Path:
    return Path(run) / MMP_GRID_DIR / f"C={value:g}"


def write_batch(run: Path, batch_id: str, results: Sequence[Any], cells: Sequence[Cell]) -> None:
    """Write a batch's rows; cells of a study-level hindsight grid go to ``RUN/mmp-grid``."""
    by_c: dict[float, list[Any]] = {}
    for res, cell in zip(results, cells, strict=True):
        if cell.c is not None and not cell.chosen:
            by_c.setdefault(cell.c, []).append(res)
    for c, grid in by_c.items():
        write_tables(grid_dir(run, c), batch_id, grid)
    main = [res for res, cell in zip(results, cells, strict=True)
            if cell.c is None or cell.chosen]
    if main:
        write_tables(run, batch_id, main)


def write_tables(run: Path, batch_id: str, results: Sequence[Any]) -> None:
    """One part of each table from :class:`~coactive.reports.study.rounds.CellResult` s."""
    rounds = [r for res in results for r in res.rounds]
    write_table(run / "rounds", batch_id, pa.Table.from_pylist(rounds), "rounds")
    trace = [r for res in results for r in res.trace]
    write_parquet_atomic(run / "trace" / part_name(batch_id),
                         pa.Table.from_pylist(trace, schema=schema("trace")))
    cells = [{**res.summary, "batch": batch_id} for res in results]
    # Written last: a cell is done exactly when its row is here.
    write_parquet_atomic(run / "cells" / part_name(batch_id),
                         pa.Table.from_pylist(cells, schema=schema("cells")))


def write_selected(run: Path, rounds: pd.DataFrame, trace: pd.DataFrame,
                   cells: pd.DataFrame) -> None:
    """The rows of the values chosen in hindsight, as one part of each table (rewritten
    atomically each time, so a resumed study re-decides on all its cells)."""
    write_table(run / "rounds", SELECTED_BATCH,
                pa.Table.from_pandas(rounds, preserve_index=False), "rounds")
    write_parquet_atomic(run / "trace" / part_name(SELECTED_BATCH),
                         pa.Table.from_pandas(trace, schema=schema("trace"),
                                              preserve_index=False))
    write_parquet_atomic(run / "cells" / part_name(SELECTED_BATCH),
                         pa.Table.from_pandas(cells.assign(batch=SELECTED_BATCH),
                                              schema=schema("cells"), preserve_index=False))


def _read_dir(directory: Path, name: str) -> pa.Table:
    target = schema(name)
    parts = part_files(directory)
    if not parts:
        return target.empty_table()
    return pa.concat_tables([pq.read_table(p, schema=target) for p in parts])


def read_rounds(run: str | Path) -> pd.DataFrame:
    """``RUN/rounds`` as a pandas DataFrame, sorted by cell and round."""
    df = read_table(Path(run) / "rounds", "rounds").to_pandas()
    return df.sort_values([*KEY_COLUMNS, "round"], na_position="first").reset_index(drop=True)


def read_trace(run: str | Path) -> pd.DataFrame:
    """``RUN/trace`` as a pandas DataFrame, sorted by cell and round."""
    df = _read_dir(Path(run) / "trace", "trace").to_pandas()
    return df.sort_values([*KEY_COLUMNS, "round"], na_position="first").reset_index(drop=True)


def read_cells(run: str | Path) -> pd.DataFrame:
    """``RUN/cells`` as a pandas DataFrame, sorted by cell."""
    df = _read_dir(Path(run) / "cells", "cells").to_pandas()
    return df.sort_values(list(KEY_COLUMNS), na_position="first").reset_index(drop=True)


def read_study(run: str | Path) -> dict[str, Any]:
    """``RUN/study.json``."""
    path = Path(run) / "study.json"
    if not path.exists():
        raise DatasetError(f"{run} is not a study run directory (no study.json)")
    return json.loads(path.read_text())


def clean_partial(run: Path) -> set[str]:
    """Remove parts of batches whose ``cells`` part is missing; return the done cell keys."""
    done_batches = {part_key(p.name) for p in part_files(run / "cells")}
    for sub in ("rounds", "trace"):
        for p in part_files(run / sub):
            if part_key(p.name) not in done_batches:
                p.unlink()
    keys: set[str] = set()
    for p in part_files(run / "cells"):
        keys.update(pq.read_table(p, columns=["cell"]).column("cell").to_pylist())
    return keys


def write_manifest(run: Path, config: StudyConfig, settings: RunSettings,
                   dataset_dir: str | Path, n_cells: int, *,
                   learners: dict[str, Any], user: dict[str, Any],
                   people: dict[str, Any] | None = None) -> None:
    """``RUN/study.json`` (module docstring)."""
    atomic_write_json(run / "study.json", {
        **({"people": people} if people else {}),
        "config": config.to_dict(),
        "fingerprint": config.fingerprint(),
        "settings": settings.to_dict(),
        "coactive_version": __version__,
        "dataset": str(Path(dataset_dir).resolve()),
        "seed": config.seed,
        "seeds": list(config.seed_values()),
        "cells": n_cells,
        "learners": learners,
        "user": user,
    })


__all__ = [
    "KEY_COLUMNS", "MMP_GRID_DIR", "SELECTED_BATCH", "clean_partial", "grid_dir", "read_cells",
    "read_rounds", "read_study", "read_trace", "write_batch", "write_manifest", "write_selected",
    "write_tables",
]
