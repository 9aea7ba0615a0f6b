"""The labelling web service: people rate, re-rank and compare rendered trajectories.

- :mod:`coactive.labeling.service.app`: the FastAPI application (``create_app``) and its HTTP API;
- :mod:`coactive.labeling.service.models`: the API's request, answer and error bodies (what
  ``/openapi.json`` documents);
- :mod:`coactive.labeling.service.store`: the durable label store (write-ahead log with group
  commit, flushed into Parquet part files of the dataset's ``labels`` and ``feedback`` tables);
- :mod:`coactive.labeling.service.assign`: who gets which trajectory next (k distinct ratings each,
  leases that expire);
- :mod:`coactive.labeling.service.auth`: labeller tokens (only their hashes are stored);
- :mod:`coactive.labeling.service.agreement`: counts and Krippendorff's alpha (ordinal);
- :mod:`coactive.labeling.service.catalog`: the trajectories on offer, read from the ``renders``
  table.
"""

from __future__ import annotations

__all__ = ["agreement", "app", "assign", "auth", "catalog", "models", "store"]
