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

"""Dispersed initial states: validation, per-episode streams, the two distributions."""

from ccoc_ros.closed_loop.dispersion import Dispersion, Spread
from ccoc_ros.errors import ConfigError
import numpy as np
import pytest


def test_each_episode_has_its_own_reproducible_stream():
    disp = Dispersion('uniform', [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])
    a = [disp.sample(0, e) for e in range(200)]
    assert np.array_equal(a[17], disp.sample(0, 17))            # any order, any worker
    assert not np.array_equal(a[0], a[1]) and not np.array_equal(a[0], disp.sample(1, 0))
    offsets = np.array(a)
    assert np.all(np.abs(offsets) <= disp.width)
    assert np.all(np.max(np.abs(offsets), axis=0) > 0.9 * disp.width)   # fills the box


def test_normal_spread_has_the_given_standard_deviation():
    disp = Dispersion(Spread.NORMAL, [0.2, 1e-3])
    offsets = np.array([disp.sample(5, e) for e in range(4000)])
    np.testing.assert_allclose(offsets.std(axis=0), [0.2, 1e-3], rtol=0.05)


@pytest.mark.parametrize('distribution,width,match', [
    ('triangular', [1.0], 'dispersion.distribution: unknown dispersion.distribution'),
    ('uniform', [1.0, -1.0], r'dispersion.width\[1\]: expected a number >= 0'),
    ('normal', ['x'], r'dispersion.width\[0\]: expected a finite number'),
    ('normal', [float('nan')], r'dispersion.width\[0\]: expected a finite number'),
])
def test_bad_dispersions_name_the_field(distribution, width, match):
    with pytest.raises(ConfigError, match=match):
        Dispersion(distribution, width)


def test_the_width_must_fit_the_state():
    with pytest.raises(ConfigError, match='expected 6 values'):
        Dispersion('uniform', [1.0, 2.0]).check(6)
