"""Stamps and parameter tables shared by the nodes."""

from ccoc_ros.ros_common import from_stamp, Param, to_stamp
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
