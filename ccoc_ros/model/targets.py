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
Geometry of the target polytopes ``{x : G x <= h}`` in position space.

Each step's polytope is cut to position space (velocities zero), its vertices found with
scipy.spatial.HalfspaceIntersection from a Chebyshev centre, and its boundary triangulated by
the convex hull. The RViz markers and the run report's figures draw these shapes.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection

BOUND = 1e3   # metres: closes polytopes that are unbounded in position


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
    b = np.concatenate([h, np.full(6, BOUND)])
    norms = np.linalg.norm(a, axis=1)
    keep = norms > 0
    a, b, norms = a[keep], b[keep], norms[keep]
    # Chebyshev centre: an interior point for the half-space intersection.
    res = linprog(np.r_[0, 0, 0, -1], A_ub=np.c_[a, norms], b_ub=b,
                  bounds=[(None, None)] * 3 + [(0, None)], method='highs')
    centre = res.x
    if res.status != 0 or centre is None or centre[3] <= 1e-9:
        return None
    inter = HalfspaceIntersection(np.c_[a, -b], centre[:3])
    hull = ConvexHull(inter.intersections)
    return np.asarray(inter.intersections[hull.simplices])


def projected_outline(g: np.ndarray, h: np.ndarray,
                      axes: tuple[int, int]) -> np.ndarray | None:
    """
    Outline (closed) of the position slice's shadow on two position axes.

    Parameters
    ----------
    g, h : ndarray
        The polytope, as for :func:`position_hull` (whose triangles are projected).
    axes : tuple of int
        The two position axes (0: x, 1: y, 2: z) of the projection.

    Returns
    -------
    ndarray, shape (V + 1, 2) or None
        Vertices of the shadow counter-clockwise, the first repeated at the end (m); None
        when the slice is empty or flat.

    """
    tris = position_hull(g, h)
    if tris is None:
        return None
    pts = tris.reshape(-1, 3)[:, list(axes)]
    hull = ConvexHull(pts)
    loop = np.append(hull.vertices, hull.vertices[0])
    return np.asarray(pts[loop])
