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

"""Stamps, parameter tables and the per-reason throttle shared by the nodes."""

from ccoc_ros.ros.common import from_stamp, Param, ReasonThrottle, to_stamp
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


def test_the_throttle_has_a_clock_for_each_reason():
    lines, now = [], [100.0]
    throttle = ReasonThrottle(lines.append, period=5.0, clock=lambda: now[0])
    assert throttle.warn('frame', 'a')
    assert throttle.warn('stamp', 'b')            # another reason right after: written
    assert not throttle.warn('frame', 'c')        # the same reason within 5 s: held back
    now[0] += 1.0
    assert not throttle.warn('frame', 'd')
    now[0] += 4.0                                 # 5 s after its last line
    assert throttle.warn('frame', 'e')
    now[0] += 5.0
    assert throttle.warn('frame', 'f')            # nothing held back: no count
    assert lines == ['a', 'b', 'e (2 more like it in the last 5 s)', 'f']
    assert throttle.last == {'frame': (110.0, 0), 'stamp': (100.0, 0)}
