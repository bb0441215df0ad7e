# Copyright 2026 ccoc_ros developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Random control matrices: moments from scipy.stats, validation, sampling."""

from ccoc_ros.errors import ConfigError, DimensionError
from ccoc_ros.model.random_model import (
    column_multipliers, covariance_model, Distribution, psd_factor)
import numpy as np
import pytest


def test_paper_moments():
    g = Distribution.from_config({'family': 'gamma', 'a': 1000, 'scale': 1e-3}, 'd').frozen()
    assert g.mean() == pytest.approx(1.0) and g.var() == pytest.approx(1e-3)
    b = Distribution.from_config({'family': 'beta', 'a': 152, 'b': 8}, 'd').frozen()
    assert b.mean() == pytest.approx(0.95) and b.var() == pytest.approx(2.95031e-4, rel=1e-5)


@pytest.mark.parametrize('cfg,match', [
    ({'family': 'no_such_law'}, 'unknown distribution'),
    ({'family': 'gamma'}, 'bad parameters'),
    ({'family': 't', 'df': 2}, 'finite non-negative variance'),
    ({'family': 'cauchy'}, 'finite'),
    ({'family': 'gamma', 'a': 'x'}, r'd\.a: expected a finite number'),
    ({'a': 3}, r'd\.family'),
    ('gamma', 'expected a mapping'),
])
def test_bad_distributions_are_named(cfg, match):
    with pytest.raises(ConfigError, match=match):
        Distribution.from_config(cfg, 'd')


@pytest.mark.parametrize('family,params', [
    ('gamma', {'a': 1000, 'scale': 1e-3}), ('beta', {'a': 152, 'b': 8}),
    ('normal', {'loc': 1, 'scale': 0.03}), ('uniform', {'loc': 0.9, 'scale': 0.2}),
    ('lognormal', {'s': 0.03}),
])
def test_column_multipliers_moments_match_samples(family, params):
    nominal = np.arange(1, 13, dtype=float).reshape(1, 4, 3).repeat(2, axis=0)
    dist = Distribution(family, params)
    model = column_multipliers(nominal, [0, 2], [[dist] * 3] * 2)
    xi = model.sample(np.random.default_rng(0), 200_000)
    assert xi.shape == (200_000, 2, 3)
    np.testing.assert_allclose(xi.mean(axis=0), model.mean, rtol=2e-3, atol=2e-3)
    np.testing.assert_allclose(xi[:, 0].var(axis=0), np.diag(model.cov[0]), rtol=3e-2)
    mats = model.matrices(xi[:5])
    np.testing.assert_allclose(mats[:, :, 1], np.broadcast_to(
        nominal[:, 1], (5, 2, 3)))  # row 1 fixed
    np.testing.assert_allclose(model.mean_matrix()[:, 0], nominal[:, 0] * model.mean)


def test_log_concavity_flags():
    assert Distribution('gamma', {'a': 1000, 'scale': 1e-3}).log_concave
    assert not Distribution('gamma', {'a': 0.5}).log_concave
    assert not Distribution('lognorm', {'s': 0.1}).log_concave


def test_covariance_model_with_correlations():
    mean = np.array([[[1.0, 0.5], [0.0, 2.0]]])
    cov = np.array([[[0.04, 0.01, 0, 0], [0.01, 0.09, 0, 0.02],
                   [0, 0, 0.01, 0], [0, 0.02, 0, 0.16]]])
    model = covariance_model(mean, cov)
    xi = model.sample(np.random.default_rng(3), 400_000)[:, 0]
    np.testing.assert_allclose(np.cov(xi.T), cov[0], atol=2e-3)
    np.testing.assert_allclose(model.mean_matrix(), mean)
    assert model.gaussian


def test_negative_variance_is_refused():
    mean = np.ones((1, 2, 1))
    with pytest.raises(ConfigError, match='positive semidefinite'):
        covariance_model(mean, np.array([[[1.0, 0.0], [0.0, -0.5]]]))
    with pytest.raises(ConfigError, match='symmetric'):
        covariance_model(mean, np.array([[[1.0, 0.3], [0.0, 1.0]]]))
    with pytest.raises(ConfigError, match='finite'):
        covariance_model(mean, np.array([[[np.inf, 0.0], [0.0, 1.0]]]))
    with pytest.raises(DimensionError):
        covariance_model(mean, np.eye(3)[None])


def test_psd_factor_of_a_singular_matrix():
    cov = np.array([[1.0, 1.0], [1.0, 1.0]])
    r = psd_factor(cov)
    np.testing.assert_allclose(r.T @ r, cov, atol=1e-12)
