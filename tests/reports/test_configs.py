"""The study configs shipped in reports/configs load and describe the grid they say."""

from pathlib import Path

import pytest

from coactive.reports.study import build_grid, load_config

CONFIGS = sorted((Path(__file__).parents[2] / "reports" / "configs").glob("*.toml"))


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_shipped_config_loads(path):
    cfg = load_config(None, path)
    assert cfg.study == path.stem
    cells = build_grid(cfg, ["m01-cereal"])
    per_alg = len(cfg.alphas) * len(cfg.noises) * cfg.seeds
    expected = sum(len(cfg.mmp_c_grid) if a.startswith("mmp") else 1 for a in cfg.algorithms)
    assert len(cells) == expected * per_alg


def test_there_are_configs():
    assert len(CONFIGS) >= 2
