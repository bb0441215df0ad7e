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

"""Stamps and parameter tables shared by the nodes."""

from ccoc_ros.ros.common import from_stamp, Param, to_stamp
import pytest


@pytest.mark.parametrize('seconds', [0.0, 60.0, 62.9999999999, 63.0, 0.7 * 90, 1e9 + 0.5])
def test_stamps_round_trip_and_carry(seconds):
    stamp = to_stamp(seconds)
    assert 0 <= stamp.nanosec < 1_000_000_000
    assert from_stamp(stamp) == pytest.approx(seconds, abs=1e-9)


def test_descriptor_ranges():
    d = Param('alpha', 0.0, 'x', 0.0, 1.0).descriptor()
    assert d.floating_point_range[0].to_value == 1.0
    d = Param('n', 3, 'x', 0, 10, read_only=True).descriptor()
    assert d.integer_range[0].to_value == 10 and d.read_only
