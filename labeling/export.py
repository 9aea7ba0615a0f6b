"""Preferences for other tools: ``coactive labels export --format jsonl|pairs``.

Both formats hold the judgements of the ``feedback`` table, human and simulated
(:mod:`coactive.labeling.judgements`: a re-rank's pick beats the top shown; a side-by-side's
winner beats the other, ``equal`` is preference 0.5; a re-rank with nothing better says
nothing and is left out).

``jsonl``: one JSON object per line: ``event_id, task_id, kind, source, labeller, first,
second, preference`` (the probability that ``first`` is preferred to ``second``),
``created_at``, and ``phi_first`` / ``phi_second``: the trajectories' 219 features (null for a
trajectory without features, such as a zero-G edit).

``pairs``: a Parquet table in the layout of imitation's ``PreferenceDataset`` (fragment pairs
and the probability that the first is preferred): one row per pair with ``fragment1_id``,
``fragment2_id``, ``fragment1_obs`` / ``fragment2_obs`` (per waypoint the 7 joint angles and the
item's pose x y z qw qx qy qz, shape (N, 14)), ``preference`` (float32) and the event's
``event_id, task_id, kind, source, labeller, created_at``. Pairs whose trajectories the
dataset does not hold are left out (and counted). Loading it into imitation needs no coactive
(and coactive does not depend on imitation, which pulls in torch)::

    import numpy as np, pyarrow.parquet as pq
    from imitation.algorithms.preference_comparisons import PreferenceDataset
    from imitation.data.types import TrajectoryWithRew

    def fragment(obs):
        obs = np.asarray(obs, dtype=np.float32)
        return TrajectoryWithRew(obs=obs, acts=np.diff(obs[:, :7], axis=0), infos=None,
                                 terminal=True, rews=np.zeros(len(obs) - 1, np.float32))

    rows = pq.read_table("pairs.parquet").to_pylist()
    data = PreferenceDataset()
    data.push([(fragment(r["fragment1_obs"]), fragment(r["fragment2_obs"])) for r in rows],
              np.array([r["preference"] for r in rows], dtype=np.float32))

:func:`read_jsonl` and :func:`read_pairs` read them back as judgements.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from coactive.atomic import atomic_write_bytes
from coactive.datasets.io import write_parquet_atomic
from coactive.errors import ConfigError
from coactive.labeling.judgements import Judgement, from_dict, judgement_dict, judgements

FORMATS: tuple[str, ...] = ("jsonl", "pairs")

PAIRS_SCHEMA = pa.schema([
    ("event_id", pa.string()), ("task_id", pa.string()), ("kind", pa.string()),
    ("source", pa.string()), ("labeller", pa.string()), ("created_at", pa.string()),
    ("fragment1_id", pa.string()), ("fragment2_id", pa.string()),
    ("fragment1_obs", pa.list_(pa.list_(pa.float64(), 14))),
    ("fragment2_obs", pa.list_(pa.list_(pa.float64(), 14))),
    ("preference", pa.float32()),
], metadata={b"coactive.export": b"pairs", b"coactive.version": b"1"})


@dataclass(frozen=True)
class Exported:
    """What an export wrote."""

    path: Path
    """The file."""
    written: int
    """Judgements (lines or pairs) written."""
    left_out: int
    """Judgements left out (pairs: trajectories the dataset does not hold)."""


def _phi(dataset) -> dict[str, list[float]]:
    from coactive.datasets.schemas import table_to_phi

    feats = dataset.read_features()
    if feats.num_rows == 0:
        return {}
    ids, phi = table_to_phi(feats)
    return {i: [float(x) for x in row] for i, row in zip(ids, phi, strict=True)}


def export_jsonl(dataset, out: str | os.PathLike[str],
                 items: Sequence[Judgement] | None = None) -> Exported:
    """Write the dataset's judgements (or ``items``) as JSON lines to ``out``, atomically."""
    from coactive.labeling.sources import read_feedback

    items = judgements(read_feedback(dataset.path)) if items is None else list(items)
    phi = _phi(dataset)
    buf = io.StringIO()
    for j in items:
        d = judgement_dict(j)
        d["phi_first"], d["phi_second"] = phi.get(j.first), phi.get(j.second)
        buf.write(json.dumps(d, sort_keys=True) + "\n")
    atomic_write_bytes(Path(out), buf.getvalue().encode())
    return Exported(Path(out), len(items), 0)


def export_pairs(dataset, out: str | os.PathLike[str],
                 items: Sequence[Judgement] | None = None) -> Exported:
    """Write the dataset's judgements (or ``items``) as imitation-style pairs (Parquet)."""
    from coactive.datasets.io import part_files, part_name
    from coactive.labeling.sources import read_feedback

    items = judgements(read_feedback(dataset.path)) if items is None else list(items)
    tasks = sorted({j.task_id for j in items})
    have = {p.name for p in part_files(dataset.table_dir("trajectories"))}
    loadable = [t for t in tasks if part_name(t) in have]
    obs = {tr.trajectory_id: np.hstack([tr.waypoints, tr.item_poses])
           for tr in (dataset.read_trajectories(loadable) if loadable else [])}
    rows, left_out = [], 0
    for j in items:
        if j.first not in obs or j.second not in obs:
            left_out += 1
            continue
        rows.append({"event_id": j.event_id, "task_id": j.task_id, "kind": j.kind,
                     "source": j.source, "labeller": j.labeller, "created_at": j.created_at,
                     "fragment1_id": j.first, "fragment2_id": j.second,
                     "fragment1_obs": obs[j.first].tolist(),
                     "fragment2_obs": obs[j.second].tolist(), "preference": j.preference})
    write_parquet_atomic(Path(out), pa.Table.from_pylist(rows, schema=PAIRS_SCHEMA))
    return Exported(Path(out), len(rows), left_out)


def export(dataset, out: str | os.PathLike[str], fmt: str) -> Exported:
    """:func:`export_jsonl` or :func:`export_pairs` (``fmt``)."""
    if fmt == "jsonl":
        return export_jsonl(dataset, out)
    if fmt == "pairs":
        return export_pairs(dataset, out)
    raise ConfigError(f"export format must be one of {FORMATS}, got {fmt!r}")


def read_jsonl(path: str | os.PathLike[str]) -> tuple[list[Judgement], dict[str, list[float]]]:
    """The judgements of a ``jsonl`` export, and the phi it carried (trajectory id -> 219)."""
    items, phi = [], {}
    for line in Path(path).read_text().splitlines():
        if not line.strip():
            continue
        d = json.loads(line)
        items.append(from_dict(d))
        for side in ("first", "second"):
            if d.get(f"phi_{side}") is not None:
                phi[d[side]] = d[f"phi_{side}"]
    return items, phi


def read_pairs(path: str | os.PathLike[str]) -> list[Judgement]:
    """The judgements of a ``pairs`` export."""
    rows = pq.read_table(path).to_pylist()
    return [Judgement(event_id=r["event_id"], task_id=r["task_id"], kind=r["kind"],
                      source=r["source"], labeller=r["labeller"], first=r["fragment1_id"],
                      second=r["fragment2_id"], preference=float(r["preference"]),
                      created_at=r["created_at"]) for r in rows]


__all__ = ["FORMATS", "PAIRS_SCHEMA", "Exported", "export", "export_jsonl", "export_pairs",
           "read_jsonl", "read_pairs"]
