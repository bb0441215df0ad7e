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


"""Target-polytope geometry in position space (no ROS: the markers and the report share it)."""

from ccoc_ros.model.targets import BOUND, position_hull, projected_outline
import numpy as np
import pytest


def _box(lo, hi, n=6):
    """Half-spaces ``lo <= p <= hi`` over an ``n``-state (velocities free)."""
    g = np.zeros((6, n))
    g[:3, :3], g[3:, :3] = np.eye(3), -np.eye(3)
    return g, np.r_[hi, -np.asarray(lo, dtype=float)]


def test_hull_of_a_box_is_its_twelve_triangles():
    g, h = _box([0, -1, -2], [1, 1, 2])
    tris = position_hull(g, h)
    assert tris.shape[1:] == (3, 3) and tris.shape[0] == 12
    pts = tris.reshape(-1, 3)
    np.testing.assert_allclose(pts.min(axis=0), [0, -1, -2], atol=1e-9)
    np.testing.assert_allclose(pts.max(axis=0), [1, 1, 2], atol=1e-9)


def test_unbounded_slice_is_closed_at_the_bound():
    g = np.zeros((1, 6))
    g[0, 0] = 1.0                                   # x <= 5 only
    pts = position_hull(g, np.array([5.0])).reshape(-1, 3)
    np.testing.assert_allclose(pts.max(axis=0), [5.0, BOUND, BOUND])
    np.testing.assert_allclose(pts.min(axis=0), [-BOUND] * 3)


@pytest.mark.parametrize('lo, hi', [([0, 0, 0], [-1, 1, 1]),     # empty
                                    ([0, 0, 0], [0, 1, 1])])     # flat
def test_empty_or_flat_slice_has_no_hull(lo, hi):
    g, h = _box(lo, hi)
    assert position_hull(g, h) is None
    assert projected_outline(g, h, (0, 1)) is None


def test_outline_is_the_closed_shadow_on_two_axes():
    g, h = _box([0, -1, -2], [1, 1, 2])
    loop = projected_outline(g, h, (0, 2))
    np.testing.assert_array_equal(loop[0], loop[-1])
    assert len(loop) == 5                           # a rectangle, closed
    np.testing.assert_allclose(np.unique(np.round(loop[:, 0], 9)), [0, 1], atol=1e-9)
    np.testing.assert_allclose(np.unique(np.round(loop[:, 1], 9)), [-2, 2], atol=1e-9)
