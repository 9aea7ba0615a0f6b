"""Vendor the browser modules of the labelling page's 3D scene into the package's static files.

The page loads nothing from a CDN: three.js and urdf-loader are copied from their npm packages
(``npm pack NAME@VERSION``, npm's own client) into ``labeling/service/static/vendor/``, only the
ES modules the scene imports, each package with its licence. ``VENDOR.json`` there records the
versions, npm's integrity hash of each tarball, the SHA-256 of every copied file
(tests/labeling/service/test_scene.py checks the files against it) and where a file was moved
from in the package (``moved_from``).

Run from the repository root: ``python scripts/vendor_static.py`` (needs ``npm``). To upgrade,
change a version below, rerun, and run the browser tests.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

VENDOR = Path(__file__).resolve().parents[1] / "labeling" / "service" / "static" / "vendor"

PACKAGES = {
    "three": {
        "version": "0.187.0",
        "license": "MIT",
        "files": [
            "LICENSE",
            # as three/*.js: the repository ignores build/ folders (three.module.js imports
            # ./three.core.js, so the two stay side by side)
            ("build/three.module.js", "three.module.js"),  # WebGLRenderer
            ("build/three.core.js", "three.core.js"),
            "examples/jsm/controls/OrbitControls.js",
            "examples/jsm/controls/TransformControls.js",
            "examples/jsm/loaders/GLTFLoader.js",  # Baxter's decimated meshes are .glb
            "examples/jsm/utils/BufferGeometryUtils.js",  # imported by GLTFLoader
            "examples/jsm/utils/SkeletonUtils.js",  # imported by GLTFLoader
            "examples/jsm/renderers/CSS2DRenderer.js",  # the labels
        ],
    },
    "urdf-loader": {
        "version": "0.13.1",
        "license": "Apache-2.0",
        "files": ["src/URDFLoader.js", "src/URDFClasses.js"],
        # The npm package ships no licence file: the Apache-2.0 text from Debian's
        # common-licenses and the copyright line of the package's README.
        "license_text": "/usr/share/common-licenses/Apache-2.0",
        "notice": "urdf-loader (https://github.com/gkjohnson/urdf-loaders), version {version}, "
                  "from npm.\nCopyright © 2020 California Institute of Technology. "
                  "Licensed under the Apache License, Version 2.0 (LICENSE).\nUnmodified.\n",
    },
}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def main() -> int:
    record: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, spec in PACKAGES.items():
            out = subprocess.run(["npm", "pack", f"{name}@{spec['version']}", "--json"],
                                 cwd=tmp, check=True, capture_output=True, text=True)
            info = json.loads(out.stdout)[0]
            src = Path(tmp) / name
            with tarfile.open(Path(tmp) / info["filename"]) as tar:
                tar.extractall(src, filter="data")
            dest = VENDOR / name
            shutil.rmtree(dest, ignore_errors=True)
            files, moved = {}, {}
            for entry in spec["files"]:
                rel, to = entry if isinstance(entry, tuple) else (entry, entry)
                target = dest / to
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(src / "package" / rel, target)
                files[to] = sha256(target)
                if to != rel:
                    moved[to] = rel
            if "license_text" in spec:
                shutil.copyfile(spec["license_text"], dest / "LICENSE")
                (dest / "NOTICE").write_text(spec["notice"].format(version=spec["version"]))
                for rel in ("LICENSE", "NOTICE"):
                    files[rel] = sha256(dest / rel)
            record[name] = {"version": spec["version"], "license": spec["license"],
                            "npm_integrity": info["integrity"], "files": files,
                            "moved_from": moved}
    (VENDOR / "VENDOR.json").write_text(json.dumps(record, indent=2) + "\n")
    done = ", ".join(f"{n} {r['version']}" for n, r in record.items())
    print(f"vendored {done} into {VENDOR}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
