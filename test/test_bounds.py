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

"""Tail bounds: risk, inverse, slopes and domains."""

from ccoc_ros.bounds.legacy import parse_bound, slope_inverse, TailBound
from ccoc_ros.errors import BoundError, ConfigError
import numpy as np
import pytest


@pytest.mark.parametrize('bound', list(TailBound))
def test_inverse_and_slopes_are_consistent(bound):
    top = [6.0, 8.0] if bound is TailBound.GAUSSIAN else [10.0, 100.0]  # sf(100) underflows
    lam = np.array([bound.lam_min + 0.01, 1.5, 2.0, 4.765, *top])
    np.testing.assert_allclose(bound.lam_for_risk(bound.risk(lam)), lam, rtol=1e-9)
    h = 1e-6
    numeric = -(bound.risk(lam + h) - bound.risk(lam - h)) / (2 * h)
    np.testing.assert_allclose(bound.slope(lam), numeric, rtol=1e-5)
    numeric2 = (bound.slope(lam + h) - bound.slope(lam - h)) / (2 * h)
    np.testing.assert_allclose(bound.slope_derivative(lam), numeric2, rtol=1e-4, atol=1e-12)
    np.testing.assert_allclose(slope_inverse(bound, bound.slope(lam)), lam, rtol=1e-9)


def test_published_constants():
    assert TailBound.VP.lam_min == pytest.approx(np.sqrt(5 / 3))
    assert TailBound.VP.max_risk == pytest.approx(1 / 6)
    assert TailBound.CANTELLI.lam_min == pytest.approx(1 / np.sqrt(3))
    # The authors' initial multiplier: four times the budget over 32 half-spaces.
    assert TailBound.VP.lam_for_risk(
        np.array(0.6 / 32)) == pytest.approx(np.sqrt(4 / (9 * 0.6 / 32) - 1))
    assert TailBound.GAUSSIAN.risk(np.array(1.6448536)) == pytest.approx(0.05, rel=1e-6)


@pytest.mark.parametrize('alpha', [1 / 6, 0.2, 0.0, -0.1, float('nan')])
def test_vp_refuses_alpha_of_one_sixth_and_above(alpha):
    with pytest.raises(BoundError, match='1/6'):
        TailBound.VP.check_alpha(alpha)


def test_unknown_bound_names_the_choices():
    with pytest.raises(ConfigError, match='vp, cantelli, gaussian'):
        parse_bound('chebyshev')
