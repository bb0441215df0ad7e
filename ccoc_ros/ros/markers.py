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
from ccoc_ros.model.targets import position_hull
from geometry_msgs.msg import Point
from visualization_msgs.msg import Marker, MarkerArray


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
