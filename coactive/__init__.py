"""coactive: learning robot trajectory preferences from coactive feedback.

The top-level package holds what every stage shares: the version, the error hierarchy,
seeding helpers and the command line. Each pipeline stage is its own package
(``simulation``, ``datasets``, ``labeling``, ``learners``, ``reports``).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("coactive")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0"

__all__ = ["__version__"]
