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

"""Monte Carlo validation and the unimodality check."""

from ccoc_ros import ConfigError, load_scenario, monte_carlo, solve, unimodality
from ccoc_ros.tools.paper import paper_config
import numpy as np
import pytest


def test_mc_is_seeded_and_has_a_valid_interval(gamma):
    plan = solve(gamma).inputs
    a = monte_carlo(gamma, plan, samples=50_000, seed=3)
    b = monte_carlo(gamma, plan, samples=50_000, seed=3)
    assert a.satisfaction == b.satisfaction
    assert a.ci_low <= a.satisfaction <= a.ci_high
    assert a.violation.shape == (32,)
    assert 1 - a.satisfaction <= a.violation.sum() + 1e-12     # Boole, empirically


def test_mc_detects_a_plan_pushed_off_its_margin(gamma):
    # A 10% larger first impulse leaves the certified margin: many samples violate.
    plan = solve(gamma).inputs
    risky = plan.copy()
    risky[0] *= 1.10
    mc = monte_carlo(gamma, risky, samples=20_000)
    assert mc.satisfaction < 0.9


def test_mc_agrees_with_an_exact_probability():
    # One step, one half-space, Gaussian multiplier: P(b u <= h) is a normal cdf.
    cfg = {'dynamics': {'model': 'linear', 'A': [[1.0]], 'B': [[1.0]]}, 'horizon': 1,
           'initial_state': [0.0], 'inputs': {'box': {'lower': [-2], 'upper': [2]}},
           'random_model': {'type': 'column_multipliers', 'rows': [0],
                            'distribution': {'family': 'normal', 'loc': 1.0, 'scale': 0.1}},
           'targets': [{'steps': [1], 'G': [[1.0]], 'h': [1.1]}], 'alpha': 0.1}
    sc = load_scenario(cfg)
    mc = monte_carlo(sc, np.array([[1.0]]), samples=200_000, seed=0)
    from scipy.stats import norm
    exact = norm.cdf(1.0)
    assert mc.ci_low - 1e-3 <= exact <= mc.ci_high + 1e-3


def test_unimodality_of_the_paper_plans(gamma, beta):
    for sc in (gamma, beta):
        rep = unimodality(sc, solve(sc).inputs, samples=5000)
        assert rep.provable                          # gamma(1000) and beta(152, 8) are log-concave
        assert rep.unimodal.all()
        assert np.all(rep.p_value[np.isfinite(rep.dip)] > 0.05)


def test_unimodality_flags_a_bimodal_multiplier():
    cfg = paper_config('gamma')
    # A two-point-like mixture via a beta with a, b < 1 (U-shaped): not unimodal.
    cfg['random_model']['distribution'] = {'family': 'beta', 'a': 0.2, 'b': 0.2, 'loc': 0.8,
                                           'scale': 0.4}
    sc = load_scenario(cfg)
    rep = unimodality(sc, np.full((5, 3), 0.05), samples=5000)
    assert not rep.provable
    assert not rep.unimodal.all()


@pytest.mark.parametrize('samples', [0, -5, 2.5, True])
def test_bad_sample_counts(gamma, samples):
    with pytest.raises(ConfigError, match='samples'):
        monte_carlo(gamma, np.zeros((5, 3)), samples=samples)


def test_bad_plan_shape(gamma):
    with pytest.raises(ConfigError, match=r'inputs: expected a finite plan of shape \(5, 3\)'):
        monte_carlo(gamma, np.zeros((4, 3)))
