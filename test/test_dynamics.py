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

"""CWH dynamics against the matrix exponential and the paper's printed entries."""

from ccoc_ros.errors import ConfigError
from ccoc_ros.model.dynamics import (
    cwh_continuous, cwh_discrete, cwh_transition, InputModel, Orbit, transition_products)
import numpy as np
import pytest
from scipy.linalg import expm

MU = 6.673e-11 * 5.9472e24
R0 = 42164e3


def test_mean_motion_of_the_paper():
    assert Orbit(MU, R0).mean_motion == pytest.approx(7.27619e-5, rel=1e-5)


@pytest.mark.parametrize('t', [1.0, 60.0, 600.0, 5000.0])
def test_closed_form_transition_matches_expm(t):
    w = Orbit(MU, R0).mean_motion
    a, _ = cwh_continuous(w)
    np.testing.assert_allclose(cwh_transition(w, t), expm(a * t), rtol=1e-10, atol=1e-10)


def test_impulsive_b_has_the_printed_entries():
    _, b = cwh_discrete(Orbit(MU, R0).mean_motion, 60.0)
    printed = np.array([[59.9998, 0.2619, 0], [-0.2619, 59.9992, 0], [0, 0, 59.9998],
                        [1, 0.0087, 0], [-0.0087, 1, 0], [0, 0, 1]])
    np.testing.assert_allclose(np.round(b, 4), printed, atol=1e-12)


def test_zoh_b_is_the_integral_of_the_transition():
    w = Orbit(MU, R0).mean_motion
    _, b = cwh_discrete(w, 60.0, InputModel.ZOH)
    s = np.linspace(0.0, 60.0, 6001)
    integrand = np.stack([cwh_transition(w, 60.0 - si)[:, 3:6] for si in s])
    np.testing.assert_allclose(b, np.trapezoid(integrand, s, axis=0), rtol=1e-6, atol=1e-9)


def test_transition_products_of_a_time_varying_sequence():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(4, 3, 3))
    phi = transition_products(a)
    np.testing.assert_allclose(phi[3, 1], a[2] @ a[1])
    np.testing.assert_allclose(phi[4, 0], a[3] @ a[2] @ a[1] @ a[0])
    np.testing.assert_allclose(phi[2, 2], np.eye(3))


@pytest.mark.parametrize('mu,radius', [(-1.0, R0), (MU, 0.0), (np.nan, R0)])
def test_bad_orbit_is_refused(mu, radius):
    with pytest.raises(ConfigError, match='dynamics'):
        Orbit(mu, radius)


def test_bad_period_is_refused():
    with pytest.raises(ConfigError, match='dynamics.period'):
        cwh_discrete(7e-5, -60.0)
