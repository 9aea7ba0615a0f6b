"""coactive installs beside the ML stack people already have, editable and as a wheel.

The stage folders install under the ``coactive`` namespace (``coactive.datasets`` is the
repository's ``datasets/``), so Hugging Face's ``datasets`` -- here a stand-in top-level package
of that name, first on ``sys.path`` -- imports beside it. Everything runs as subprocesses from
outside the repository (inside it, the repository root on ``sys.path`` would hide a clash).

The wheel is built with ``pip wheel --no-build-isolation --no-deps`` and installed into a fresh
virtual environment that borrows the already installed dependencies (a ``.pth`` file naming
this environment's ``site-packages``), so nothing is downloaded; from it, ``coactive tasks`` and
a tiny ``coactive generate`` run, and the package data they need (the labelling page, the study
configs) is inside the wheel.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def hf_datasets(tmp_path_factory) -> Path:
    """A top-level ``datasets`` package standing in for Hugging Face's."""
    root = tmp_path_factory.mktemp("hf")
    (root / "datasets").mkdir()
    (root / "datasets" / "__init__.py").write_text(
        '"""Not coactive: a stand-in for Hugging Face datasets."""\nHUGGING_FACE = True\n')
    return root


def _env(hf: Path, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(hf)
    env.update(extra)
    return env


def _run(cmd: list[str], env: dict[str, str], cwd: Path, timeout: float = 600) -> str:
    res = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, f"{cmd}:\n{res.stdout[-2000:]}\n{res.stderr[-3000:]}"
    return res.stdout


PROBE = ("import datasets, coactive.datasets as cd, coactive.labeling.service.app as app; "
         "assert datasets.HUGGING_FACE; assert cd.Dataset.__module__ == "
         "'coactive.datasets.dataset'; assert (app.STATIC_DIR / 'index.html').is_file(); "
         "print(cd.__file__)")


def _beside_hf(python: Path, coactive: Path, hf: Path, tiny: Path, out: Path) -> str:
    env = _env(hf)
    where = _run([str(python), "-c", PROBE], env, out)
    assert "--dataset" in _run([str(coactive), "study", "--help"], env, out)
    _run([str(coactive), "study", "--dataset", str(tiny), "--out", str(out / "run"),
          "--preset", "table1", "--algorithms", "tpp,geometric", "--seeds", "1", "--rounds",
          "2", "--tasks", "e01-eggs", "--workers", "-1", "--no-record"], env, out)
    assert (out / "run" / "rounds").is_dir()
    return where


def test_the_editable_install_imports_beside_another_datasets(hf_datasets, tiny_dataset,
                                                              tmp_path):
    where = _beside_hf(Path(sys.executable), Path(sys.executable).with_name("coactive"),
                       hf_datasets, tiny_dataset, tmp_path)
    assert where.strip() == str(REPO / "datasets" / "__init__.py")


@pytest.fixture(scope="module")
def wheel_venv(tmp_path_factory) -> Path:
    dist = tmp_path_factory.mktemp("dist")
    # built from a copy: setuptools writes build/ and *.egg-info into the tree it builds
    src = tmp_path_factory.mktemp("src") / "coactive"
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(
        ".venv", ".git", "build", "*.egg-info", "__pycache__", "demo-output", "data", "runs"))
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
          "-w", str(dist), str(src)], dict(os.environ), tmp_path_factory.mktemp("build"))
    (whl,) = dist.glob("coactive-*.whl")
    names = zipfile.ZipFile(whl).namelist()
    for data in ("coactive/labeling/service/static/index.html",
                 "coactive/labeling/service/static/app.js",
                 "coactive/reports/configs/investigate-mmp-noise.toml",
                 "coactive/datasets/schemas.py", "coactive/simulation/planner.py"):
        assert data in names, data
    assert not any(n.startswith(("datasets/", "simulation/", "tests/")) for n in names)
    # every package of the source tree is in the wheel (pyproject lists them one by one)
    stages = {"coactive": "coactive", "simulation": "coactive/simulation",
              "datasets": "coactive/datasets", "labeling": "coactive/labeling",
              "learners": "coactive/learners", "reports": "coactive/reports"}
    for folder, installed in stages.items():
        for init in (REPO / folder).rglob("__init__.py"):
            rel = init.relative_to(REPO / folder).as_posix()
            assert f"{installed}/{rel}" in names, f"{folder}/{rel} is missing from the wheel"
    venv = tmp_path_factory.mktemp("venv") / "fresh"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], dict(os.environ), venv.parent)
    site = Path(sysconfig.get_path("purelib", vars={"base": str(venv), "platbase": str(venv)}))
    # The dependencies already installed here, without this environment's (editable) coactive:
    # the site-packages path, and the start-up hooks its packages need (pinocchio's cmeel
    # prefix), i.e. every .pth file but the editable install's. "_" sorts first, so the path
    # is there when the hooks import from it.
    here = Path(sysconfig.get_path("purelib"))
    (site / "_borrowed.pth").write_text(f"{here}\n")
    for pth in here.glob("*.pth"):
        if not pth.name.startswith("__editable__"):
            (site / pth.name).write_text(pth.read_text())
    _run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "--no-deps",
          "--no-index", str(whl)], dict(os.environ), venv.parent)
    return venv


def test_the_wheel_runs_tasks_and_generate_from_a_fresh_venv(wheel_venv, hf_datasets, tmp_path):
    py, cli = wheel_venv / "bin" / "python", wheel_venv / "bin" / "coactive"
    env = _env(hf_datasets)
    where = _run([str(py), "-c", PROBE], env, tmp_path)
    assert str(wheel_venv) in where and str(REPO) not in where
    assert "m01-cereal" in _run([str(cli), "tasks"], env, tmp_path)
    out = _run([str(cli), "generate", "--out", str(tmp_path / "ds"), "--tasks", "m01-cereal",
                "--per-task", "2", "--workers", "1", "--no-progress"], env, tmp_path)
    assert "1 tasks built" in out


def test_the_wheel_imports_beside_another_datasets(wheel_venv, hf_datasets, tiny_dataset,
                                                   tmp_path):
    where = _beside_hf(wheel_venv / "bin" / "python", wheel_venv / "bin" / "coactive",
                       hf_datasets, tiny_dataset, tmp_path)
    assert str(wheel_venv) in where
