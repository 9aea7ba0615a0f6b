"""Researchers extend coactive from outside: the example plugin package (examples/coactive-extras)
adds a learner and a simulated user through entry points, with no file of coactive edited, and
they work everywhere a built-in does. Broken plugins are reported by name and break nothing.

The plugin is installed with ``pip install --no-deps --no-build-isolation --target DIR`` (the
stack is already installed: nothing is downloaded) and the commands run as subprocesses with
``DIR`` on ``PYTHONPATH``, so the entry points exist only for them and the rest of the suite
never sees the plugin.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import coactive.learners
import coactive.users
from coactive.errors import ConfigError, ContractError
from coactive.labeling import registry as users_registry
from coactive.learners import registry as learners_registry
from coactive.learners.tpp import TPP
from coactive.reports.study import read_rounds, read_study

REPO = Path(__file__).resolve().parents[1]
PLUGIN = REPO / "examples" / "coactive-extras"
COACTIVE = str(Path(sys.executable).with_name("coactive"))


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory):
    target = tmp_path_factory.mktemp("site")
    # built from a copy of its sources: a build in place leaves build/ and egg-info in the
    # repository, and a stale build/lib would be installed instead of the sources
    source = tmp_path_factory.mktemp("src") / PLUGIN.name
    shutil.copytree(PLUGIN, source, ignore=shutil.ignore_patterns("build", "*.egg-info"))
    res = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps",
                          "--no-build-isolation", "--no-index", "--target", str(target),
                          str(source)], capture_output=True, text=True, timeout=300,
                         cwd=tmp_path_factory.mktemp("build"))
    assert res.returncode == 0, res.stdout + res.stderr
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(target), str(REPO)]))
    return env


def _cli(env, *args, timeout=600):
    res = subprocess.run([COACTIVE, *args], env=env, capture_output=True, text=True,
                         timeout=timeout, cwd=REPO)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    return res.stdout


def test_the_plugin_is_listed_with_capabilities_and_origin(plugin_env):
    learners = json.loads(_cli(plugin_env, "learners", "list", "--json"))
    by_name = {r["name"]: r for r in learners["learners"]}
    assert by_name["eg"]["source"] == "entry point of coactive-extras"
    assert by_name["eg"]["label"] == "Exponentiated gradient"
    assert by_name["eg"]["capabilities"]["hindsight"] == {"eta": [0.03, 0.1, 0.3, 1.0]}
    assert by_name["eg-pretrained"]["pretrained"] and by_name["tpp"]["source"] == "built-in"
    assert not learners["errors"]
    users = json.loads(_cli(plugin_env, "users", "list", "--json"))
    bt = {r["name"]: r for r in users["users"]}["bradley-terry"]
    assert bt["capabilities"]["noise"] == {"beta": 12.0} and bt["capabilities"]["seeded"]
    assert "ok     eg: passes the learner contract" in _cli(plugin_env, "check", "learners",
                                                           "eg", "eg-pretrained")
    assert "ok     bradley-terry: passes the user contract" in _cli(
        plugin_env, "check", "users", "bradley-terry")


@pytest.mark.ray
def test_a_study_with_the_plugin_beside_tpp(plugin_env, tiny_dataset, tmp_path):
    run = tmp_path / "run"
    out = _cli(plugin_env, "study", "--dataset", str(tiny_dataset), "--out", str(run),
               "--preset", "table1", "--algorithms", "tpp,eg", "--user", "bradley-terry",
               "--rounds", "6", "--seeds", "2", "--noise", "0.1", "--tasks", "e01-eggs,h01-knife",
               "--workers", "2", "--report")
    assert "report:" in out
    df = read_rounds(run)
    assert set(df["algorithm"]) == {"tpp", "eg"} and set(df["user"]) == {"bradley-terry"}
    assert len(df) == 2 * 2 * 2 * 6
    # eta was chosen in hindsight over its declared grid, one grid directory per value
    for eta in (0.03, 0.1, 0.3, 1.0):
        assert (run / "mmp-grid" / f"C={eta:g}" / "cells").is_dir()
    study = read_study(run)
    assert study["learners"]["eg"]["source"] == "entry point of coactive-extras"
    md = (run / "report.md").read_text()
    assert "Exponentiated gradient" in md and "eta = " in md
    assert "TPP above Exponentiated gradient in mean nDCG@1" in md


def _ep(name: str, value: str, group: str) -> importlib.metadata.EntryPoint:
    return importlib.metadata.EntryPoint(name=name, value=value, group=group)


def test_broken_plugins_are_reported_by_name_and_the_rest_works():
    group = learners_registry.ENTRY_POINT_GROUP
    try:
        errors = learners_registry.load_plugins([
            _ep("no-such", "coactive_nowhere.mod:Learner", group),
            _ep("not-a-learner", "collections:OrderedDict", group),
            _ep("tpp", "coactive.learners.tpp:TPP", group),
        ])
        assert "ModuleNotFoundError" in errors["no-such"]
        assert "not a subclass of coactive.learners.Learner" in errors["not-a-learner"]
        assert "'tpp' is taken (built-in)" in errors["tpp"]
        with pytest.raises(ConfigError, match="the plugin of that name failed to load"):
            learners_registry.spec("no-such")
        assert isinstance(coactive.learners.make_learner("tpp"), TPP)  # the rest still works
    finally:
        for n in ("no-such", "not-a-learner", "tpp"):
            learners_registry._PLUGIN_ERRORS.pop(n, None)


class _Backwards(TPP):
    """Breaks the contract: ranks the worst first."""

    def rank(self, cs):
        return np.argsort(self.score(cs), kind="stable")


def test_in_process_registration_for_notebooks(tiny_dataset, tmp_path):
    from coactive.reports.study import load_config, run_study

    spec = coactive.learners.register("tpp-copy", TPP, label="TPP (a copy)")
    try:
        assert spec.source == "registered in-process"
        assert "tpp-copy" in learners_registry.names()
        assert "tpp-copy-pretrained" in learners_registry.names()
        with pytest.raises(ConfigError, match="taken"):
            coactive.learners.register("tpp-copy", TPP)
        cfg = load_config("table1", overrides=dict(algorithms=("tpp", "tpp-copy"), rounds=4,
                                                   seeds=1, tasks=("e01-eggs",)))
        run_study(cfg, tiny_dataset, tmp_path / "r", workers=-1, record=False)
        df = read_rounds(tmp_path / "r")
        a = df[df["algorithm"] == "tpp"]["ndcg1"].to_numpy()
        b = df[df["algorithm"] == "tpp-copy"]["ndcg1"].to_numpy()
        np.testing.assert_array_equal(a, b)  # the same learner under another name
    finally:
        coactive.learners.unregister("tpp-copy")
    coactive.learners.register("backwards", _Backwards)
    try:
        cfg = load_config("table1", overrides=dict(algorithms=("backwards",), rounds=2,
                                                   seeds=1, tasks=("e01-eggs",)))
        with pytest.raises(ContractError, match="learner 'backwards'.*breaks the learner "
                                                "contract.*descending"):
            run_study(cfg, tiny_dataset, tmp_path / "b", workers=-1, record=False)
    finally:
        coactive.learners.unregister("backwards")
    with pytest.raises(ConfigError, match="built-in"):
        coactive.learners.unregister("tpp")


def test_a_user_without_true_scores_is_refused(tiny_dataset, tmp_path):
    from coactive.labeling.base import UserCapabilities
    from coactive.labeling.preferences import LinearUser
    from coactive.reports.study import load_config, run_study

    class Opaque(LinearUser):
        capabilities = UserCapabilities(true_scores=False, seeded=True)

    coactive.users.register("opaque", Opaque)
    try:
        cfg = load_config("table1", overrides=dict(user="opaque", algorithms=("tpp",),
                                                   rounds=2, seeds=1, tasks=("e01-eggs",)))
        with pytest.raises(ConfigError, match="no true scores"):
            run_study(cfg, tiny_dataset, tmp_path / "o", workers=-1, record=False)
    finally:
        users_registry.unregister("opaque")


@pytest.mark.ray
def test_a_learner_registered_in_a_notebook_runs_on_ray(tiny_dataset, tmp_path):
    """Ray's workers do not run the driver's register() calls: the study ships each learner's
    registry entry with its data, so a notebook's learner (here chosen in hindsight, which the
    workers must look up too) works there as in this process."""
    from coactive.learners.mmp import MMPOnline
    from coactive.reports.study import load_config, run_study

    coactive.learners.register("mmp-notebook", MMPOnline, kwargs={"solver": "working-set"})
    try:
        cfg = load_config("table1", overrides=dict(algorithms=("mmp-notebook",), rounds=3,
                                                   seeds=1, tasks=("e01-eggs",),
                                                   mmp_c_grid=(0.1, 1.0)))
        run_study(cfg, tiny_dataset, tmp_path / "ray", workers=2, record=False)
        run_study(cfg, tiny_dataset, tmp_path / "local", workers=-1, record=False)
        a, b = read_rounds(tmp_path / "ray"), read_rounds(tmp_path / "local")
        assert set(a["algorithm"]) == {"mmp-notebook"}
        np.testing.assert_array_equal(a["ndcg1"], b["ndcg1"])
    finally:
        coactive.learners.unregister("mmp-notebook")
