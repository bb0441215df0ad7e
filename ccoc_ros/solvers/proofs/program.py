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
The relaxation's data and its conic program: the ranges it is built on, the rows they make.

The joint problem of a rational tail bound ``r(lam) = a / (b (lam^2 + 1))`` (VP, Cantelli) is

    min U^T U  over the box,  s.t.  e_i U + lam_i sigma_i(U) <= h_i,  lam_i >= lam_lo,
                                    sum_i r(lam_i) <= alpha,

``sigma_i(U) = ||(F_i U, c_i)||`` and ``lam_lo = max(lam_min, r^-1(alpha))``. With ``t_i =
1 / lam_i`` in ``(0, 1 / lam_lo]`` (exact), ``w_i = h_i - e_i U`` (a variable of its own,
``x = (U, t, s, r, w)``) and ``s_i >= sigma_i(U)`` (a second-order cone), the only nonconvex
constraint is the product ``s_i <= t_i w_i``, and
the risk is ``f(t_i) = (a / b) t_i^2 / (1 + t_i^2)``, convex up to ``t = 1 / sqrt(3)``. The
relaxation replaces the product by its McCormick envelope over bounds ``[tL, tU] x [wL, wU]``
and ``f`` by tangents below its convex envelope on ``[tL, tU]`` (:mod:`.cuts`), and adds the
cost cap ``U^T U <= J`` of a known certified plan (which keeps the optimum in). Three families
of cuts make it tight where McCormick is not (a wide ``w`` range):

- the fraction's envelope: ``t_i >= s_i / w_i`` with ``s_i`` in a range ``[sL, sU]`` is above
  ``((s_i + sqrt(sL sU)) / (sqrt(sL) + sqrt(sU)))^2 / w_i`` (Tawarmalani and Sahinidis), a
  rotated cone exact at both ends of the range, so tight however wide ``w``'s is when ``s``'s
  range is narrow (the ``s`` ranges are tightened like the ``w`` ranges);
- pairs of opposite half-spaces (``e_b = -e_a``, equal ``sigma``: the docking box) have
  ``w_a + w_b = W`` fixed, so ``t_a + t_b >= s (1 / w_a + 1 / w_b) >= 4 s / W``, linear;
- chord cones bound each risk by ``s`` and ``w`` alone (see :func:`build`).

