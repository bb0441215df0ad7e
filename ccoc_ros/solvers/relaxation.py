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
A lower bound on the joint problem's global optimum: a convex relaxation, bounded from its dual.

The joint problem of a rational tail bound ``r(lam) = a / (b (lam^2 + 1))`` (VP, Cantelli) is

    min U^T U  over the box,  s.t.  e_i U + lam_i sigma_i(U) <= h_i,  lam_i >= lam_lo,
                                    sum_i r(lam_i) <= alpha,

``sigma_i(U) = ||(F_i U, c_i)||`` and ``lam_lo = max(lam_min, r^-1(alpha))``. With ``t_i =
1 / lam_i`` in ``(0, 1 / lam_lo]`` (exact), ``w_i = h_i - e_i U`` and ``s_i >= sigma_i(U)``
(a second-order cone), the only nonconvex constraint is the product ``s_i <= t_i w_i``, and
the risk is ``f(t_i) = (a / b) t_i^2 / (1 + t_i^2)``, convex up to ``t = 1 / sqrt(3)``. The
relaxation replaces the product by its McCormick envelope over bounds ``[tL, tU] x [wL, wU]``
and ``f`` by tangents below its convex envelope on ``[tL, tU]``, and adds the cost cap
``U^T U <= J`` of a known certified plan (which keeps the optimum in). Three families of cuts
make it tight where McCormick is not (a wide ``w`` range):

- the fraction's envelope: ``t_i >= s_i / w_i`` with ``s_i`` in a range ``[sL, sU]`` is above
  ``((s_i + sqrt(sL sU)) / (sqrt(sL) + sqrt(sU)))^2 / w_i`` (Tawarmalani and Sahinidis), a
  rotated cone exact at both ends of the range, so tight however wide ``w``'s is when ``s``'s
  range is narrow (the ``s`` ranges are tightened like the ``w`` ranges);
- pairs of opposite half-spaces (``e_b = -e_a``, equal ``sigma``: the docking box) have
  ``w_a + w_b = W`` fixed, so ``t_a + t_b >= s (1 / w_a + 1 / w_b) >= 4 s / W``, linear;
- chord cones bound each risk by ``s`` and ``w`` alone (see :meth:`Relaxation._program`).

Bounds on ``w``, ``t`` and ``s`` are tightened by solving the relaxation for their least and
greatest values (optimisation-based bound tightening), each round narrowing the envelopes the
next round solves with. The right-hand sides are the certificate's own (not the U-step's,
tightened by its margin), so every certified plan is a point of the relaxation.

Soundness in floating point: a value from the solver is never used as the bound. The bound is
the Lagrangian dual function at the solver's dual point projected into the dual cone (so it is
a valid dual point, whatever the solver's accuracy), minimised in closed form over the
variables' bounds (the cost is separable), less an a-priori bound of every rounding error made
in evaluating it (``gamma_k`` of the dot products). Tangent cuts are shifted down by a margin
above their coefficients' rounding, the envelopes' and the pairs' coefficients lowered by a
relative ``1e-9`` (far above theirs), and every bound that enters the relaxation (``lam_lo``,
the ``w``, ``t`` and ``s`` bounds) is itself such a sound bound, widened by a relative
``1e-12``. What remains assumed: the moment maps and the right-hand sides as computed are the
problem (as they are for the certificate itself).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import functools
import math
import time
from typing import Any

from ccoc_ros.bounds.base import RationalTailBound, TailBound
from ccoc_ros.model.problem import Cost, InputSetKind
from ccoc_ros.solvers.parts import CompiledScenario
from ccoc_ros.solvers.result import Allocation, Solution
import numpy as np
import scipy.sparse as sp

_EPS = np.finfo(float).eps
#: Relative widening of every bound that enters the relaxation.
_WIDEN = 1e-12
#: Tangent cuts per half-space (evenly spaced, plus 8 geometrically towards 0).
CUTS = 12
_GEOMETRIC = np.geomspace(1e-3, 1.0, 8)
_TURN = 1.0 / math.sqrt(3.0)     # f is convex below, concave above
_AROUND = np.array([0.9, 1.0, 1.1])


@dataclass(frozen=True)
class LowerBound:
    """
    A sound lower bound on the global optimum of the joint problem, and how it was found.

    Attributes
    ----------
    value : float
        No certified plan (of total risk bound at most alpha) costs less (``-inf``: no bound).
    cost : float
        Cost of the certified plan the bound is compared with (the relaxation's cost cap).
    gap : float
        ``(cost - value) / cost``: the plan is within this share of the global optimum.
    rounds : int
        Bound-tightening rounds run.
    solves : int
        Conic programs solved.
    time_s : float
        Wall time, s.
    stopped : bool
        The time limit ended the tightening before its rounds were done (the bound is then
        that of the ranges tightened by then: sound, looser).

    """

    value: float
    cost: float
    gap: float
    rounds: int
    solves: int
    time_s: float
    stopped: bool = False


def relative_gap(cost: float, value: float) -> float:
    """Return ``(cost - value) / cost``, 0 when the bound meets the cost, inf without a bound."""
    if not math.isfinite(value) or not cost > 0.0:
        return math.inf
    return max(cost - value, 0.0) / cost


