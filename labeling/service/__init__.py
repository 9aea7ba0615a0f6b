"""The labelling web service: people rate, re-rank and compare rendered trajectories.

- :mod:`labeling.service.app`: the FastAPI application (``create_app``) and its HTTP API;
- :mod:`labeling.service.store`: the durable label store (write-ahead log with group commit,
  flushed into Parquet part files of the dataset's ``labels`` and ``feedback`` tables);
- :mod:`labeling.service.assign`: who gets which trajectory next (k distinct ratings each,
  leases that expire);
- :mod:`labeling.service.auth`: labeller tokens (only their hashes are stored);
- :mod:`labeling.service.agreement`: counts and Krippendorff's alpha (ordinal);
- :mod:`labeling.service.catalog`: the trajectories on offer, read from the ``renders`` table.
"""

from __future__ import annotations

__all__ = ["agreement", "app", "assign", "auth", "catalog", "store"]