:class:`Envelope` holds the problem's data and the ranges (a-priori, then as tightened by
:mod:`.tightening`); :func:`build` writes the program over them. The right-hand sides are the
certificate's own (not the U-step's, tightened by its margin), so every certified plan is a
point of the relaxation, and every row is loosened past the rounding of its coefficients.
"""

from __future__ import annotations

import math
from typing import Any

from ccoc_ros.bounds.base import RationalTailBound
from ccoc_ros.solvers.dual_bound import down, EPS, up, WIDEN
from ccoc_ros.solvers.parts import CompiledScenario
from ccoc_ros.solvers.proofs.cuts import chords, cut_table, CUTS, GEOMETRIC, pairs, risk
import numpy as np
import scipy.sparse as sp


class Envelope:
    """
    The data and ranges of the convex relaxation of one joint problem (state, bound, cap).

    Parameters
    ----------
    problem : CompiledScenario
        Moment maps, right-hand sides and input box.
    x0 : ndarray, shape (state dimension,)
        Initial state.
    bound : RationalTailBound
        VP or Cantelli.
    alpha : float
        Joint violation probability allowed.
    cost_cap : float
        Cost of a certified plan: the relaxation keeps ``U^T U <= cost_cap`` (``inf``: no
        cap, as when there is no plan yet).
    budget : bool
        Keep ``sum_i r_i <= alpha`` (False: the relaxation of the least-risk problem, whose
        bound on ``sum_i r_i`` above alpha proves that no plan exists).
    chord : bool
        Also bound each risk by ``s`` and ``w`` alone, a rotated cone (see :func:`build`).

    """

    def __init__(self, problem: CompiledScenario, x0: np.ndarray, bound: RationalTailBound,
                 alpha: float, cost_cap: float, *, budget: bool = True,
                 chord: bool = True) -> None:
        self.budget = budget
        sc = problem.scenario
        mo = problem.moments
        big_m, n = mo.e_u.shape
        self.n = n
        self.alpha = float(alpha)
        self.scale = float(bound.numerator) / float(bound.denominator)
        # the certificate's own right-hand sides (not the U-step's tightened ones): every
        # certified plan is inside
        self.base = mo.h - mo.e_x0 @ np.asarray(x0, float)
        self.e_u = mo.e_u
        low, high = sc.inputs.box()
        self.lower, self.upper = np.tile(low, sc.horizon), np.tile(high, sc.horizon)
        self.cap = float(cost_cap) * (1.0 + WIDEN)
        #: The cost's program minimises ``U^T U / cost_scale``: a power of two near the cap
        #: (exact to divide and multiply back), so its optimum is near 1 and Clarabel's
        #: absolute tolerances are relative ones (a cost of 5e-8 under a 1e-8 gap
        #: tolerance was "solved" 20% away); 1 without a cap.
        self.cost_scale = (2.0 ** round(math.log2(self.cap))
                           if math.isfinite(self.cap) and self.cap > 0.0 else 1.0)
        f = mo.f.reshape(big_m, -1, n)
        self.c = np.asarray(mo.c, float)
        # Half-spaces with a random part (a std factor or noise); the others are e_i U <= h_i.
        self.random = np.flatnonzero(np.any(f != 0.0, axis=(1, 2)) | (self.c > 0.0))
        self.fixed = np.setdiff1d(np.arange(big_m), self.random)
        self.factors = [f[i][np.any(f[i] != 0.0, axis=1)] for i in self.random]
        #: Upper bounds of ``||e_i||_2`` and of ``||F_i||_2`` (the least of the Frobenius
        #: norm and ``sqrt(||F||_1 ||F||_inf)``, both above the spectral norm), widened past
        #: their rounding: how far ``w_i`` and ``sigma_i`` move when ``U`` moves by 1.
        self.e_norm = np.linalg.norm(self.e_u[self.random], axis=1) * (1.0 + 1e-9)
        self.f_norm = np.array([min(float(np.linalg.norm(fi)), math.sqrt(
            float(np.abs(fi).sum(axis=0).max(initial=0.0))
            * float(np.abs(fi).sum(axis=1).max(initial=0.0)))) for fi in self.factors])
        self.f_norm = self.f_norm * (1.0 + 1e-9)
        #: The factors stacked, their sizes, and the half-space of each stacked row.
        self.f_stack = (np.concatenate(self.factors) if self.factors
                        else np.zeros((0, n)))
        self.f_size = np.array([fi.shape[0] for fi in self.factors], int)
        self.f_row = np.repeat(np.arange(self.random.size), self.f_size)
        self.pairs, self.pair_width = pairs(self.e_u[self.random], self.factors,
                                            self.c[self.random], self.base[self.random])
        #: The rows no range changes (:func:`static_rows`), built on first use.
        self.static: tuple[Any, ...] | None = None
        #: The risk's tangents: evenly spaced, geometric towards 0, around ``focus`` (k,).
        self.cuts_even, self.cuts_geometric = CUTS, GEOMETRIC
        self.focus: np.ndarray | None = None
        #: Where the cost's program replaces each ``s_i >= ||(F_i U, c_i)||`` cone by its
        #: tangent plane (``U``, shape (n,); None: the cones). Set by the ball steps to the
        #: last ball's centre: with ``U`` within a small ball of it the plane is within
        #: second order of the cone, and the program has no large cone left.
        self.tangent_at: np.ndarray | None = None
        #: Keep the chord cones (the risk against ``s`` and ``w`` alone; False: without them,
        #: as before they were found, for comparison).
        self.chord = chord
        #: Clarabel's tolerances (None: its defaults). Any accuracy gives a sound bound; a
        #: looser one a slightly weaker bound in fewer iterations.
        self.tolerance: float | None = None
        #: ``time.perf_counter()`` value past which ``solve`` solves nothing more (each
        #: program left gives ``-inf``: no bound, so no range changes); None: no limit.
        self.deadline: float | None = None
        #: Seconds one program of the cost may take (Clarabel's ``time_limit``; its iterate
        #: at the limit still gives a sound bound, a looser one); None: no limit. The
        #: tightening's programs are held to the ``deadline`` the same way.
        self.cost_time_limit: float | None = None
        #: A program was skipped for the deadline, or stopped by a time limit, in the last
        #: :func:`~.tightening.tighten`.
        self.cut_short = False
        self.t_max = (1.0 / bound.least_lam(alpha)) * (1.0 + WIDEN)
        radius = math.sqrt(self.cap)            # inf without a cap
        reach = np.maximum(np.abs(self.lower), np.abs(self.upper))
        self.u_abs = np.minimum(reach, radius)
        rows = self.e_u[self.random]
        # w_i = h_i - e_i U over the ball and the box (the tighter of the two)
        ball = (np.linalg.norm(rows, axis=1) * radius if math.isfinite(radius)
                else np.full(rows.shape[0], math.inf))
        box_hi = np.maximum(-rows * self.lower, -rows * self.upper).sum(axis=1)
        box_lo = np.minimum(-rows * self.lower, -rows * self.upper).sum(axis=1)
        base = self.base[self.random]
        self.w_low = down(np.maximum(base - ball, base + box_lo))
        self.w_high = up(np.minimum(base + ball, base + box_hi))
        # w_i >= lam_lo sigma_i >= lam_lo c_i
        self.w_low = np.maximum(self.w_low, down(self.c[self.random] / self.t_max))
        #: Bounds of ``U`` at every plan within the cap: the box, ``|U| <= sqrt(J)`` and
        #: the balls (:func:`~ccoc_ros.solvers.proofs.tightening.narrow_ball`).
        self.u_low = np.maximum(self.lower, -self.u_abs)
        self.u_high = np.minimum(self.upper, self.u_abs)
        self.t_low = np.zeros(self.random.size)
        self.t_high = np.full(self.random.size, self.t_max)
        #: Bounds of ``s_i`` at every plan (``sigma_i`` there): the fraction's envelope uses
        #: them (see :func:`build`); ``sigma_i >= c_i``, and no upper bound until found.
        self.s_low = down(self.c[self.random])
        self.s_high = np.full(self.random.size, math.inf)

    def by_factor(self, values: np.ndarray) -> np.ndarray:
        """Sum ``values`` (one per stacked factor row) over each half-space's rows, shape (k,)."""
        return np.bincount(self.f_row, weights=values, minlength=self.random.size)

    @property
    def nv(self) -> int:
        """Return the number of the relaxation's variables, ``x = (U, t, s, r, w)``."""
        return self.n + 4 * self.random.size

    @property
    def ranges(self) -> np.ndarray:
        """Return a copy of the ``w`` and ``s`` bounds (rows w_low, w_high, s_low, s_high)."""
        return np.stack((self.w_low, self.w_high, self.s_low, self.s_high))

    @ranges.setter
    def ranges(self, value: np.ndarray) -> None:
        self.w_low, self.w_high, self.s_low, self.s_high = (np.array(v, float) for v in value)

    def empty(self) -> bool:
        """Tell whether a ``w``, ``s`` or ``U`` range is empty: no plan within these bounds."""
        return bool(np.any(self.w_low > self.w_high) or np.any(self.s_low > self.s_high)
                    or np.any(self.u_low > self.u_high))

    def risk(self, t: np.ndarray) -> np.ndarray:
        """Return the risk bound ``f(t)`` of ``t = 1 / lam`` (:func:`.cuts.risk`, any shape)."""
        return risk(self.scale, t)

    def cut_table(self, t_low: np.ndarray, t_high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the tangents of every half-space (:func:`.cuts.cut_table` of its settings)."""
        return cut_table(self.scale, t_low, t_high, even=self.cuts_even,
                         geometric=self.cuts_geometric, focus=self.focus)


def static_rows(env: Envelope) -> tuple[Any, ...]:
    """
    Build the rows that no bound changes, once: ``(linear, cones)`` as COO triplets.

    ``linear``: the box, the deterministic half-spaces, ``r >= 0``, the budget and ``w_i =
    h_i - e_i U`` (two rows each); ``cones``: every ``s_i >= ||(F_i U, c_i)||`` and the cost
    cap ``||U|| <= sqrt(J)``.
    """
    if env.static is not None:
        return env.static
    n, k = env.n, env.random.size
    iu, is_, ir, iw = 0, n + k, n + 2 * k, n + 3 * k
    rows: list[Any] = []
    cols: list[Any] = []
    vals: list[Any] = []
    rhs: list[Any] = []
    count = 0

    def block(r: np.ndarray, c: np.ndarray, v: np.ndarray, b: np.ndarray) -> None:
        nonlocal count
        rows.append(r + count)
        cols.append(c)
        vals.append(v)
        rhs.append(b)
        count += b.size

    eye = np.arange(n)
    block(eye, iu + eye, np.ones(n), env.upper.copy())              # the box
    block(eye, iu + eye, -np.ones(n), -env.lower)
    for i in env.fixed:                                              # deterministic rows
        c = np.flatnonzero(env.e_u[i])
        block(np.zeros(c.size, int), iu + c, env.e_u[i][c], np.array([env.base[i]]))
    block(np.arange(k), ir + np.arange(k), -np.ones(k), np.zeros(k))   # r >= 0
    if env.budget:
        block(np.zeros(k, int), ir + np.arange(k), np.ones(k), np.array([env.alpha]))
    # w_i = h_i - e_i U, as two rows: every other row reads w_i as one variable, not e_i's
    # coefficients again (gamma: 3358 -> 2348 nonzeros at N = 5, 95 734 -> 38 510 at N = 40,
    # where a program took 0.57 s and takes 0.36)
    e_q, e_c = np.nonzero(env.e_u[env.random])
    e_v = env.e_u[env.random][e_q, e_c]
    base = env.base[env.random]
    for sign in (1.0, -1.0):
        block(np.r_[np.arange(k), e_q], np.r_[iw + np.arange(k), iu + e_c],
              sign * np.r_[np.ones(k), e_v], sign * base)
    linear = (np.concatenate(rows), np.concatenate(cols), np.concatenate(vals),
              np.concatenate(rhs), count)
    rows, cols, vals, rhs, count = [], [], [], [], 0
    soc = []
    for q in range(k):                                     # s_i >= ||(F_i U, c_i)||
        fi, ci = env.factors[q], env.c[env.random[q]]
        block(np.zeros(1, int), np.array([is_ + q]), -np.ones(1), np.zeros(1))
        rr, cc = np.nonzero(fi)
        block(rr, iu + cc, -fi[rr, cc], np.zeros(fi.shape[0]))
        size = 1 + fi.shape[0]
        if ci > 0.0:
            block(np.zeros(0, int), np.zeros(0, int), np.zeros(0), np.array([ci]))
            size += 1
        soc.append(size)
    if math.isfinite(env.cap):                            # ||U|| <= sqrt(J)
        block(np.zeros(0, int), np.zeros(0, int), np.zeros(0),
              np.array([math.sqrt(env.cap)]))
        block(eye, iu + eye, -np.ones(n), np.zeros(n))
        soc.append(n + 1)
    cones = (np.concatenate(rows), np.concatenate(cols), np.concatenate(vals),
             np.concatenate(rhs), count, soc)
    env.static = (linear, cones)
    return env.static


def tangent_rows(env: Envelope, point: np.ndarray) -> tuple[np.ndarray, ...]:
    """
    Return the tangent plane of each ``s_i >= sigma_i(U)`` cone at ``point``.

    The rows ``s_i >= v_i . (F_i U, c_i)``, ``v_i`` the unit direction of ``(F_i U, c_i)``
    at ``point``: below ``sigma_i(U)`` for every ``U`` (Cauchy-Schwarz, ``||v_i|| <= 1``).
    ``v_i`` is scaled to a norm a little below 1 (past its rounding), and the right-hand
    side raised past the rounding of ``F_i^T v_i`` over the ``U`` box, so each row as stored
    holds at every plan. Returns COO triplets ``(rows, columns, values, rhs)``, one row a
    half-space (``0 >= -s_i`` where ``sigma_i`` is 0 at the point).
    """
    n, k = env.n, env.random.size
    is_ = n + k
    c = env.c[env.random]
    moved = env.f_stack @ point
    seg = env.f_row
    norm = np.sqrt(env.by_factor(moved * moved) + c * c)
    scale = np.where(norm > 0.0, 1.0 / (norm * (1.0 + 8.0 * (env.f_size + 4) * EPS)), 0.0)
    v = moved * scale[seg]                                   # v_F, and v_c = c * scale
    coef = np.zeros((k, n))
    np.add.at(coef, seg, env.f_stack * v[:, None])           # F_i^T v_F, a row each
    bound = np.zeros((k, n))
    np.add.at(bound, seg, np.abs(env.f_stack) * np.abs(v)[:, None])
    reach = np.maximum(np.abs(env.u_low), np.abs(env.u_high))
    gamma = (int(env.f_size.max(initial=0)) + 4) * EPS * 2.0
    rhs = -c * (c * scale) + gamma * (bound @ reach + c * c * scale) + 1e-300
    q, j = np.nonzero(coef)
    rows = np.r_[np.arange(k), q]
    cols = np.r_[is_ + np.arange(k), j]
    vals = np.r_[-np.ones(k), coef[q, j]]
    return rows, cols, vals, rhs


def build(env: Envelope, objective: np.ndarray | None) -> tuple[Any, ...]:
    """
    Build ``min 1/2 x^T P x + q^T x  s.t.  A x + s = b, s in K`` of the relaxation.

    ``x = (U, t, s, r, w)``; ``objective`` None is the cost ``U^T U / cost_scale`` (without
    the cap's cone: see below), else the linear objective ``q``. Returns ``(P, q, A, b,
    cones, bounds, (linear rows, cone sizes))`` with ``bounds`` the ``(low, high)`` every
    plan's point keeps (a bound over the program within them bounds every plan). The rows
    the bounds change (the ``t`` bounds, the McCormick envelope, the risk's tangents) are
    built here; the rest once (:func:`static_rows`).
    """
    import clarabel
    n, k = env.n, env.random.size
    nv = env.nv
    it, is_, ir, iw = n, n + k, n + 2 * k, n + 3 * k
    (lr, lc, lv, lb, lcount), (cr, cc, cv, cb, ccount, soc) = static_rows(env)
    rows, cols, vals, rhs = [lr], [lc], [lv], [lb]
    count = lcount
    qs = np.arange(k)
    tl, tu, wl, wu = env.t_low, env.t_high, env.w_low, env.w_high
    for column, high, low in ((it, tu, tl), (iw, wu, wl)):        # tL <= t <= tU, w too
        for sign, end in ((1.0, high), (-1.0, -low)):
            rows.append(count + qs)
            cols.append(column + qs)
            vals.append(np.full(k, sign))
            rhs.append(end)
            count += k
    # McCormick: s <= tU w + t wL - tU wL and s <= tL w + t wU - tL wU
    for t_end, w_end in ((tu, wl), (tl, wu)):
        rows += [count + qs, count + qs, count + qs]
        cols += [is_ + qs, it + qs, iw + qs]
        vals += [np.ones(k), -w_end, -t_end]
        rhs.append(-t_end * w_end)
        count += k
    slope, intercept = env.cut_table(tl, tu)              # r >= slope t + intercept
    m = slope.shape[1]
    cut_rows = count + np.arange(k * m)
    rows += [cut_rows, cut_rows]
    cols += [it + np.repeat(qs, m), ir + np.repeat(qs, m)]
    vals += [slope.ravel(), -np.ones(k * m)]
    rhs.append(-intercept.ravel())
    count += k * m
    # A pair of opposite half-spaces (e_b = -e_a, equal sigma): w_a + w_b = W, so
    # t_a + t_b >= s (1 / w_a + 1 / w_b) >= 4 s / W, for s = s_a and s = s_b (4 / W
    # taken low). With the risk convex in t, the pair's least risk has t_a = t_b.
    if env.pairs.size:
        kappa = down(4.0 / env.pair_width) * (1.0 - 1e-9)
        npair = env.pairs.shape[0]
        for side in (0, 1):
            at = count + np.arange(npair)
            rows += [at, at, at]
            cols += [it + env.pairs[:, 0], it + env.pairs[:, 1],
                     is_ + env.pairs[:, side]]
            vals += [-np.ones(npair), -np.ones(npair), kappa]
            rhs.append(np.zeros(npair))
            count += npair
    linear = count
    if objective is None and math.isfinite(env.cap):
        # The cost's program leaves the cap out (the last cone): its minimum is the same
        # wherever it is below the cap (and a bound at or above the cap proves the gap
        # either way), while a cap almost met leaves the program a sliver an interior point
        # method stalls in. Its box still keeps |U| <= sqrt(J), and every plan meets both.
        keep = cr < ccount - (n + 1)
        cr, cc, cv, cb, ccount, soc = (cr[keep], cc[keep], cv[keep], cb[:ccount - (n + 1)],
                                       ccount - (n + 1), soc[:-1])
    if objective is None and env.tangent_at is not None:
        # each s_i >= sigma_i(U) cone (the first k) as its tangent plane at a point
        drop = int(np.sum(soc[:k]))
        keep = cr >= drop
        cr, cc, cv, cb, ccount, soc = (cr[keep] - drop, cc[keep], cv[keep], cb[drop:],
                                       ccount - drop, list(soc[k:]))
        planes = tangent_rows(env, env.tangent_at)
        rows.append(count + planes[0])
        cols.append(planes[1])
        vals.append(planes[2])
        rhs.append(planes[3])
        count += k
        linear = count
    rows.append(cr + count)
    cols.append(cc)
    vals.append(cv)
    rhs.append(cb)
    count += ccount
    # The risk against s and w, no t: f(t) = g(t^2) with g(v) = s v / (1 + v) concave,
    # so above its chord on [tL^2, tU^2]: r >= d + m t^2 >= d + m s^2 / (w wU) (as
    # t >= s / w and w <= wU), the rotated cone a w >= s^2 with a = (wU / m) (r - d),
    # i.e. ||(2 s, a - w)|| <= a + w (m, d taken low, wU / m high, the head raised past
    # its rounding: each cone a little looser, never tighter).
    if env.chord:
        m_chord, d_chord = chords(env.scale, tl, tu)
        ratio = up(wu / m_chord)
        # the head raised past the rounding of the right-hand sides: a looser cone
        slack = 8.0 * EPS * np.abs(ratio * d_chord) + 1e-300
        cone_rhs = np.empty(3 * k)
        for part, (r_val, s_val, w_val, const) in enumerate(
                ((-ratio, 0.0, -1.0, -ratio * d_chord + slack),
                 (None, -2.0, 0.0, np.zeros(k)),
                 (-ratio, 0.0, 1.0, -ratio * d_chord))):
            at = count + 3 * qs + part
            if r_val is not None:
                rows.append(at)
                cols.append(ir + qs)
                vals.append(r_val)
            if s_val:
                rows.append(at)
                cols.append(is_ + qs)
                vals.append(np.full(k, s_val))
            if w_val:
                rows.append(at)
                cols.append(iw + qs)
                vals.append(np.full(k, w_val))
            cone_rhs[part::3] = const
        rhs.append(cone_rhs)
        count += 3 * k
        soc = list(soc) + [3] * k
    # The fraction's envelope (Tawarmalani-Sahinidis): t >= s / w for s in [sL, sU] is
    # above ((s + sqrt(sL sU)) / (sqrt(sL) + sqrt(sU)))^2 / w, exact at s = sL and sU:
    # the rotated cone (p s + o)^2 <= t w, i.e. ||(2 (p s + o), t - w)|| <= t + w. Tight
    # where s's range is narrow, however wide w's (McCormick's weakness); p, o taken low.
    fe = np.flatnonzero(np.isfinite(env.s_high) & (env.s_high > 0.0))
    if fe.size:
        root_l, root_u = np.sqrt(np.maximum(env.s_low[fe], 0.0)), np.sqrt(env.s_high[fe])
        slope_env = (1.0 - 1e-9) / (root_l + root_u)
        offset_env = root_l * root_u * slope_env
        at = count + 3 * np.arange(fe.size)
        ones = np.ones(fe.size)
        rows += [at, at, at + 1, at + 2, at + 2]
        cols += [it + fe, iw + fe, is_ + fe, it + fe, iw + fe]
        vals += [-ones, -ones, -2.0 * slope_env, -ones, ones]
        env_rhs = np.zeros(3 * fe.size)
        env_rhs[1::3] = 2.0 * offset_env
        rhs.append(env_rhs)
        count += 3 * fe.size
        soc = list(soc) + [3] * fe.size
    a = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(count, nv))
    cones = [clarabel.NonnegativeConeT(linear)]
    cones += [clarabel.SecondOrderConeT(d) for d in soc]
    if objective is None:
        curve = np.arange(n)                  # diag(2 / cost_scale) on U, 0 elsewhere
        p = sp.csc_matrix((np.full(n, 2.0 / env.cost_scale), curve,
                           np.r_[curve, np.full(nv - n + 1, n)]), shape=(nv, nv))
        qv = np.zeros(nv)
    else:
        p = sp.csc_matrix((nv, nv))
        qv = objective
    # Bounds of every plan's point (U, t = 1 / lam, s = sigma, r = f(t), w = h - e U): U in
    # the box (and the balls), t, s and w in their ranges (s below tU wU), r between f(tL)
    # and f(tU) (f rises), and within alpha under the budget. The dual bound minimises over
    # them, so a narrow box also keeps a dual point's residuals from costing much.
    s_top = up(tu * wu)
    s_low = np.maximum(env.s_low, 0.0)
    s_high = np.minimum(np.where(np.isfinite(env.s_high), env.s_high, s_top), s_top)
    r_low = np.maximum(down(risk(env.scale, tl) * (1.0 - 8.0 * EPS)), 0.0)
    r_high = up(risk(env.scale, tu) * (1.0 + 8.0 * EPS))
    if env.budget:
        r_high = np.minimum(r_high, env.alpha)
    low = np.r_[env.u_low, tl, s_low, r_low, wl]
    high = np.r_[env.u_high, tu, s_high, r_high, wu]
    b = np.concatenate(rhs)
    # Each linear row's data were rounded (products such as tU wL, e U's coefficients):
    # its right-hand side is raised past what that rounding can move a point of the box
    # by (|fl(a) - a|^T |x| + |fl(b) - b| <= 2 eps (|a|^T |x| + |b|)), so that every
    # plan stays inside the program as written in floating point.
    reach = np.maximum(np.abs(low), np.abs(high))
    with np.errstate(invalid='ignore', over='ignore'):
        margin = 8.0 * EPS * ((abs(a) @ reach)[:linear] + np.abs(b[:linear])) + 1e-300
    b[:linear] += np.where(np.isfinite(margin), margin, 0.0)
    return p, qv, a, b, cones, (low, high), (linear, soc)
