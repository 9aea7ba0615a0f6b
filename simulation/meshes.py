"""Visual-only copies of the Baxter URDF for rendering, optionally with decimated meshes.

Baxter's DAE visual meshes hold about 340k triangles (tens of thousands per link); on Mesa's
lavapipe that, not the pixel count, is what makes a frame slow. :func:`visual_urdf` writes a
copy of :func:`coactive.simulation.assets.baxter_urdf` whose ``<visual>`` meshes point at decimated
``.glb`` files (quadric decimation through trimesh and ``fast-simplification``). Only visuals
change: every ``<collision>`` element, joint and inertial is copied as it is, and the planner's
collision model (pinocchio + coal) never reads these files.

Both variants (``decimate=False`` too) also drop the two translucent red spheres Baxter's URDF
draws around its head (``collision_head_link_*``): they mark a collision volume, not a part of
the robot, and only clutter the picture.

The output lives in :func:`coactive.simulation.assets.cache_dir` under a directory named by a hash
of the source URDF, the mesh files' sizes and modification times, and the decimation settings.
It is built in a temporary directory and renamed into place, so a rerun is instant and two
processes building it at the same time never see a half-written copy.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from coactive.errors import ConfigError
from coactive.simulation.assets import baxter_urdf, cache_dir

_FORMAT_VERSION = 1
"""Bump when the output layout or the decimation recipe changes, to invalidate caches."""

_DROPPED_VISUAL_LINKS = ("collision_head_link_1", "collision_head_link_2")


@dataclass(frozen=True)
class DecimationSpec:
    """How much to simplify each visual mesh.

    Each file is split into its connected parts and each part is simplified on its own:
    decimating a whole file at once collapses its small, low-polygon parts first (Baxter's
    pedestal column, a 170-triangle tube, vanished that way), though they matter as much to
    the silhouette as the dense ones.
    """

    ratio: float = 0.03
    """Fraction of a part's triangles to keep."""
    keep_below: int = 150
    """Parts with at most this many triangles are kept as they are, and no part is
    simplified below it."""
    aggression: int = 5
    """``fast-simplification``'s aggressiveness (0-10); higher is faster and coarser."""

    def __post_init__(self) -> None:
        if not 0.0 < self.ratio <= 1.0:
            raise ConfigError(f"ratio must be in (0, 1], got {self.ratio}")
        if self.keep_below < 4:
            raise ConfigError(f"keep_below must be >= 4, got {self.keep_below}")
        if not 0 <= self.aggression <= 10:
            raise ConfigError(f"aggression must be in 0..10, got {self.aggression}")


DEFAULT_DECIMATION = DecimationSpec()


def _visual_meshes(root: ET.Element) -> list[ET.Element]:
    return [
        mesh
        for link in root.findall("link")
        for visual in link.findall("visual")
        for mesh in visual.findall("geometry/mesh")
    ]


def _cache_key(urdf_text: str, mesh_files: list[str], decimate: bool, spec: DecimationSpec) -> str:
    h = hashlib.sha1()
    h.update(json.dumps([_FORMAT_VERSION, decimate, asdict(spec)]).encode())
    h.update(urdf_text.encode())
    for f in sorted(set(mesh_files)):
        st = os.stat(f)
        h.update(f"{f}:{st.st_size}:{st.st_mtime_ns}".encode())
    return h.hexdigest()[:16]


def _main_color(scene) -> tuple[float, float, float, float]:
    """Face-area-weighted mean of the mesh file's material colours, RGBA in [0, 1]."""
    cols, weights = [], []
    for g in scene.geometry.values():
        c = None
        mat = getattr(g.visual, "material", None)
        if mat is not None and hasattr(mat, "main_color"):
            c = np.asarray(mat.main_color, dtype=float)
        elif hasattr(g.visual, "main_color"):
            c = np.asarray(g.visual.main_color, dtype=float)
        if c is not None:
            cols.append(c[:4] / 255.0)
            weights.append(float(g.area))
    if not cols:
        return (0.3, 0.3, 0.3, 1.0)
    mean = np.average(np.asarray(cols), axis=0, weights=np.asarray(weights) + 1e-12)
    return (float(mean[0]), float(mean[1]), float(mean[2]), 1.0)


