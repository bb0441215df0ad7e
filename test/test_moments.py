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

"""Exact moments of every G_ki x(k) against brute-force simulation of the dynamics."""

from ccoc_ros import load_scenario
from ccoc_ros.model.moments import Moments
import numpy as np
import pytest


def simulate(scenario, u, x0, xi, noise=None):
    """Roll the dynamics out sample by sample with the sampled B(k) (no moment algebra)."""
    mats = scenario.model.matrices(xi)                      # (S, N, n, m)
    x = np.broadcast_to(x0, (xi.shape[0], scenario.n)).copy()
    g = []
    for k in range(scenario.horizon):
        x = x @ scenario.a[k].T + np.einsum('snm,m->sn', mats[:, k], u[k])
        if noise is not None:
            x += noise[:, k]
        g.append(x @ scenario.g[k].T)
    return np.concatenate(g, axis=1)


@pytest.mark.parametrize('name', ['paper_gamma', 'paper_beta'])
def test_mean_and_std_match_sampling(name):
    sc = load_scenario(name)
    mo = Moments.of(sc)
    u = np.random.default_rng(0).uniform(-0.1, 0.1, size=(sc.horizon, sc.m))
    xi = sc.model.sample(np.random.default_rng(1), 200_000)
    g = simulate(sc, u, sc.x0, xi)
    np.testing.assert_allclose(g.mean(axis=0), mo.mean(u, sc.x0), atol=5e-3)
    np.testing.assert_allclose(g.std(axis=0), mo.std(u), rtol=1e-2, atol=1e-9)
    # The vectorised Monte Carlo path is the same algebra as the brute-force rollout.
    np.testing.assert_allclose(mo.realised(
        u, sc.x0, xi[:1000] - sc.model.mean), g[:1000], atol=1e-9)


def test_general_covariance_model_and_process_noise():
    cfg = {
        'dynamics': {'model': 'linear', 'A': [[1.0, 0.1], [0.0, 1.0]], 'B': [[0.0], [0.1]]},
        'horizon': 3, 'initial_state': [1.0, 0.0],
        'inputs': {'box': {'lower': [-1], 'upper': [1]}},
        'random_model': {'type': 'covariance', 'mean': [[0.01], [0.1]],
                         'covariance': [[4e-4, 1e-4], [1e-4, 9e-4]]},
        'process_noise': {'covariance': [[1e-4, 0.0], [0.0, 4e-4]]},
        'targets': [{'steps': [1, 2, 3], 'G': [[1.0, 0.0], [0.0, 1.0]], 'h': [2.0, 1.0]}],
    }
    sc = load_scenario(cfg)
    mo = Moments.of(sc)
    u = np.array([[0.5], [-0.3], [0.8]])
    rng = np.random.default_rng(5)
    xi = sc.model.sample(rng, 300_000)
    noise = rng.multivariate_normal(np.zeros(2), sc.noise_cov[0], size=(300_000, 3))
    g = simulate(sc, u, sc.x0, xi, noise)
    np.testing.assert_allclose(g.mean(axis=0), mo.mean(u, sc.x0), atol=2e-3)
    np.testing.assert_allclose(g.std(axis=0), mo.std(u), rtol=1e-2)
    assert np.all(mo.c > 0)
    realised = mo.realised(u, sc.x0, xi[:500] - sc.model.mean, noise[:500])
    np.testing.assert_allclose(realised, g[:500], atol=1e-12)


def test_paper_has_32_halfspaces_and_deterministic_x0_part(gamma):
    mo = Moments.of(gamma)
    assert mo.size == 32
    assert list(np.bincount(mo.step)[1:]) == [5, 5, 5, 5, 12]
    np.testing.assert_allclose(mo.std(np.zeros((5, 3))), 0.0)
