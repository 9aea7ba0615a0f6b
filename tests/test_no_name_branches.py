"""No learner or user name decides a branch outside the module that defines it.

The study runner, the report, the recording and the command line must treat a plugin's learner
or user exactly as a built-in: what they need to know is a declared capability
(:mod:`coactive.learners.registry`, :mod:`coactive.labeling.registry`). This test walks the
syntax trees of those modules (not a grep: strings in docstrings and messages are fine) and
fails on a learner or user name, or a fragment of one such as ``"-pretrained"`` or ``"tpp:"``,
used as

- an operand of a comparison (``==``, ``!=``, ``in``, ``not in``, ``is``), alone or inside a
  tuple, list or set literal;
- the argument of ``str.startswith`` / ``endswith`` / ``removeprefix`` / ``removesuffix``;
- a key of a dict literal, or a constant subscript (``styles["tpp"]``);
- a ``match`` case pattern.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from coactive.labeling.registry import USER_NAMES
from coactive.learners.registry import LEARNER_NAMES, PRETRAINED_SUFFIX

REPO = Path(__file__).resolve().parents[1]

CHECKED = sorted({
    *REPO.glob("reports/**/*.py"),
    *REPO.glob("coactive/*.py"),
    *REPO.glob("*/cli.py"),
    REPO / "labeling/service_cli.py",
    REPO / "datasets/build.py",
    *REPO.glob("labeling/service/*.py"),
} - {REPO / "reports/presets.py"})
"""The runner, report, recording and CLI modules (reports/presets.py is the presets' data:
the experiments it declares name their learners, and nothing branches there)."""

NAMES = frozenset(LEARNER_NAMES) | frozenset(USER_NAMES)

ORDINARY_WORDS = frozenset({"ratings"})
"""User names that are also ordinary words of the service's JSON (``"ratings"``: the rating
counts of ``/api/stats`` and ``labels stats``). As a dict key or a constant subscript they are
that word, not the user; in a comparison, a ``startswith`` or a ``match`` they still count."""


def is_name(value: object) -> bool:
    """A learner or user name, or a prefix/suffix fragment of one (``tpp:``, ``-pretrained``)."""
    if not isinstance(value, str) or not value:
        return False
    if value in NAMES or value == PRETRAINED_SUFFIX:
        return True
    if value[-1] in ":-" and any(n.startswith(value) for n in NAMES):
        return True
    return value[0] in ":-" and any(n.endswith(value) for n in NAMES)


def _constants(node: ast.AST) -> list[str]:
    if isinstance(node, ast.Constant):
        return [node.value] if isinstance(node.value, str) else []
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return [v for elt in node.elts for v in _constants(elt)]
    return []


def offences(source: str) -> list[tuple[int, str]]:
    """(line, what) for each name used in a branch of ``source``."""
    out: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        found: list[tuple[str, str]] = []
        if isinstance(node, ast.Compare):
            for operand in (node.left, *node.comparators):
                found += [("comparison", v) for v in _constants(operand)]
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and \
                node.func.attr in ("startswith", "endswith", "removeprefix", "removesuffix"):
            for arg in node.args:
                found += [(node.func.attr, v) for v in _constants(arg)]
        elif isinstance(node, ast.Dict):
            found += [("dict key", v) for k in node.keys if k is not None
                      for v in _constants(k) if v not in ORDINARY_WORDS]
        elif isinstance(node, ast.Subscript):
            found += [("subscript", v) for v in _constants(node.slice)
                      if v not in ORDINARY_WORDS]
        elif isinstance(node, ast.MatchValue):
            found += [("match case", v) for v in _constants(node.value)]
        out += [(node.lineno, f"{kind} on {v!r}") for kind, v in found if is_name(v)]
    return out


def test_the_walker_finds_what_it_must():
    """The checker itself, on code that does what the rule forbids (and on code that does not)."""
    bad = """
if algorithm == "tpp": pass
if name.endswith("-pretrained"): pass
if a in ("manual", "geometric"): pass
styles = {"mmp-online": "--"}
x = gains["expert"]
if user != "linear": pass
match cell.algorithm:
    case "oracle-svm": pass
if name.startswith("tpp:"): pass
"""
    found = offences(bad)
    assert sorted(line for line, _ in found) == [2, 3, 4, 4, 5, 6, 7, 9, 10], found
    assert [line for line, _ in offences('if user == "ratings": pass\n')] == [1]
    good = '''
"""Docstrings may say tpp and expert."""
if spec.capabilities.online: pass
raise ValueError(f"unknown learner {name!r}; try 'tpp'")
learner = make_learner("tpp")
stats = {"ratings": 3}
n = stats["ratings"]
'''
    assert offences(good) == []


@pytest.mark.parametrize("path", CHECKED, ids=lambda p: str(p.relative_to(REPO)))
def test_no_name_branches(path):
    found = offences(path.read_text())
    assert not found, "\n".join(f"{path.relative_to(REPO)}:{line}: {what}"
                                for line, what in found)


def test_the_modules_are_there():
    """The walk covers the runner, the report and the command line (a path typo would make
    the parametrised test vacuous)."""
    rel = {str(p.relative_to(REPO)) for p in CHECKED}
    for must in ("reports/study/runner.py", "reports/study/rounds.py", "reports/report.py",
                 "reports/cli.py", "coactive/cli.py", "labeling/cli.py", "learners/cli.py"):
        assert must in rel
