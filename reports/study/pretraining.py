"""Pre-training on people's feedback: ``pretrain_from`` (``--pretrain-from``) ``human`` or
``human:NAME``.

By default (``simulated``) a pre-trained learner plays the study's interaction with the
study's user on its training tasks first. With a human source it instead replays the
labelling service's events on those tasks (the ``feedback`` table, ``source = "human"``),
task by task in event order, as :mod:`coactive.labeling.judgements` reads them: a re-rank
updates on the task's whole candidate set with the top shown and the pick as feedback (TPP
moves by phi(pick) - phi(top); MMP-online, as the paper does, takes the pick as better than
every candidate of the set); a side-by-side "better" or "worse" updates on the pair alone (the
winner beats only the other one, for every learner); "equal" and a re-rank with nothing better
give no record. ``pretrain_on`` still chooses the tasks. The study records how many events of
which kind were used (``study.json``, ``people.pretraining``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from coactive.labeling.judgements import count_events, judgements, training_records
from coactive.labeling.sources import parse_source, read_feedback


def human_pretraining(pretrain_from: str, dataset: Any, sets: Mapping[str, Any],
                      train_ids: Mapping[str, Sequence[str]]
                      ) -> tuple[dict[str, tuple], dict[str, Any]]:
    """(task id -> pre-training records, a summary for the report) of ``pretrain_from``'s
    events on the study's training tasks (``sets``: the scaled candidate sets)."""
    src = parse_source(pretrain_from, what="pretrain_from", allowed=("human",))
    tasks = sorted({t for ids in train_ids.values() for t in ids})
    fb = read_feedback(dataset.path)
    if fb.num_rows:
        import pyarrow as pa
        import pyarrow.compute as pc

        fb = fb.filter(pc.is_in(fb.column("task_id"), value_set=pa.array(tasks, pa.string())))
    records = training_records(judgements(fb, src), {t: sets[t] for t in tasks if t in sets})
    out = {t: tuple(r) for t, r in records.items()}
    summary = {"source": src.text, "training_tasks": tasks, "events": count_events(fb, src),
               "records": {t: len(r) for t, r in out.items()},
               "records_total": int(sum(len(r) for r in out.values()))}
    return out, summary


__all__ = ["human_pretraining"]
