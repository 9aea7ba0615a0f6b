"""``coactive.users``: the registry of simulated users, for researchers adding their own.

The same functions as :mod:`coactive.labeling.registry` (where the registry lives, beside the
users it holds), under the short name notebooks use::

    import coactive.users
    coactive.users.register("my-user", MyPreferenceModel)
    coactive.users.specs()      # what is registered, with capabilities and origin

The base class of a user's preference model is :class:`coactive.labeling.base.PreferenceModel`,
its declared capabilities a :class:`coactive.labeling.base.UserCapabilities`.
"""

from __future__ import annotations

from coactive.labeling.base import PreferenceModel, UserCapabilities
from coactive.labeling.registry import (
    USER_NAMES,
    UserSpec,
    load_plugins,
    make_user_model,
    names,
    plugin_errors,
    register,
    spec,
    specs,
    unregister,
)

__all__ = [
    "USER_NAMES",
    "PreferenceModel",
    "UserCapabilities",
    "UserSpec",
    "load_plugins",
    "make_user_model",
    "names",
    "plugin_errors",
    "register",
    "spec",
    "specs",
    "unregister",
]
