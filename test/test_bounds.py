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

"""Tail bounds: the registry, risk, inverse, slopes and domains."""

from ccoc_ros.bounds import get_bound, names, parse_bound, REGISTRY, tail_names, TailBound
from ccoc_ros.errors import BoundError, ConfigError
import numpy as np
import pytest


ALL = [get_bound(name) for name in names()]
VP, CANTELLI, GAUSSIAN = (get_bound(n) for n in ('vp', 'cantelli', 'gaussian'))


def test_registry_names_every_bound_module_once():
    assert names()[:3] == ('vp', 'cantelli', 'gaussian')       # the shipped ones, in order
    for name, module in REGISTRY.items():
        bound = get_bound(name)
        assert isinstance(bound, TailBound) and bound.name == name == bound.value
        assert module == f'ccoc_ros.bounds.{name}' and get_bound(name) is bound
    assert parse_bound('VP') is VP and parse_bound(CANTELLI) is CANTELLI


@pytest.mark.parametrize('bound', ALL, ids=names())
def test_inverse_and_slopes_are_consistent(bound):
    top = [6.0, 8.0] if isinstance(bound, type(GAUSSIAN)) else [10.0, 100.0]  # sf(100) underflows
    lam = np.array([bound.lam_min + 0.01, 1.5, 2.0, 4.765, *top])
    np.testing.assert_allclose(bound.lam_for_risk(bound.risk(lam)), lam, rtol=1e-9)
    h = 1e-6
    numeric = -(bound.risk(lam + h) - bound.risk(lam - h)) / (2 * h)
    np.testing.assert_allclose(bound.slope(lam), numeric, rtol=1e-5)
    numeric2 = (bound.slope(lam + h) - bound.slope(lam - h)) / (2 * h)
    np.testing.assert_allclose(bound.slope_derivative(lam), numeric2, rtol=1e-4, atol=1e-12)
    np.testing.assert_allclose(bound.slope_inverse(bound.slope(lam)), lam, rtol=1e-9)


def test_published_constants():
    assert VP.lam_min == pytest.approx(np.sqrt(5 / 3))
    assert VP.max_risk == pytest.approx(1 / 6)
    assert CANTELLI.lam_min == pytest.approx(1 / np.sqrt(3))
    # The authors' initial multiplier: four times the budget over 32 half-spaces.
    assert VP.lam_for_risk(
        np.array(0.6 / 32)) == pytest.approx(np.sqrt(4 / (9 * 0.6 / 32) - 1))
    assert GAUSSIAN.risk(np.array(1.6448536)) == pytest.approx(0.05, rel=1e-6)


@pytest.mark.parametrize('alpha', [1.0, 1.5, 0.0, -0.1, float('nan')])
def test_vp_refuses_alpha_outside_zero_one(alpha):
    with pytest.raises(BoundError, match=r'vp bound needs 0 < alpha < 1, got'):
        VP.check_alpha(alpha)


@pytest.mark.parametrize('alpha', [1 / 6, 0.2, 0.3, 0.99])
def test_vp_takes_any_alpha_below_one_with_lam_min_explicit(alpha):
    """Issue 25: the paper's alpha < 1/6 only made lam >= sqrt(5/3) implied; it is checked."""
    VP.check_alpha(alpha)
    assert VP.least_lam(alpha) == pytest.approx(max(np.sqrt(5 / 3), VP.lam_for_risk(
        np.array(alpha))))


def test_unknown_bound_names_the_choices():
    with pytest.raises(ConfigError, match='vp, cantelli, gaussian'):
        parse_bound('chebyshev')


@pytest.mark.parametrize('bound', [get_bound(n) for n in tail_names()], ids=tail_names())
def test_every_bound_is_a_valid_tail_bound_by_sampling(bound):
    """
    Check that each r(lam) bounds the tail of the laws it claims (brute-force sampling).

    The sampled method's surrogate claims nothing: its plans are certified by samples
    (test_sampled.py).
    """
    rng = np.random.default_rng(7)
    claims = {
        'gaussian': [rng.standard_normal(400_000)],
        'vp': [rng.standard_normal(400_000), rng.uniform(-1, 1, 400_000),
               rng.laplace(size=400_000), rng.gamma(2.0, size=400_000)],    # unimodal
        'cantelli': [rng.standard_normal(400_000), rng.exponential(size=400_000),
                     rng.choice([-1.0, 3.0], p=[0.75, 0.25], size=400_000)],  # any law
    }
    samples = claims[bound.name]
    lam = np.array([bound.lam_min, 1.5, 2.0, 3.0])
    for x in samples:
        z = (x - x.mean()) / x.std()
        tail = np.array([np.mean(z >= value) for value in lam])
        assert np.all(tail <= bound.risk(lam) + 3e-3), (bound.name, tail, bound.risk(lam))


def test_the_gaussian_tail_is_scipy_stats_norm_to_the_bit():
    """scipy.special's functions in place of scipy.stats.norm's checks: the same values."""
    from scipy.stats import norm
    lam = np.concatenate([np.linspace(-40.0, 40.0, 20_001), [np.inf, -np.inf, np.nan, 0.0]])
    risk = np.concatenate([np.geomspace(1e-300, 0.5, 5_000), [0.0, 0.5, 1.0, np.nan]])
    with np.errstate(invalid='ignore'):             # -inf x 0 at the infinite ends, as scipy
        pairs = ((GAUSSIAN.risk(lam), norm.sf(lam)), (GAUSSIAN.slope(lam), norm.pdf(lam)),
                 (GAUSSIAN.slope_derivative(lam), -lam * norm.pdf(lam)),
                 (GAUSSIAN.lam_for_risk(risk), norm.isf(risk)))
    for ours, theirs in pairs:
        assert np.array_equal(ours, theirs, equal_nan=True)


def test_gaussian_bound_is_only_for_gaussian_models():
    assert GAUSSIAN.gaussian_only and not VP.gaussian_only and GAUSSIAN.tail is None
    assert VP.tail == pytest.approx((8 / 9, 4 / 9)) and CANTELLI.tail == (2.0, 1.0)


def test_every_method_is_a_bound_or_a_baseline_in_the_dispatch_table():
    from ccoc_ros.solvers.compiled import _BASELINES
    from ccoc_ros.solvers.result import BASELINES, Method
    assert tuple(_BASELINES) == BASELINES
    assert {m.value for m in Method} == set(names()) | set(BASELINES)
