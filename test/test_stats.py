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


"""The shared statistics: Clopper-Pearson intervals, median/max and percentile summaries."""

import math

from ccoc_ros.analysis.stats import clopper_pearson, median_max, spread
import numpy as np
import pytest


def test_clopper_pearson_at_the_ends_has_a_closed_form():
    low, high = clopper_pearson(0, 10)
    assert low == 0.0 and high == pytest.approx(1 - 0.025 ** 0.1)
    low, high = clopper_pearson(10, 10, confidence=0.9)
    assert low == pytest.approx(0.05 ** 0.1) and high == 1.0


def test_clopper_pearson_covers_the_estimate_and_narrows_with_trials():
    small, large = clopper_pearson(50, 100), clopper_pearson(5000, 10000)
    assert small[0] < 0.5 < small[1] and large[0] < 0.5 < large[1]
    assert large[1] - large[0] < small[1] - small[0]


def test_median_max_scales_and_handles_no_value():
    assert median_max([0.003, 0.001, 0.002], scale=1e3) == pytest.approx(
        {'median': 2.0, 'max': 3.0})
    assert median_max([]) == {'median': None, 'max': None}
    out = median_max(iter(()), empty=float('nan'))
    assert math.isnan(out['median']) and math.isnan(out['max'])


def test_spread_names_its_keys_and_refuses_no_value():
    out = spread(np.arange(1, 12) / 1e3, scale=1e3, suffix='_ms')
    assert out == pytest.approx({'median_ms': 6.0, 'p10_ms': 2.0, 'p90_ms': 10.0, 'min_ms': 1.0,
                                 'max_ms': 11.0, 'n': 11})
    with pytest.raises(ValueError):
        spread([])
