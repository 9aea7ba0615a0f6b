"""The regret bound, on hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coactive.errors import ConfigError
from coactive.labeling.bound import average_regret, measured_R, regret_bound


def test_bound_hand_computed():
    xi = np.array([0.0, 2.0, 1.0, 0.0])
    b = regret_bound(None, R=3.0, norm_w=2.0, alpha=0.5, xi=xi)
    # T=1: 0/(0.5) + 2*3*2/(0.5*1) = 24; T=2: 2/(0.5*2) + 12/(0.5*sqrt 2)
    assert b[0] == pytest.approx(24.0)
    assert b[1] == pytest.approx(2.0 + 24.0 / math.sqrt(2))
    assert b[2] == pytest.approx(3.0 / 1.5 + 24.0 / math.sqrt(3))
    assert b[3] == pytest.approx(3.0 / 2.0 + 12.0)
    assert regret_bound(2, 3.0, 2.0, 0.5, xi).shape == (2,)
    # without slack the bound is 2 R ||w|| / (alpha sqrt T): slope -1/2 in log-log
    b0 = regret_bound(None, 1.0, 1.0, 1.0, np.zeros(100))
    slope = np.polyfit(np.log(np.arange(1, 101)), np.log(b0), 1)[0]
    assert slope == pytest.approx(-0.5)
    # halving alpha doubles it
    assert np.allclose(
        regret_bound(None, 1.0, 1.0, 0.5, xi), 2 * regret_bound(None, 1.0, 1.0, 1.0, xi)
    )


def test_measured_R_and_average_regret():
    phi = np.array([[3.0, 4.0], [1.0, 0.0], [0.0, -6.0]])
    assert measured_R(phi) == 6.0
    assert np.allclose(average_regret(np.array([3.0, 1.0, 2.0])), [3.0, 2.0, 2.0])


def test_bound_validation():
    with pytest.raises(ConfigError):
        regret_bound(None, 1.0, 1.0, 0.0, np.zeros(3))
    with pytest.raises(ConfigError):
        regret_bound(None, 1.0, 1.0, 1.0, np.array([-1.0]))
    with pytest.raises(ConfigError):
        regret_bound(5, 1.0, 1.0, 1.0, np.zeros(3))


def test_measured_R_with_a_center_is_the_translated_norm():
    phi = np.array([[3.0, 4.0], [5.0, 4.0]])
    assert measured_R(phi, center=np.array([4.0, 4.0])) == 1.0
    assert measured_R(phi, center=phi.mean(axis=0)) < measured_R(phi)
    with pytest.raises(ConfigError):
        measured_R(phi, center=np.zeros(3))
