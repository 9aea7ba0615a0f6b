"""An example coactive plugin: a learner and a simulated user coactive lacks.

- :class:`~coactive_extras.learners.ExponentiatedGradient`: the exponentiated-gradient
  coactive learner (multiplicative updates), entry point ``eg``;
- :class:`~coactive_extras.users.BradleyTerryUser`: a user whose choices follow a
  Bradley-Terry model over a few interpretable properties of the motion, entry point
  ``bradley-terry``.
"""

from coactive_extras.learners import ExponentiatedGradient
from coactive_extras.users import BradleyTerryUser

__all__ = ["BradleyTerryUser", "ExponentiatedGradient"]
