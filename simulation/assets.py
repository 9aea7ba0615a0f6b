"""Where the Baxter model lives, and a copy of its URDF that loaders can read as it is.

``example-robot-data`` ships ``baxter.urdf`` with ``package://example-robot-data/...`` mesh
paths. SAPIEN's URDF loader does not resolve ``package://``, so :func:`baxter_urdf` writes a
copy with absolute mesh paths into a per-user cache (atomically, so concurrent Ray workers
never read a half-written file) and returns its path. Pinocchio reads the same copy.
"""

from __future__ import annotations

import hashlib
import os
import sysconfig
from functools import lru_cache
from pathlib import Path

from coactive.atomic import atomic_write_text
from coactive.errors import CoactiveError

_REL_URDF = "example-robot-data/robots/baxter_description/urdf/baxter.urdf"


@lru_cache(maxsize=1)
def share_dir() -> Path:
    """``site-packages/cmeel.prefix/share`` of the installed ``example-robot-data``."""
    candidates = [Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share"]
    try:  # pragma: no cover - depends on how the wheel was installed
        import cmeel  # type: ignore[import-not-found]

        candidates.append(Path(cmeel.__file__).resolve().parent.parent / "cmeel.prefix" / "share")
    except Exception:
        pass
    for c in candidates:
        if (c / _REL_URDF).is_file():
            return c
    raise CoactiveError(
        "the Baxter model was not found: install the project (pip install -e .), which pulls "
        f"in example-robot-data; looked in {[str(c) for c in candidates]}"
    )


def original_urdf() -> Path:
    """The URDF as shipped, with ``package://`` mesh paths."""
    return share_dir() / _REL_URDF


def cache_dir() -> Path:
    """Per-user cache for derived assets (resolved URDFs, decimated meshes)."""
    base = os.environ.get("COACTIVE_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "coactive"
    )
    path = Path(base)
    path.mkdir(parents=True, exist_ok=True)
    return path


@lru_cache(maxsize=1)
def baxter_urdf() -> Path:
    """A copy of ``baxter.urdf`` whose mesh paths are absolute file paths."""
    src = original_urdf()
    text = src.read_text().replace("package://", str(share_dir()) + "/")
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    out = cache_dir() / f"baxter-{digest}.urdf"
    if not out.is_file():
        atomic_write_text(out, text)
    return out


__all__ = ["atomic_write_text", "baxter_urdf", "cache_dir", "original_urdf", "share_dir"]
