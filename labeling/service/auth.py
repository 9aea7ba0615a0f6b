"""Labeller tokens.

``DIR/labellers.json`` lists the labellers of a dataset: their name, whether they are an
admin, and the SHA-256 of their token. The token itself is printed once, when the labeller is
added, and never stored: whoever reads the file cannot label as someone else. Tokens are 32
random bytes, so a plain (unsalted) hash is enough to make them unguessable from the file.

The server attributes every label to the labeller the token belongs to; it never takes a name
from the request.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import re
import secrets
import threading
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from coactive.datasets.io import atomic_write_json
from coactive.errors import ConfigError, DatasetError

REGISTRY_NAME = "labellers.json"
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.@-]{0,63}$")
ADMIN_NAME = "admin"
"""The name of the identity behind ``--admin-token`` (it can read statistics, not label)."""


@dataclass(frozen=True)
class Labeller:
    """Who a token belongs to."""

    name: str
    """The name labels are attributed to (the ``labeller`` column)."""
    admin: bool = False
    """Whether this labeller may read per-labeller progress and agreement."""
    can_label: bool = True
    """False for the ``--admin-token`` identity, which only reads statistics."""


def token_hash(token: str) -> str:
    """Hex SHA-256 of a token (what the registry stores)."""
    return hashlib.sha256(token.encode("utf-8", "surrogatepass")).hexdigest()


def registry_path(dataset_dir: str | os.PathLike[str]) -> Path:
    return Path(dataset_dir) / REGISTRY_NAME


def _read(path: Path) -> list[dict]:
    if not path.exists():
        return []
    try:
        data = json.loads(path.read_text())
        entries = data["labellers"]
        if not isinstance(entries, list):
            raise TypeError
        return entries
    except (ValueError, KeyError, TypeError):
        raise DatasetError(f"{path} is not a labeller registry ({{'labellers': [...]}})") from None


def add_labeller(dataset_dir: str | os.PathLike[str], name: str, *, admin: bool = False) -> str:
    """Register labeller ``name`` in the dataset and return their new token (shown once)."""
    if not NAME_RE.match(name):
        raise ConfigError(
            f"labeller name must be 1-64 letters, digits or _.@- starting with a letter or "
            f"digit, got {name!r}"
        )
    if name == ADMIN_NAME:
        raise ConfigError(f"{ADMIN_NAME!r} is reserved for --admin-token")
    directory = Path(dataset_dir)
    if not directory.is_dir():
        raise DatasetError(f"dataset directory {directory} does not exist")
    path = registry_path(directory)
    entries = _read(path)
    if any(e.get("name") == name for e in entries):
        raise ConfigError(f"labeller {name!r} already exists in {path}")
    token = secrets.token_urlsafe(32)
    entries.append({
        "name": name,
        "admin": bool(admin),
        "token_sha256": token_hash(token),
        "created_at": datetime.now(UTC).isoformat(),
    })
    atomic_write_json(path, {"labellers": entries})
    return token


class Registry:
    """Token -> :class:`Labeller`, re-reading ``labellers.json`` when it changes, so labellers
    added while the server runs can start at once."""

    def __init__(self, dataset_dir: str | os.PathLike[str], admin_token: str | None = None):
        self.path = registry_path(dataset_dir)
        self._admin_hash = token_hash(admin_token) if admin_token else None
        self._by_hash: dict[str, Labeller] = {}
        self._stamp: tuple[int, int] | None = None
        self._lock = threading.Lock()
        self._reload()

    def _reload(self) -> None:
        try:
            st = self.path.stat()
            stamp = (st.st_mtime_ns, st.st_size)
        except FileNotFoundError:
            stamp = None
        if stamp == self._stamp and self._by_hash:
            return
        entries = _read(self.path)
        self._by_hash = {
            e["token_sha256"]: Labeller(name=e["name"], admin=bool(e.get("admin")))
            for e in entries
            if "token_sha256" in e and "name" in e
        }
        self._stamp = stamp

    def names(self) -> list[str]:
        with self._lock:
            self._reload()
            return sorted(lab.name for lab in self._by_hash.values())

    def authenticate(self, token: str) -> Labeller | None:
        """The labeller behind ``token``, or None."""
        h = token_hash(token)
        if self._admin_hash is not None and hmac.compare_digest(h, self._admin_hash):
            return Labeller(name=ADMIN_NAME, admin=True, can_label=False)
        with self._lock:
            found = self._by_hash.get(h)
            if found is None:
                self._reload()
                found = self._by_hash.get(h)
            return found


__all__ = ["ADMIN_NAME", "Labeller", "Registry", "add_labeller", "registry_path", "token_hash"]
