"""One error hierarchy for coactive; messages say what was expected and what was found."""

from __future__ import annotations


class CoactiveError(Exception):
    """Base class of every error coactive raises on purpose."""


class UnknownTaskError(CoactiveError, KeyError):
    """A task id that is not in the catalogue."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else "unknown task"


class UnreachablePoseError(CoactiveError):
    """Inverse kinematics found no collision-free arm configuration for a pose."""


class PlanningError(CoactiveError):
    """The planner found no valid trajectory within its time budget."""


class RenderingUnavailableError(CoactiveError):
    """No Vulkan device is available for SAPIEN rendering."""


class DatasetError(CoactiveError):
    """A dataset directory is missing, malformed or inconsistent."""


class SchemaVersionError(DatasetError):
    """A table was written with a schema version this code does not read."""


class ConfigError(CoactiveError, ValueError):
    """A configuration value (flag, config file entry, constructor argument) is invalid."""


class NotFittedError(CoactiveError, ValueError):
    """A learner was used before it had what it needs (for example, training data)."""


class ContractError(CoactiveError, AssertionError):
    """An implementation breaks an interface's contract (raised by the contract checkers)."""
