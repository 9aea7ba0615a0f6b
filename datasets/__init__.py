"""datasets stage: the Parquet tables between stages (schemas, atomic I/O, the dataset
directory) and the ``coactive generate`` pipeline that builds them on Ray.

Heavy pieces (Ray, the planner) are imported only by :mod:`coactive.datasets.build` when it runs.
"""

from coactive.datasets.build import GenerateReport, generate
from coactive.datasets.candidates import CandidateSet
from coactive.datasets.dataset import Dataset
from coactive.datasets.schemas import (
    SCHEMA_VERSIONS,
    schema,
    table_to_trajectories,
    trajectories_to_table,
)

__all__ = [
    "SCHEMA_VERSIONS",
    "CandidateSet",
    "Dataset",
    "GenerateReport",
    "generate",
    "schema",
    "table_to_trajectories",
    "trajectories_to_table",
]
