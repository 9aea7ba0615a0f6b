import numpy as np
import pytest

from coactive.errors import NotFittedError
from coactive.learners import FeatureScaler
from coactive.simulation.feature_layout import PHI_DIM


def test_scales_to_unit_std_and_leaves_constant_dims(candidate_sets, rng):
    sets = candidate_sets
    for cs in sets:
        cs.phi[:, 5] = 3.0  # constant indicator (frozen dataclass, writable array: test only)
        cs.phi[:, 7] *= 100.0  # a dimension in centimetres
    sc = FeatureScaler()
    out = sc.fit_transform(sets)
    X = np.vstack([cs.phi for cs in out])
    assert sc.scale_[5] == 1.0 and np.all(X[:, 5] == 3.0)
    np.testing.assert_allclose(np.delete(X.std(axis=0), 5), 1.0)
    assert out[0].trajectories is sets[0].trajectories and out[0].task is sets[0].task
    fb = rng.normal(size=PHI_DIM)
    np.testing.assert_allclose(sc.transform_phi(fb), fb / sc.scale_)


def test_needs_fit(candidate_sets):
    with pytest.raises(NotFittedError):
        FeatureScaler().transform(candidate_sets[0])