def decimate_mesh_file(src: Path, spec: DecimationSpec = DEFAULT_DECIMATION):
    """Load ``src`` (any format trimesh reads) as one triangle mesh and simplify it.

    Returns ``(mesh, rgba)``: the simplified :class:`trimesh.Trimesh` in the file's own frame
    and the file's mean material colour.
    """
    import trimesh

    scene = trimesh.load(str(src), force="scene")
    rgba = _main_color(scene)
    mesh = scene.to_mesh()  # applies the file's node transforms
    # UVs and normals split vertices along seams; decimating such a mesh tears it apart.
    mesh.visual = trimesh.visual.ColorVisuals(mesh)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    parts = []
    for part in mesh.split(only_watertight=False):
        n = len(part.faces)
        target = max(spec.keep_below, int(round(n * spec.ratio)))
        if n > target:
            part = part.simplify_quadric_decimation(face_count=target, aggression=spec.aggression)
        parts.append(part)
    mesh = trimesh.util.concatenate(parts) if len(parts) > 1 else parts[0]
    mesh.remove_unreferenced_vertices()
    return mesh, rgba


def _build(out_dir: Path, root: ET.Element, decimate: bool, spec: DecimationSpec) -> None:
    """Write ``baxter_visual.urdf`` (and decimated meshes) into ``out_dir``."""
    for link in root.findall("link"):
        if link.get("name") in _DROPPED_VISUAL_LINKS:
            for visual in link.findall("visual"):
                link.remove(visual)
    if decimate:
        mesh_dir = out_dir / "meshes"
        mesh_dir.mkdir()
        done: dict[str, tuple[str, tuple[float, ...]]] = {}
        for link in root.findall("link"):
            for visual in link.findall("visual"):
                mesh_el = visual.find("geometry/mesh")
                if mesh_el is None:
                    continue
                src = mesh_el.get("filename", "")
                if src not in done:
                    mesh, rgba = decimate_mesh_file(Path(src), spec)
                    tag = hashlib.sha1(src.encode()).hexdigest()[:8]
                    name = f"{Path(src).stem}-{tag}.glb"
                    (mesh_dir / name).write_bytes(mesh.export(file_type="glb"))
                    done[src] = (str(mesh_dir / name), rgba)
                path, rgba = done[src]
                mesh_el.set("filename", path)
                if visual.find("material") is None:
                    # SAPIEN would fall back to the file's materials, which the .glb lacks.
                    mat = ET.SubElement(visual, "material", name=f"from-{Path(src).stem}")
                    ET.SubElement(mat, "color", rgba=" ".join(f"{c:.3f}" for c in rgba))
    text = ET.tostring(root, encoding="unicode")
    (out_dir / "baxter_visual.urdf").write_text(text)


@lru_cache(maxsize=4)
def visual_urdf(decimate: bool = True, spec: DecimationSpec = DEFAULT_DECIMATION) -> Path:
    """Path of a render-only Baxter URDF, decimated or with the original meshes.

    Built once per cache key into :func:`coactive.simulation.assets.cache_dir` (atomically); later
    calls and later processes reuse it.
    """
    src = baxter_urdf()
    text = src.read_text()
    root = ET.fromstring(text)
    files = [m.get("filename", "") for m in _visual_meshes(root)]
    missing = [f for f in files if not os.path.isfile(f)]
    if missing:
        raise ConfigError(f"visual meshes referenced by {src} are missing: {missing[:3]}")
    kind = "decimated" if decimate else "full"
    final = cache_dir() / f"baxter-visual-{kind}-{_cache_key(text, files, decimate, spec)}"
    target = final / "baxter_visual.urdf"
    if target.is_file():
        return target
    tmp = Path(tempfile.mkdtemp(dir=cache_dir(), prefix=f".{final.name}."))
    try:
        _build(tmp, root, decimate, spec)
        # The URDF names mesh files inside tmp; point them at the final directory instead.
        urdf_text = (tmp / "baxter_visual.urdf").read_text().replace(str(tmp), str(final))
        (tmp / "baxter_visual.urdf").write_text(urdf_text)
        try:
            os.rename(tmp, final)  # atomic; fails if another process got there first
        except OSError:
            if not target.is_file():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return target


def triangle_count(urdf: Path) -> int:
    """Total triangles of the visual meshes a URDF references (each use counted)."""
    import trimesh

    root = ET.parse(urdf).getroot()
    counts: dict[str, int] = {}
    total = 0
    for mesh_el in _visual_meshes(root):
        f = mesh_el.get("filename", "")
        if f not in counts:
            counts[f] = len(trimesh.load(f, force="mesh").faces)
        total += counts[f]
    return total


__all__ = [
    "DEFAULT_DECIMATION",
    "DecimationSpec",
    "decimate_mesh_file",
    "triangle_count",
    "visual_urdf",
]
