"""The layout of the feature vector phi(x, y) = [phi_O | phi_E] (paper section 4).

Declared once here so that features, datasets, learners and reports agree on it.

- phi_O, object-object interactions (section 4.1): 6 x 6 x 4 = 144, indexed
  ``[p, q, f]`` with p the attribute of the surrounding object o_k, q the attribute of the
  carried item, f in (dx, dy, dz, below), flattened in C order.
- phi_E (section 4.2), 75, in the paper's concatenation order: object-environment (20),
  object-trajectory (28), robot-arm (27). The order within each group, and one name per column,
  are documented in :mod:`coactive.simulation.features` (``feature_names()``).
"""

from __future__ import annotations

from coactive.errors import ConfigError
from coactive.simulation.tasks import ATTRIBUTES

N_ATTR = len(ATTRIBUTES)
OO_EDGE_FEATURES: tuple[str, ...] = ("dx", "dy", "dz", "below")
PHI_O_DIM = N_ATTR * N_ATTR * len(OO_EDGE_FEATURES)  # 144
OBJ_ENV_DIM = 20
OBJ_TRAJ_DIM = 28
ROBOT_ARM_DIM = 27
PHI_E_DIM = OBJ_ENV_DIM + OBJ_TRAJ_DIM + ROBOT_ARM_DIM  # 75
PHI_DIM = PHI_O_DIM + PHI_E_DIM  # 219

FEATURE_GROUPS: dict[str, slice] = {
    "object-object": slice(0, PHI_O_DIM),
    "object-environment": slice(PHI_O_DIM, PHI_O_DIM + OBJ_ENV_DIM),
    "object-trajectory": slice(PHI_O_DIM + OBJ_ENV_DIM, PHI_O_DIM + OBJ_ENV_DIM + OBJ_TRAJ_DIM),
    "robot-arm": slice(PHI_O_DIM + OBJ_ENV_DIM + OBJ_TRAJ_DIM, PHI_DIM),
}
"""Named groups over the full vector; TPP on one group uses ``phi[:, FEATURE_GROUPS[name]]``."""

GROUP_NAMES: tuple[str, ...] = (
    "object-object",
    "robot-arm",
    "object-trajectory",
    "object-environment",
)
"""The order of the paper's Table 1 rows."""


def group_slice(name: str) -> slice:
    """The slice of group ``name``; ``all`` gives the whole vector."""
    if name == "all":
        return slice(0, PHI_DIM)
    try:
        return FEATURE_GROUPS[name]
    except KeyError:
        raise ConfigError(
            f"unknown feature group {name!r}; known: all, {', '.join(GROUP_NAMES)}"
        ) from None


__all__ = [
    "FEATURE_GROUPS",
    "GROUP_NAMES",
    "N_ATTR",
    "OBJ_ENV_DIM",
    "OBJ_TRAJ_DIM",
    "OO_EDGE_FEATURES",
    "PHI_DIM",
    "PHI_E_DIM",
    "PHI_O_DIM",
    "ROBOT_ARM_DIM",
    "group_slice",
]
