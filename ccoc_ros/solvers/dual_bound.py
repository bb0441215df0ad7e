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
Sound bounds in floating point: a solver's answer turned into a bound that holds whatever it did.

:func:`dual_bound` bounds a conic program from below at any dual point (moved into the dual
cone first, so the solver's accuracy does not matter), less an a-priori bound of every rounding
error of its own evaluation; :func:`bound_of` reads a Clarabel solution that way (a Farkas ray
of an infeasible one proves infeasibility); :func:`dual_ball` and :func:`ball_of` add the
ball that every point of objective at most a cap lies in (the Lagrangian is strongly convex
in the curved coordinates); :func:`down` and :func:`up` widen every computed bound that
enters a relaxation by a relative ``1e-12``, past its rounding.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.sparse as sp

EPS = np.finfo(float).eps
#: Relative widening of every bound that enters the relaxation.
WIDEN = 1e-12


def sane(value: float, x: np.ndarray | None) -> tuple[float, np.ndarray | None]:
    """No bound from a NaN (``-inf``), no point with a non-finite entry (None)."""
    if math.isnan(value):
        value = -math.inf
    return value, (x if x is not None and np.all(np.isfinite(x)) else None)


def bound_of(sol: Any, p: sp.csc_matrix, q: np.ndarray, a: sp.csc_matrix, b: np.ndarray,
             linear: int, soc: list[int], low: np.ndarray,
             high: np.ndarray) -> tuple[float, np.ndarray | None]:
    """
    Turn a Clarabel solution into a sound bound (and its point).

    A primal-infeasible status carries a Farkas ray in ``z``: where the dual bound of the
    feasibility problem (no objective) at that ray is positive, no point satisfies the
    constraints, and the bound is ``inf``.
    """
    z = np.asarray(sol.z, float)
    if z.size != b.size or not np.all(np.isfinite(z)):
        return -math.inf, None
    if _claims_infeasible(sol):
        zero = np.zeros(q.size)
        ray = dual_bound(zero, zero, a, b, z, linear, soc, low, high)
        return (math.inf if ray > 0.0 else -math.inf), None
    x = np.asarray(sol.x, float)
    value = dual_bound(p.diagonal(), q, a, b, z, linear, soc, low, high)
    return value, (x if x.size == q.size and np.all(np.isfinite(x)) else None)


def ball_of(sol: Any, p: sp.csc_matrix, q: np.ndarray, a: sp.csc_matrix, b: np.ndarray,
            linear: int, soc: list[int], low: np.ndarray, high: np.ndarray,
            cap: float) -> tuple[float, np.ndarray | None, float]:
    """
    Turn a Clarabel solution of a cost program into a sound bound and a ball of its points.

    As :func:`bound_of` for the bound (a verified Farkas ray: ``inf``, no ball); the ball is
    :func:`dual_ball`'s at the solution's dual point (None and ``inf`` without one): every
    point within ``[low, high]`` of objective at most ``cap`` is in it.
    """
    z = np.asarray(sol.z, float)
    if _claims_infeasible(sol) or z.size != b.size or not np.all(np.isfinite(z)):
        return bound_of(sol, p, q, a, b, linear, soc, low, high)[0], None, math.inf
    value, centre, radius = dual_ball(p.diagonal(), q, a, b, z, linear, soc, low, high, cap)
    if not (math.isfinite(value) and math.isfinite(radius) and np.all(np.isfinite(centre))):
        return value, None, math.inf
    return value, centre, radius


def _claims_infeasible(sol: Any) -> bool:
    """Tell whether Clarabel says the program is (almost) primal infeasible: ``z`` a ray."""
    import clarabel
    return sol.status in (clarabel.SolverStatus.PrimalInfeasible,
                          clarabel.SolverStatus.AlmostPrimalInfeasible)


def dual_bound(p_diag: np.ndarray, q: np.ndarray, a: sp.csc_matrix, b: np.ndarray,
               z: np.ndarray, linear: int, soc: list[int], low: np.ndarray,
               high: np.ndarray) -> float:
    """
    Bound ``min 1/2 x^T diag(p) x + q^T x  s.t.  A x + s = b, s in K`` from below, soundly.

    For ``z`` in the dual cone ``K*`` and any feasible ``x``, ``z^T s >= 0``, so the objective
    is at least ``L(x) = 1/2 x^T diag(p) x + (q + A^T z)^T x - b^T z``; over ``low <= x <=
    high`` (bounds every feasible ``x`` keeps) its minimum is separable, in closed form. The
    solver's ``z`` is first moved into ``K*`` (negative parts to 0; a cone's first entry up to
    the norm of the rest, widened), and the value is lowered by a bound of the rounding errors
    of its own evaluation.

    Parameters
    ----------
    p_diag : ndarray, shape (nv,)
        The (diagonal, nonnegative) quadratic part.
    q : ndarray, shape (nv,)
        The linear part of the objective.
    a : scipy.sparse.csc_matrix, shape (mc, nv)
        Constraint matrix.
    b : ndarray, shape (mc,)
        Constraint right-hand side.
    z : ndarray, shape (mc,)
        Dual point from the solver.
    linear : int
        Rows of the nonnegative cone (first); then the second-order cones.
    soc : list of int
        Sizes of the second-order cones, in order.
    low, high : ndarray, shape (nv,)
        Finite bounds of every feasible ``x``.

    Returns
    -------
    float
        At most the program's minimum.

    """
    with np.errstate(over='ignore', invalid='ignore'):
        return _dual_value(p_diag, q, a, b, z, linear, soc, low, high)[0]


def dual_ball(p_diag: np.ndarray, q: np.ndarray, a: sp.csc_matrix, b: np.ndarray,
              z: np.ndarray, linear: int, soc: list[int], low: np.ndarray,
              high: np.ndarray, cap: float) -> tuple[float, np.ndarray, float]:
    """
    Bound the program as :func:`dual_bound` does, and every point of value ``<= cap`` too.

    With ``p_diag = c > 0`` on the curved coordinates ``u`` (the cost ``c u^T u / 2``), the
    Lagrangian at the dual point is ``c``-strongly convex in ``u`` and minimised over the
    bounds at ``u*`` (closed form), so every ``x`` within them that is feasible has
    ``objective(x) >= L(x) >= value + c ||u - u*||^2 / 2``: a point of objective at most
    ``cap`` has ``||u - u*|| <= sqrt(2 (cap - value) / c)``. The centre is the computed
    ``u*``; the radius adds how far the rounding of ``q + A^T z`` can move it (``|g err| /
    c`` a coordinate), and is widened past its own.

    Parameters
    ----------
    p_diag, q, a, b, z, linear, soc, low, high
        As :func:`dual_bound` takes them; ``p_diag`` is one ``c > 0`` or 0 on each
        coordinate.
    cap : float
        The objective the points bounded keep (the cost cap, in the program's scale).

    Returns
    -------
    tuple
        The sound bound (:func:`dual_bound`), the centre ``u*`` (ndarray, shape (number of
        curved coordinates,)) and the radius (``inf`` where there is no bound below ``cap``).

    """
    curved = p_diag > 0.0
    c = float(p_diag[curved][0]) if np.any(curved) else 0.0
    if not (c > 0.0 and np.all(p_diag[curved] == c)):
        raise ValueError('dual_ball takes one curvature c > 0 (p_diag c or 0)')
    with np.errstate(over='ignore', invalid='ignore'):
        value, x_star, g_err = _dual_value(p_diag, q, a, b, z, linear, soc, low, high)
        shift = float(np.linalg.norm(g_err[curved])) / c
        room = 2.0 * (cap - value) / c
        if not (math.isfinite(room) and math.isfinite(shift)):
            return value, x_star[curved], math.inf
        radius = (math.sqrt(max(room, 0.0)) + shift) * (1.0 + 1e-9) + 1e-300
    return value, x_star[curved], radius


def _dual_value(p_diag: np.ndarray, q: np.ndarray, a: sp.csc_matrix, b: np.ndarray,
                z: np.ndarray, linear: int, soc: list[int], low: np.ndarray,
                high: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Evaluate :func:`dual_bound` (overflows give ``-inf``), its minimiser and ``g``'s error."""
    y = z.copy()
    y[:linear] = np.maximum(y[:linear], 0.0)
    if soc:
        # each cone's head up to the norm of its tail (sqrt of the tail's sum of squares,
        # widened past that sum's and the root's rounding)
        sizes = np.asarray(soc, int)
        heads = linear + np.concatenate(([0], np.cumsum(sizes[:-1])))
        square = y[linear:] * y[linear:]
        square[heads - linear] = 0.0
        widen = 1.0 + 4.0 * (sizes + 2) * EPS
        norm = np.sqrt(np.add.reduceat(square, heads - linear)) * widen
        y[heads] = np.maximum(y[heads], norm)
    g = q + a.T @ y
    # |fl(g) - g| <= gamma_k (|q| + |A|^T |y|), k the longest column plus one
    k = int(np.max(np.diff(a.indptr), initial=0)) + 2
    gamma = k * EPS / (1.0 - k * EPS)
    g_err = gamma * (np.abs(q) + abs(a).T @ np.abs(y))
    # min over [low, high] of 1/2 p x^2 + g x, per coordinate
    curved = p_diag > 0.0
    x_star = np.where(curved, np.clip(-g / np.where(curved, p_diag, 1.0), low, high),
                      np.where(g >= 0.0, low, high))
    part = 0.5 * p_diag * x_star * x_star + g * x_star
    reach = np.maximum(np.abs(low), np.abs(high))
    by = b * y
    value = float(np.sum(part)) - float(np.sum(by)) - float(np.sum(g_err * reach))
    # rounding of this evaluation: the products (a few operations each) and the three sums
    total = (float(np.sum(np.abs(part))) + float(np.sum(np.abs(by)))
             + float(np.sum(g_err * reach)))
    terms = part.size + by.size + reach.size
    value -= 2.0 * (terms + 8) * EPS * total
    return (value if math.isfinite(value) else -math.inf), x_star, g_err


def down(x: np.ndarray | float) -> np.ndarray:
    """Widen a computed lower bound by a relative ``1e-12`` (and an absolute hair)."""
    x = np.asarray(x, float)
    with np.errstate(invalid='ignore'):
        return np.where(np.isfinite(x), x - WIDEN * np.abs(x) - 1e-300, x)


def up(x: np.ndarray | float) -> np.ndarray:
    """Widen a computed upper bound by a relative ``1e-12``."""
    x = np.asarray(x, float)
    with np.errstate(invalid='ignore'):
        return np.where(np.isfinite(x), x + WIDEN * np.abs(x) + 1e-300, x)
