"""``coactive.env``: the coactive interaction as a Gymnasium-style environment, for researchers
who run their own loop (a notebook, their own learner) instead of ``coactive study``.

:func:`make` builds a :class:`CoactiveEnv` over a dataset; ``reset(seed=...)`` gives the first
round's context and ``step(ranking)`` the user's answer. ``coactive study`` plays its cells
through the same class (:mod:`coactive.reports.study.env`, where it is documented), so the two
give identical rows for the same seeds.
"""

from __future__ import annotations

from coactive.reports.study.env import CoactiveEnv, Context, make

__all__ = ["CoactiveEnv", "Context", "make"]
