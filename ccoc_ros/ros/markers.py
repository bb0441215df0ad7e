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

"""
Target sets as ``visualization_msgs/MarkerArray`` for RViz and Foxglove.

Each step's polytope is cut to position space (velocities zero), its vertices found with
scipy.spatial.HalfspaceIntersection and drawn as a translucent triangle list of its convex hull.
"""

from __future__ import annotations

from ccoc_ros.model.problem import Scenario
from geometry_msgs.msg import Point
import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection
from visualization_msgs.msg import Marker, MarkerArray

_BOUND = 1e3   # metres: closes polytopes that are unbounded in position


def position_hull(g: np.ndarray, h: np.ndarray) -> np.ndarray | None:
    """
    Triangles of the position slice ``{p : G[:, :3] p <= h}`` of a polytope.

    Parameters
    ----------
    g : ndarray, shape (q, n)
        Half-space normals (the first three state entries are positions).
    h : ndarray, shape (q,)
        Right-hand sides.

    Returns
    -------
    ndarray, shape (T, 3, 3) or None
        Triangle vertices (m), None when the slice is empty or flat.

    """
    a = np.concatenate([g[:, :3], np.vstack([np.eye(3), -np.eye(3)])])
    b = np.concatenate([h, np.full(6, _BOUND)])
    norms = np.linalg.norm(a, axis=1)
    keep = norms > 0
    a, b, norms = a[keep], b[keep], norms[keep]
    # Chebyshev centre: an interior point for the half-space intersection.
    res = linprog(np.r_[0, 0, 0, -1], A_ub=np.c_[a, norms], b_ub=b,
                  bounds=[(None, None)] * 3 + [(0, None)], method='highs')
    if res.status != 0 or res.x[3] <= 1e-9:
        return None
    inter = HalfspaceIntersection(np.c_[a, -b], res.x[:3])
    hull = ConvexHull(inter.intersections)
    return inter.intersections[hull.simplices]


def target_markers(scenario: Scenario, frame_id: str) -> MarkerArray:
    """
    One translucent triangle-list marker per step's target set.

    Parameters
    ----------
    scenario : Scenario
        The problem.
    frame_id : str
        Frame of the markers (the chief's Hill frame).

    Returns
    -------
    MarkerArray

    """
    out = MarkerArray()
    last = scenario.horizon
    for k in range(1, last + 1):
        tris = position_hull(scenario.g[k - 1], scenario.h[k - 1])
        if tris is None:
            continue
        m = Marker()
        m.header.frame_id = frame_id
        m.ns = 'ccoc_targets'
        m.id = k
        m.type = Marker.TRIANGLE_LIST
        m.action = Marker.ADD
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 1.0
        final = k == last
        m.color.r, m.color.g, m.color.b = (0.1, 0.3, 0.9) if final else (0.1, 0.7, 0.2)
        m.color.a = 0.35 if final else 0.08
        m.text = f'target set of step {k}'
        m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                    for tri in tris for p in tri]
        out.markers.append(m)
    return out