class Relaxation:
    """
    The convex relaxation of one joint problem (initial state, bound, alpha, cost cap).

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
        Also bound each risk by ``s`` and ``w`` alone, a rotated cone (see :meth:`_program`).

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
        self.cap = float(cost_cap) * (1.0 + _WIDEN)
        f = mo.f.reshape(big_m, -1, n)
        self.c = np.asarray(mo.c, float)
        # Half-spaces with a random part (a std factor or noise); the others are e_i U <= h_i.
        self.random = np.flatnonzero(np.any(f != 0.0, axis=(1, 2)) | (self.c > 0.0))
        self.fixed = np.setdiff1d(np.arange(big_m), self.random)
        self.factors = [f[i][np.any(f[i] != 0.0, axis=1)] for i in self.random]
        self.pairs, self.pair_width = _pairs(self.e_u[self.random], self.factors,
                                             self.c[self.random], self.base[self.random])
        self._cache: tuple[Any, ...] | None = None
        #: The risk's tangents: evenly spaced, geometric towards 0, around ``focus`` (k,).
        self.cuts_even, self.cuts_geometric = CUTS, _GEOMETRIC
        self.focus: np.ndarray | None = None
        #: Keep the chord cones (the risk against ``s`` and ``w`` alone; False: without them,
        #: as before they were found, for comparison).
        self.chord = chord
        #: Clarabel's tolerances (None: its defaults). Any accuracy gives a sound bound; a
        #: looser one a slightly weaker bound in fewer iterations.
        self.tolerance: float | None = None
        #: ``time.perf_counter()`` value past which :meth:`solve` solves nothing more (each
        #: program left gives ``-inf``: no bound, so no range changes); None: no limit.
        self.deadline: float | None = None
        #: A program was skipped for the deadline in the last :meth:`tighten`.
        self.cut_short = False
        self.t_max = (1.0 / bound.least_lam(alpha)) * (1.0 + _WIDEN)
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
        self.w_low = _down(np.maximum(base - ball, base + box_lo))
        self.w_high = _up(np.minimum(base + ball, base + box_hi))
        # w_i >= lam_lo sigma_i >= lam_lo c_i
        self.w_low = np.maximum(self.w_low, _down(self.c[self.random] / self.t_max))
        self.t_low = np.zeros(self.random.size)
        self.t_high = np.full(self.random.size, self.t_max)
        #: Bounds of ``s_i`` at every plan (``sigma_i`` there): the fraction's envelope uses
        #: them (see :meth:`_program`); ``sigma_i >= c_i``, and no upper bound until found.
        self.s_low = _down(self.c[self.random])
        self.s_high = np.full(self.random.size, math.inf)

    # -- the conic program -------------------------------------------------------------------

    def _static(self) -> tuple[Any, ...]:
        """
        Build the rows that no bound changes, once: ``(linear, cones)`` as COO triplets.

        ``linear``: the box, the deterministic half-spaces, ``r >= 0`` and the budget;
        ``cones``: every ``s_i >= ||(F_i U, c_i)||`` and the cost cap ``||U|| <= sqrt(J)``.
        Also the ``e_i`` of each random half-space as (columns, values).
        """
        if self._cache is not None:
            return self._cache
        n, k = self.n, self.random.size
        iu, is_, ir = 0, n + k, n + 2 * k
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
        block(eye, iu + eye, np.ones(n), self.upper.copy())              # the box
        block(eye, iu + eye, -np.ones(n), -self.lower)
        for i in self.fixed:                                              # deterministic rows
            c = np.flatnonzero(self.e_u[i])
            block(np.zeros(c.size, int), iu + c, self.e_u[i][c], np.array([self.base[i]]))
        block(np.arange(k), ir + np.arange(k), -np.ones(k), np.zeros(k))   # r >= 0
        if self.budget:
            block(np.zeros(k, int), ir + np.arange(k), np.ones(k), np.array([self.alpha]))
        linear = (np.concatenate(rows), np.concatenate(cols), np.concatenate(vals),
                  np.concatenate(rhs), count)
        rows, cols, vals, rhs, count = [], [], [], [], 0
        soc = []
        for q in range(k):                                     # s_i >= ||(F_i U, c_i)||
            fi, ci = self.factors[q], self.c[self.random[q]]
            block(np.zeros(1, int), np.array([is_ + q]), -np.ones(1), np.zeros(1))
            rr, cc = np.nonzero(fi)
            block(rr, iu + cc, -fi[rr, cc], np.zeros(fi.shape[0]))
            size = 1 + fi.shape[0]
            if ci > 0.0:
                block(np.zeros(0, int), np.zeros(0, int), np.zeros(0), np.array([ci]))
                size += 1
            soc.append(size)
        if math.isfinite(self.cap):                            # ||U|| <= sqrt(J)
            block(np.zeros(0, int), np.zeros(0, int), np.zeros(0),
                  np.array([math.sqrt(self.cap)]))
            block(eye, iu + eye, -np.ones(n), np.zeros(n))
            soc.append(n + 1)
        cones = (np.concatenate(rows), np.concatenate(cols), np.concatenate(vals),
                 np.concatenate(rhs), count, soc)
        # the e_i of the random half-spaces as triplets (half-space, column, value)
        e_q, e_c = np.nonzero(self.e_u[self.random])
        self._cache = (linear, cones, (e_q, e_c, self.e_u[self.random][e_q, e_c]))
        return self._cache

    def _program(self, objective: np.ndarray | None) -> tuple[Any, ...]:
        """
        Build ``min 1/2 x^T P x + q^T x  s.t.  A x + s = b, s in K`` of the relaxation.

        ``x = (U, t, s, r)``; ``objective`` None is the cost ``U^T U``, else the linear
        objective ``q``. Returns ``(P, q, A, b, cones, bounds, (linear rows, cone sizes))``
        with ``bounds`` the ``(low, high)`` every feasible ``x`` keeps. The rows the bounds
        change (the ``t`` bounds, the McCormick envelope, the risk's tangents) are built
        here; the rest once (:meth:`_static`).
        """
        import clarabel
        n, k = self.n, self.random.size
        nv = n + 3 * k
        it, is_, ir = n, n + k, n + 2 * k
        (lr, lc, lv, lb, lcount), (cr, cc, cv, cb, ccount, soc), e_rows = self._static()
        rows, cols, vals, rhs = [lr], [lc], [lv], [lb]
        count = lcount
        qs = np.arange(k)
        tl, tu, wl, wu = self.t_low, self.t_high, self.w_low, self.w_high
        base = self.base[self.random]
        for sign, bound in ((1.0, tu), (-1.0, -tl)):                    # tL <= t <= tU
            rows.append(count + qs)
            cols.append(it + qs)
            vals.append(np.full(k, sign))
            rhs.append(bound)
            count += k
        e_q, e_c, e_v = e_rows
        # wL <= w <= wU, w = h - e U: e U <= h - wL and -e U <= wU - h
        for sign, end in ((1.0, base - wl), (-1.0, wu - base)):
            rows.append(count + e_q)
            cols.append(e_c)
            vals.append(sign * e_v)
            rhs.append(end)
            count += k
        # McCormick: s <= tU w + t wL - tU wL and s <= tL w + t wU - tL wU (w = h - e U)
        for t_end, w_end in ((tu, wl), (tl, wu)):
            rows += [count + qs, count + qs, count + e_q]
            cols += [is_ + qs, it + qs, e_c]
            vals += [np.ones(k), -w_end, t_end[e_q] * e_v]
            rhs.append(t_end * (base - w_end))
            count += k
        slope, intercept = self.cut_table(tl, tu)              # r >= slope t + intercept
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
        if self.pairs.size:
            kappa = _down(4.0 / self.pair_width) * (1.0 - 1e-9)
            npair = self.pairs.shape[0]
            for side in (0, 1):
                at = count + np.arange(npair)
                rows += [at, at, at]
                cols += [it + self.pairs[:, 0], it + self.pairs[:, 1],
                         is_ + self.pairs[:, side]]
                vals += [-np.ones(npair), -np.ones(npair), kappa]
                rhs.append(np.zeros(npair))
                count += npair
        linear = count
        rows.append(cr + count)
        cols.append(cc)
        vals.append(cv)
        rhs.append(cb)
        count += ccount
        # The risk against s and w, no t: f(t) = g(t^2) with g(v) = s v / (1 + v) concave,
        # so above its chord on [tL^2, tU^2]: r >= d + m t^2 >= d + m s^2 / (w wU) (as
        # t >= s / w and w <= wU), the rotated cone a w >= s^2 with a = (wU / m) (r - d),
        # i.e. ||(2 s, a - w)|| <= a + w, w = h - e U (m, d taken low, wU / m high, the
        # head raised past its rounding: each cone a little looser, never tighter).
        if self.chord:
            m_chord, d_chord = self._chords(tl, tu)
            ratio = _up(wu / m_chord)
            # the head raised past the rounding of the right-hand sides: a looser cone
            slack = 8.0 * _EPS * (np.abs(base) + np.abs(ratio * d_chord)) + 1e-300
            cone_rhs = np.empty(3 * k)
            for part, (r_val, s_val, e_sign, const) in enumerate(
                    ((-ratio, 0.0, 1.0, base - ratio * d_chord + slack),
                     (None, -2.0, 0.0, np.zeros(k)),
                     (-ratio, 0.0, -1.0, -ratio * d_chord - base))):
                at = count + 3 * qs + part
                if r_val is not None:
                    rows.append(at)
                    cols.append(ir + qs)
                    vals.append(r_val)
                if s_val:
                    rows.append(at)
                    cols.append(is_ + qs)
                    vals.append(np.full(k, s_val))
                if e_sign:
                    rows.append(count + 3 * e_q + part)
                    cols.append(e_c)
                    vals.append(e_sign * e_v)
                cone_rhs[part::3] = const
            rhs.append(cone_rhs)
            count += 3 * k
            soc = list(soc) + [3] * k
        # The fraction's envelope (Tawarmalani-Sahinidis): t >= s / w for s in [sL, sU] is
        # above ((s + sqrt(sL sU)) / (sqrt(sL) + sqrt(sU)))^2 / w, exact at s = sL and sU:
        # the rotated cone (p s + o)^2 <= t w, i.e. ||(2 (p s + o), t - w)|| <= t + w. Tight
        # where s's range is narrow, however wide w's (McCormick's weakness); p, o taken low.
        env = np.flatnonzero(np.isfinite(self.s_high) & (self.s_high > 0.0))
        if env.size:
            root_l, root_u = np.sqrt(np.maximum(self.s_low[env], 0.0)), np.sqrt(self.s_high[env])
            slope_env = (1.0 - 1e-9) / (root_l + root_u)
            offset_env = root_l * root_u * slope_env
            e_mask = np.isin(e_q, env)
            where = np.full(k, -1)
            where[env] = np.arange(env.size)
            at0 = count + 3 * where[e_q[e_mask]]
            at = count + 3 * np.arange(env.size)
            rows += [at, at0, at + 1, at + 2, at0 + 2]
            cols += [it + env, e_c[e_mask], is_ + env, it + env, e_c[e_mask]]
            vals += [-np.ones(env.size), e_v[e_mask], -2.0 * slope_env, -np.ones(env.size),
                     -e_v[e_mask]]
            env_rhs = np.empty(3 * env.size)
            env_rhs[0::3], env_rhs[1::3], env_rhs[2::3] = (base[env], 2.0 * offset_env,
                                                           -base[env])
            rhs.append(env_rhs)
            count += 3 * env.size
            soc = list(soc) + [3] * env.size
        a = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(count, nv))
        cones = [clarabel.NonnegativeConeT(linear)]
        cones += [clarabel.SecondOrderConeT(d) for d in soc]
        if objective is None:
            p = sp.diags(np.r_[np.full(n, 2.0), np.zeros(3 * k)]).tocsc()
            qv = np.zeros(nv)
        else:
            p = sp.csc_matrix((nv, nv))
            qv = objective
        low = np.r_[np.maximum(self.lower, -self.u_abs), tl, np.zeros(k), np.zeros(k)]
        # r_i <= alpha within the budget; without it, r_i <= f(tU) at every plan's own r
        r_high = (np.full(k, self.alpha) if self.budget
                  else _up(self.risk(tu)))
        high = np.r_[np.minimum(self.upper, self.u_abs), tu, _up(tu * wu), r_high]
        b = np.concatenate(rhs)
        # Each linear row's data were rounded (products such as tU wL, e U's coefficients):
        # its right-hand side is raised past what that rounding can move a point of the box
        # by (|fl(a) - a|^T |x| + |fl(b) - b| <= 2 eps (|a|^T |x| + |b|)), so that every
        # plan stays inside the program as written in floating point.
        reach = np.maximum(np.abs(low), np.abs(high))
        with np.errstate(invalid='ignore', over='ignore'):
            margin = 8.0 * _EPS * (abs(a[:linear]) @ reach + np.abs(b[:linear])) + 1e-300
        b[:linear] += np.where(np.isfinite(margin), margin, 0.0)
        return p, qv, a, b, cones, (low, high), (linear, soc)

    def cuts(self, t_low: float, t_high: float) -> list[tuple[float, float]]:
        """
        Tangents of ``f(t) = s t^2 / (1 + t^2)`` below it on ``[t_low, t_high]``.

        ``f`` is convex up to ``1 / sqrt(3)``; past it, the convex envelope is the tangent
        through ``(t_high, f(t_high))``, touching at ``tau``. Tangents at points in
        ``[t_low, tau]`` (``tau`` taken a little low) are below ``f`` on the whole interval.
        When ``t_low`` is past ``tau`` (a box of large risks: ``f'(t_low)`` at least the chord's
        slope) the envelope is the chord through ``(t_low, f(t_low))`` and ``(t_high,
        f(t_high))``, and every cut of the interval is that chord. Each is lowered by more than
        its coefficients' rounding.
        """
        slope, intercept = self.cut_table(np.array([t_low]), np.array([t_high]))
        return list(zip(slope[0].tolist(), intercept[0].tolist()))

    def cut_table(self, t_low: np.ndarray, t_high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        Return the tangents of every half-space as ``(slopes, intercepts)``, shape (k, m).

        ``cuts_even`` points evenly over ``[t_low, tau]``, ``cuts_geometric`` towards
        ``t_low`` and, with ``focus`` set, three at and around each half-space's focus (see
        :meth:`cuts`); duplicates are harmless.
        """
        end = np.array([_touch(self.scale, float(h)) * (1.0 - 1e-9) if h > _TURN else h
                        for h in t_high.tolist()])
        end = np.maximum(end, t_low)
        even = t_low[:, None] + (end - t_low)[:, None] * np.linspace(0.0, 1.0, self.cuts_even)
        parts = [even, np.maximum(end[:, None] * self.cuts_geometric, t_low[:, None])]
        if self.focus is not None:        # tangents at and around given points
            parts.append(np.clip(self.focus[:, None] * _AROUND, t_low[:, None], end[:, None]))
        x = np.concatenate(parts, axis=1)
        q = 1.0 + x * x
        f = self.scale * x * x / q
        df = 2.0 * self.scale * x / (q * q)
        margin = 8.0 * _EPS * (np.abs(f) + np.abs(x * df) + np.abs(df) * t_high[:, None])
        slope, intercept = df, f - x * df - margin - 1e-300
        chord = _chord_rows(self.scale, t_low, t_high)
        if np.any(chord[0]):
            rows = chord[0]
            slope[rows], intercept[rows] = chord[1][:, None], chord[2][:, None]
        return slope, intercept

    def risk(self, t: np.ndarray) -> np.ndarray:
        """Return the risk bound ``f(t) = s t^2 / (1 + t^2)`` of ``t = 1 / lam`` (any shape)."""
        return self.scale * t * t / (1.0 + t * t)

    def _chords(self, t_low: np.ndarray, t_high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        Chord of ``g(v) = s v / (1 + v)`` over ``[tL^2, tU^2]``: ``(m, d)``, each shape (k,).

        ``g`` is concave, so ``g(v) >= d + m v`` on the interval; both are lowered by more
        than their rounding (a zero-width interval takes the tangent, ``g`` is above it too).
        """
        vl, vu = t_low * t_low, t_high * t_high
        gl, gu = self.risk(t_low), self.risk(t_high)
        wide = vu - vl > 1e-12 * np.maximum(vu, 1e-300)
        with np.errstate(divide='ignore', invalid='ignore'):
            m = np.where(wide, (gu - gl) / (vu - vl), self.scale / (1.0 + vu) ** 2)
        m = np.maximum(m * (1.0 - 1e-9), 1e-300)
        d = gl - m * vl
        d = d - 8.0 * _EPS * (np.abs(gl) + np.abs(m * vl)) - 1e-300
        return m, d

    # -- solving and bounding ----------------------------------------------------------------

    def tighten(self, rounds: int, rows: int,
                deadline: float | None = None) -> tuple[float, int, int]:
        """
        Tighten the ``w``, ``t`` and ``s`` bounds in place and bound the cost after each round.

        Parameters
        ----------
        rounds : int
            Rounds (0: the cost's bound with the bounds as they are).
        rows : int
            Half-spaces whose ``w`` and ``t`` bounds each round tightens (the widest relative
            ``w`` ranges); then every ``s`` range (:meth:`narrow`).
        deadline : float, optional
            ``time.perf_counter()`` value after which no new program is solved (the bounds
            found so far are kept).

        Returns
        -------
        tuple
            The best bound on the cost, the programs solved, the rounds run.

        """
        best = self.solve()[0]
        solves, done = 1, 0
        k = self.random.size
        keep, self.deadline = self.deadline, deadline
        self.cut_short = False
        try:
            for _ in range(rounds):
                if deadline is not None and time.perf_counter() > deadline:
                    self.cut_short = True
                    break
                width = self.w_high - self.w_low
                chosen = np.argsort(-width / np.maximum(np.abs(self.w_high), 1e-300))[:rows]
                solves += 3 * len(chosen) + 2 * k
                if not (self.narrow(chosen, s=False, t=True)
                        and self.narrow(range(k), w=False)):       # and every s range
                    break                   # a range came out empty: no plan (see empty)
                self.deadline = None        # the ranges narrowed by now count, past it too
                best = max(best, self.solve()[0])
                self.deadline = deadline
                solves += 1
                done += 1
        finally:
            self.deadline = keep
        return best, solves, done

    @property
    def ranges(self) -> np.ndarray:
        """Return a copy of the ``w`` and ``s`` bounds (rows w_low, w_high, s_low, s_high)."""
        return np.stack((self.w_low, self.w_high, self.s_low, self.s_high))

    @ranges.setter
    def ranges(self, value: np.ndarray) -> None:
        self.w_low, self.w_high, self.s_low, self.s_high = (np.array(v, float) for v in value)

    def narrow(self, rows: Any, into: 'Relaxation | None' = None, *, s: bool = True,
               w: bool = True, t: bool = False) -> bool:
        """
        Tighten the ranges of ``rows`` by their least and greatest values over this program.

        Each is a program over this relaxation (``min s_i``, ``max s_i``, ``min w_i``, ``max
        w_i``, ``max t_i``): each plan's ``(U, t, s = sigma, r)`` is a point of it, so its
        ``sigma_i``, ``w_i`` and ``t_i`` stay within them. The fraction's envelope
        (:meth:`_program`) tightens with the ``s`` range, and the next ranges with it.

        Parameters
        ----------
        rows : sequence of int
            Random half-spaces (indices into ``random``).
        into : Relaxation, optional
            The relaxation whose bounds take the result (default: this one), e.g. one without
            the budget bounded by this one with it.
        s, w, t : bool
            Which ranges: ``s`` and ``w`` both ends, ``t`` its upper end.

        Returns
        -------
        bool
            False when a range came out empty: no plan within these bounds.

        """
        target = self if into is None else into
        rows = [int(q) for q in rows]
        k = self.random.size
        objectives = []
        for q in rows:
            if s:
                grad = np.zeros(self.n + 3 * k)
                grad[self.n + k + q] = 1.0
                objectives += [grad, -grad]                    # min s_i, -max s_i
            if w:
                grad = np.zeros(self.n + 3 * k)
                grad[:self.n] = self.e_u[self.random[q]]
                objectives += [-grad, grad]   # min w_i = h_i + min(-e_i U); max w_i = h_i - min
            if t:
                grad = np.zeros(self.n + 3 * k)
                grad[self.n + q] = -1.0
                objectives.append(grad)                        # -max t_i
        found = iter(self.solve(objectives) if objectives else [])
        for q in rows:
            if s:
                low, high = next(found), next(found)
                if math.isfinite(low):
                    target.s_low[q] = max(target.s_low[q], float(_down(low)))
                if math.isfinite(high):
                    target.s_high[q] = min(target.s_high[q], float(_up(-high)))
            if w:
                i = self.random[q]
                low, high = next(found), next(found)
                if not math.isnan(low):         # -inf: no bound, no change; inf: empty
                    target.w_low[q] = max(target.w_low[q], float(_down(self.base[i] + low)))
                if not math.isnan(high):
                    target.w_high[q] = min(target.w_high[q], float(_up(self.base[i] - high)))
            if t:
                high = next(found)
                if math.isfinite(high):
                    target.t_high[q] = min(target.t_high[q], float(_up(-high)))
        return not target.empty()

    def empty(self) -> bool:
        """Tell whether a ``w`` or ``s`` range is empty: no plan within these bounds."""
        return bool(np.any(self.w_low > self.w_high) or np.any(self.s_low > self.s_high))

    def cap_t(self) -> bool:
        """
        Lower each ``t_i``'s upper bound to what the budget leaves it: ``f(t_i) <= alpha - rest``.

        Every plan within the budget has ``sum_j f(t_j) <= alpha`` and ``f(t_j) >= f(t_low_j)``
        (``f`` rises), so ``f(t_i) <= alpha - sum_{j != i} f(t_low_j)``: closed form, no
        program. The others' risks are taken low and the cap widened, so no plan is cut off.

        Returns
        -------
        bool
            False when the box's lower ends alone spend more than alpha: no plan in it.
            (A relaxation without the budget is left as it is.)

        """
        if not self.budget:
            return True
        tl = self.t_low
        floor = self.risk(tl) * (1.0 - 8.0 * _EPS)
        total = float(np.sum(floor))
        if total * (1.0 - 8.0 * _EPS * floor.size) > self.alpha:
            return False
        # the rounding of the sums, as an absolute slack (rest may be a small difference);
        # a rest at or below 0 (the others alone above alpha, past that slack) caps t at 0
        rest = (self.alpha - (total - floor)) + 16.0 * _EPS * (self.alpha + total)
        rest = np.maximum(rest, 0.0)
        with np.errstate(divide='ignore', invalid='ignore'):
            cap = np.where(rest < self.scale, np.sqrt(rest / (self.scale - rest)), math.inf)
        self.t_high = np.minimum(self.t_high, _up(cap * (1.0 + 1e-9)))
        return bool(np.all(self.t_high >= tl))

    def solve(self, objectives: list[np.ndarray] | None = None) -> list[float]:
        """
        Return sound lower bounds on the relaxation's minima (``-inf`` where there is none).

        Parameters
        ----------
        objectives : list of ndarray, shape (n + 3k,), optional
            Linear objectives over ``(U, t, s, r)``, one program each (the same constraints:
            one factorisation pattern, the objective updated); default: the cost ``U^T U``.

        Returns
        -------
        list of float

        """
        import clarabel
        linear_only = objectives is not None
        first = None if objectives is None else objectives[0]
        if self.deadline is not None and time.perf_counter() > self.deadline:
            self.cut_short = True           # past the deadline: not even the program is built
            return [-math.inf] * (1 if objectives is None else len(objectives))
        p, q, a, b, cones, (low, high), (linear, soc) = self._program(first)
        solver = clarabel.DefaultSolver(p, q, a, b, cones, self._settings())
        out = []
        for objective in ([q] if objectives is None else objectives):
            if self.deadline is not None and time.perf_counter() > self.deadline:
                self.cut_short = True
                out.append(-math.inf)               # past the deadline: no bound, no change
                continue
            if linear_only:
                solver.update(q=objective)
            out.append(_sane(*_bound_of(solver.solve(), p, objective, a, b, linear, soc, low,
                                        high))[0])
        return out

    def solve_point(self, objective: np.ndarray | None = None) -> tuple[float, np.ndarray | None]:
        """
        Solve the relaxation for the cost (or ``objective``): a sound bound and the point.

        Returns
        -------
        tuple
            The bound (``inf`` when the relaxation is proven infeasible: no certified plan
            within these bounds; ``-inf`` without a bound), and ``x = (U, t, s, r)`` (None
            when the solver has none).

        """
        import clarabel
        p, q, a, b, cones, (low, high), (linear, soc) = self._program(objective)
        return _sane(*_bound_of(clarabel.DefaultSolver(p, q, a, b, cones,
                                                       self._settings()).solve(),
                                p, q, a, b, linear, soc, low, high))

    def _settings(self) -> Any:
        """Clarabel's settings: quiet, no presolve (objective updates), ``tolerance``."""
        import clarabel
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False
        if self.tolerance is not None:
            for name in ('tol_gap_abs', 'tol_gap_rel', 'tol_feas'):
                setattr(settings, name, self.tolerance)
        return settings


def _sane(value: float, x: np.ndarray | None) -> tuple[float, np.ndarray | None]:
    """No bound from a NaN (``-inf``), no point with a non-finite entry (None)."""
    if math.isnan(value):
        value = -math.inf
    return value, (x if x is not None and np.all(np.isfinite(x)) else None)


def _bound_of(sol: Any, p: sp.csc_matrix, q: np.ndarray, a: sp.csc_matrix, b: np.ndarray,
              linear: int, soc: list[int], low: np.ndarray,
              high: np.ndarray) -> tuple[float, np.ndarray | None]:
    """
    Turn a Clarabel solution into a sound bound (and its point).

    A primal-infeasible status carries a Farkas ray in ``z``: where the dual bound of the
    feasibility problem (no objective) at that ray is positive, no point satisfies the
    constraints, and the bound is ``inf``.
    """
    import clarabel
    z = np.asarray(sol.z, float)
    if z.size != b.size or not np.all(np.isfinite(z)):
        return -math.inf, None
    if sol.status in (clarabel.SolverStatus.PrimalInfeasible,
                      clarabel.SolverStatus.AlmostPrimalInfeasible):
        zero = np.zeros(q.size)
        ray = dual_bound(zero, zero, a, b, z, linear, soc, low, high)
        return (math.inf if ray > 0.0 else -math.inf), None
    x = np.asarray(sol.x, float)
    value = dual_bound(p.diagonal(), q, a, b, z, linear, soc, low, high)
    return value, (x if x.size == q.size and np.all(np.isfinite(x)) else None)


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
        return _dual_value(p_diag, q, a, b, z, linear, soc, low, high)


def _dual_value(p_diag: np.ndarray, q: np.ndarray, a: sp.csc_matrix, b: np.ndarray,
                z: np.ndarray, linear: int, soc: list[int], low: np.ndarray,
                high: np.ndarray) -> float:
    """Evaluate :func:`dual_bound` (its overflows give ``-inf``)."""
    y = z.copy()
    y[:linear] = np.maximum(y[:linear], 0.0)
    start = linear
    for size in soc:
        head, tail = start, y[start + 1:start + size]
        norm = float(np.linalg.norm(tail)) * (1.0 + 4.0 * (size + 2) * _EPS)
        y[head] = max(y[head], norm)
        start += size
    g = q + a.T @ y
    # |fl(g) - g| <= gamma_k (|q| + |A|^T |y|), k the longest column plus one
    k = int(np.max(np.diff(a.indptr), initial=0)) + 2
    gamma = k * _EPS / (1.0 - k * _EPS)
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
    value -= 2.0 * (terms + 8) * _EPS * total
    return value if math.isfinite(value) else -math.inf


def _pairs(e: np.ndarray, factors: list[np.ndarray], c: np.ndarray,
           base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Find the pairs of opposite random half-spaces: ``e_b = -e_a`` and the same ``sigma``.

    Parameters
    ----------
    e : ndarray, shape (k, n)
        The ``e_i`` of the random half-spaces.
    factors : list of ndarray
        Their std factors ``F_i`` (nonzero rows).
    c : ndarray, shape (k,)
        Their noise terms.
    base : ndarray, shape (k,)
        Their right-hand sides less the initial state's part.

    Returns
    -------
    tuple
        ``pairs`` (indices into the random half-spaces, shape (p, 2)) and ``W = base_a +
        base_b`` (``w_a + w_b`` at every ``U``, taken high), shape (p,).

    """
    found: list[tuple[int, int]] = []
    taken: set[int] = set()
    for a in range(e.shape[0]):
        if a in taken:
            continue
        for b in range(a + 1, e.shape[0]):
            if (b not in taken and c[a] == c[b] and factors[a].shape == factors[b].shape
                    and np.array_equal(e[a], -e[b])
                    and (np.array_equal(factors[a], factors[b])
                         or np.array_equal(factors[a], -factors[b]))):
                found.append((a, b))
                taken.update((a, b))
                break
    pairs = np.array(found, dtype=int).reshape(-1, 2)
    width = _up(base[pairs[:, 0]] + base[pairs[:, 1]]) if found else np.zeros(0)
    return pairs, width


def _f(scale: float, t: float) -> tuple[float, float]:
    """``f(t) = scale t^2 / (1 + t^2)`` and its derivative."""
    q = 1.0 + t * t
    return scale * t * t / q, 2.0 * scale * t / (q * q)


def _chord_rows(scale: float, t_low: np.ndarray,
                t_high: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Find the intervals whose convex envelope of ``f`` is the chord, and that chord.

    On ``[tL, tU]`` ``d = f - chord`` is zero at both ends, convex then concave (``f`` has one
    inflection), so ``d >= 0`` whenever ``d'(tL) = f'(tL) - slope >= 0``: the chord is below
    ``f`` exactly when ``f'(tL)`` is at least its slope, and the tangent at ``tL`` (the cut of
    least slope there) is below ``f`` exactly when it is at most. Where rounding decides the
    comparison the two lines differ by less than the margin the chord is lowered by. A zero
    width takes the tangent at the point.

    Returns
    -------
    tuple
        ``mask`` (k,) of the chord intervals, and their slopes and intercepts (each of the
        size of ``mask.sum()``).

    """
    q = 1.0 + t_low * t_low
    fl, dl = scale * t_low * t_low / q, 2.0 * scale * t_low / (q * q)
    fh = scale * t_high * t_high / (1.0 + t_high * t_high)
    width = t_high - t_low
    with np.errstate(divide='ignore', invalid='ignore'):
        chord = np.where(width > 0.0, (fh - fl) / width, dl)
    mask = (t_low > 0.0) & (dl >= chord)
    slope = chord[mask]
    spread = (np.abs(dl[mask]) + np.abs(slope)) * (t_high[mask] + t_low[mask])
    margin = 16.0 * _EPS * (fl[mask] + fh[mask] + spread) + 1e-300
    return mask, slope, fl[mask] - slope * t_low[mask] - margin


@functools.lru_cache(maxsize=4096)
def _touch(scale: float, end: float) -> float:
    """Find the point in ``(0, 1 / sqrt 3)`` whose tangent to ``f`` meets ``(end, f(end))``."""
    lo, hi = 0.0, _TURN
    f_end = _f(scale, end)[0]
    for _ in range(64):           # h(x) = f(x) + f'(x) (end - x) increases on the convex part
        mid = 0.5 * (lo + hi)
        f, df = _f(scale, mid)
        if f + df * (end - mid) < f_end:
            lo = mid
        else:
            hi = mid
    return lo


def _down(x: np.ndarray | float) -> np.ndarray:
    """Widen a computed lower bound by a relative ``1e-12`` (and an absolute hair)."""
    x = np.asarray(x, float)
    with np.errstate(invalid='ignore'):
        return np.where(np.isfinite(x), x - _WIDEN * np.abs(x) - 1e-300, x)


def _up(x: np.ndarray | float) -> np.ndarray:
    """Widen a computed upper bound by a relative ``1e-12``."""
    x = np.asarray(x, float)
    with np.errstate(invalid='ignore'):
        return np.where(np.isfinite(x), x + _WIDEN * np.abs(x) + 1e-300, x)


def lower_bound(problem: CompiledScenario, x0: np.ndarray, bound: RationalTailBound,
                alpha: float, cost: float, *, rounds: int = 1, rows: int = 16,
                time_limit: float | None = None) -> LowerBound:
    """
    Bound the joint problem's global optimum from below, given a certified plan's cost.

    Parameters
    ----------
    problem : CompiledScenario
        The compiled problem (box inputs).
    x0 : ndarray, shape (state dimension,)
        Initial state.
    bound : RationalTailBound
        VP or Cantelli.
    alpha : float
        Joint violation probability allowed.
    cost : float
        Cost ``U^T U`` of a certified plan (the relaxation's cap).
    rounds : int
        Bound-tightening rounds (0: the relaxation with the a-priori bounds only).
    rows : int
        Half-spaces whose bounds each round tightens: those of the widest ``w`` range
        ``wU - wL`` relative to ``wU`` (see Notes).
    time_limit : float, optional
        No new tightening solve starts after it, s.

    Returns
    -------
    LowerBound

    Notes
    -----
    Every round solves ``min w_i``, ``max w_i`` and ``max t_i`` over the current relaxation
    for the ``rows`` half-spaces of the widest ``w`` ranges, then ``min s_i`` and ``max s_i``
    for every half-space, then the relaxation itself with the new bounds (the McCormick
    envelope, the fraction's envelope and the risk's convex envelope narrow with them); each
    new bound is a sound bound of a relaxation of the same problem, so none is lost, and the
    best value of the rounds is returned. On the paper cases (VP) one round of 16 takes the
    gap from 7.8% / 9.6% (the a-priori bounds, which give every ``lam_i`` its least value) to
    0.18% / 0.49% (gamma / beta), about 1.5 s; two rounds 0.018% / 0.055% in ~3.7 s.

    """
    start = time.perf_counter()
    relax = Relaxation(problem, x0, bound, alpha, cost)
    deadline = None if time_limit is None else start + time_limit
    best, solves, done = relax.tighten(rounds, rows, deadline)
    return LowerBound(value=best, cost=float(cost), gap=relative_gap(cost, best), rounds=done,
                      solves=solves, time_s=time.perf_counter() - start,
                      stopped=relax.cut_short)


def has_lower_bound(problem: CompiledScenario, bound: TailBound, sol: Solution) -> bool:
    """Tell whether :func:`lower_bound` applies: a certified joint plan of VP or Cantelli."""
    sc = problem.scenario
    return (sol.ok and sol.allocation is Allocation.JOINT and isinstance(bound, RationalTailBound)
            and sc.inputs.kind is InputSetKind.BOX and sc.cost is Cost.QUADRATIC)


def with_lower_bound(problem: CompiledScenario, sol: Solution, bound: TailBound,
                     x0: np.ndarray, alpha: float, time_limit: float | None = None) -> Solution:
    """
    Return ``sol`` with ``lower_bound`` and ``gap`` (and the bound's time in ``extra``).

    Parameters
    ----------
    problem : CompiledScenario
        The compiled problem solved.
    sol : Solution
        Its solution.
    bound : TailBound
        The bound it was solved with.
    x0 : ndarray, shape (state dimension,)
        Initial state.
    alpha : float
        Joint violation probability allowed.
    time_limit : float, optional
        Tightening time box, s (:func:`lower_bound`; the bound's last relaxation solve may
        run past it). None: the tightening's rounds run to their end.

    Returns
    -------
    Solution
        Unchanged where no bound applies (see :func:`has_lower_bound`); ``extra`` gains
        ``lower_bound_time_s``, ``lower_bound_solves`` and ``lower_bound_stopped`` (the time
        box ended the tightening early).

    """
    if not has_lower_bound(problem, bound, sol):
        return sol
    assert isinstance(bound, RationalTailBound)
    found = lower_bound(problem, x0, bound, alpha, sol.cost, time_limit=time_limit)
    extra = {**sol.extra, 'lower_bound_time_s': found.time_s,
             'lower_bound_solves': found.solves, 'lower_bound_stopped': found.stopped}
    return replace(sol, lower_bound=found.value, gap=found.gap, extra=extra)
