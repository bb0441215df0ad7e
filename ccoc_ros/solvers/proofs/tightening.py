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
Range tightening: the ``w``, ``t``, ``s`` and ``U`` ranges a relaxation is built on, narrowed.

Ball steps (:func:`shrink`: every plan within the cap lies in a ball the cost program's dual
point gives, and :func:`narrow_ball` narrows every range to it in closed form, one program a
step), optimisation-based bound tightening (:func:`narrow`: each range's least and greatest
value over the relaxation itself, every plan a point of it), the closed-form cap of each
``t_i`` by the budget the others leave (:func:`cap_t`), and the steps and rounds with the
cost's bound after each (:func:`tighten`). Each function takes the relaxation's ranges (an
:class:`~ccoc_ros.solvers.proofs.program.Envelope`) and its ``solve`` (sound bounds of linear
objectives over it); every range it sets is a sound bound, widened past its rounding.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable

from ccoc_ros.solvers.dual_bound import down, EPS, up
from ccoc_ros.solvers.proofs.cuts import risk
from ccoc_ros.solvers.proofs.program import Envelope
import numpy as np

#: Sound lower bounds of linear objectives over a relaxation (``None``: its cost).
Solve = Callable[[Any], list]
#: The cost's sound bound over a relaxation, the ball of plans and the relaxation's point's
#: ``t``: ``(value, centre, radius, t)`` (see :func:`shrink`).
Cost = Callable[[], tuple]
#: Ball steps at most after each bound of the cost (see :func:`shrink`).
BALL_STEPS = 8
#: A ball step that leaves more than this share of the gap to the cap is the last.
SHRINK = 0.75


def tighten(env: Envelope, solve: Solve, rounds: int, rows: int,
            deadline: float | None = None, enough: float = math.inf,
            cost: Cost | None = None, steps: int = BALL_STEPS) -> tuple[float, int, int]:
    """
    Tighten the ``w``, ``t`` and ``s`` bounds in place and bound the cost after each round.

    Parameters
    ----------
    env : Envelope
        The relaxation's ranges (changed in place).
    solve : callable
        Its sound bounds of linear objectives (``None``: of the cost).
    rounds : int
        Rounds of programs (0: the cost's bound, and its balls, only).
    rows : int
        Half-spaces whose ``w`` and ``t`` bounds each round tightens (the widest relative
        ``w`` ranges); then every ``s`` range (:func:`narrow`).
    deadline : float, optional
        ``time.perf_counter()`` value after which no new program is solved (the bounds
        found so far are kept).
    enough : float
        A bound on the cost at which no further round is started (a proof's target).
    cost : callable, optional
        The cost's bound, ball and point (``() -> (value, centre, radius, t)``, as
        :meth:`~ccoc_ros.solvers.proofs.relaxation.Relaxation.solve_ball`); without it, the
        cost's bound of ``solve``, no ball and no point.
    steps : int
        Ball steps at most after each bound of the cost (:func:`shrink`; 0: none).

    Returns
    -------
    tuple
        The best bound on the cost, the programs solved, the rounds run.

    """
    if cost is None:
        def cost() -> tuple[float, np.ndarray | None, float, np.ndarray | None]:
            return solve(None)[0], None, math.inf, None
    env.cut_short = False
    found = cost()
    best, solves, done = found[0], 1, 0
    k = env.random.size
    keep, env.deadline = env.deadline, deadline
    try:
        best, more = shrink(env, cost, best, found, steps, enough)
        solves += more
        for _ in range(rounds):
            if best >= enough:
                break
            if deadline is not None and time.perf_counter() > deadline:
                env.cut_short = True
                break
            width = env.w_high - env.w_low
            chosen = np.argsort(-width / np.maximum(np.abs(env.w_high), 1e-300))[:rows]
            solves += 3 * len(chosen) + 2 * k
            if not (narrow(env, solve, chosen, s=False, t=True)
                    and narrow(env, solve, range(k), w=False)):       # and every s range
                break                   # a range came out empty: no plan (see empty)
            env.deadline = None        # the ranges narrowed by now count, past it too
            found = cost()
            env.deadline = deadline
            best = max(best, found[0])
            solves += 1
            done += 1
            best, more = shrink(env, cost, best, found, steps, enough)
            solves += more
    finally:
        env.deadline = keep
    return best, solves, done


def shrink(env: Envelope, cost: Cost, best: float, found: tuple[Any, ...], steps: int,
           enough: float = math.inf) -> tuple[float, int]:
    """
    Narrow the ranges to the cost's ball and bound the cost again, while the gap shrinks.

    Every plan within the cap is in the ball of the last cost program (its dual point's
    Lagrangian is strongly convex in ``U``: :func:`~ccoc_ros.solvers.dual_bound.dual_ball`),
    so each range narrows to what the ball allows (:func:`narrow_ball`), the relaxation
    tightens with them, its bound rises, and the next ball is smaller: one program a step,
    no range program. The risk's tangents of each step are also placed at and around the
    ``t`` of the last program's point (``focus``: any tangent of the envelope is below it,
    so this only tightens), and the cost's program takes each ``s_i >= sigma_i(U)`` cone as
    its tangent plane at the ball's centre (``tangent_at``: below the cone everywhere, within
    second order of it in the ball; :func:`~.program.tangent_rows`). Stops after ``steps``,
    at ``enough``, at the deadline, on a range come out empty, or once a step leaves more
    than ``SHRINK`` of the gap to the cap.

    Parameters
    ----------
    env : Envelope
        The relaxation's ranges (changed in place; ``env.deadline`` holds each program).
    cost : callable
        The cost's bound and ball (see :func:`tighten`).
    best : float
        The best bound so far.
    found : tuple
        The last cost program's ``(value, centre, radius, t)``.
    steps : int
        Steps at most.
    enough : float
        A bound at which no step starts.

    Returns
    -------
    tuple
        The best bound, and the programs solved.

    """
    solves = 0
    _, centre, radius, point = found
    for _ in range(steps):
        if best >= enough or centre is None or not math.isfinite(radius):
            break
        if env.deadline is not None and time.perf_counter() > env.deadline:
            env.cut_short = True
            break
        if not narrow_ball(env, centre, radius):
            break                       # no plan in the ball (a range came out empty)
        if point is not None:
            env.focus = point
        env.tangent_at = centre
        before = env.cap - best
        value, centre, radius, point = cost()
        solves += 1
        best = max(best, value)
        if not env.cap - best <= SHRINK * before:
            break
    return best, solves


def narrow_ball(env: Envelope, centre: np.ndarray, radius: float) -> bool:
    """
    Narrow every ``U``, ``w`` and ``s`` range, and the ``t`` ranges with them, to a ball.

    Every plan has ``||U - centre|| <= radius``, so each ``U_j`` is within ``radius`` of the
    centre's, ``w_i = h_i - e_i U`` within ``||e_i|| radius`` of its value at the centre,
    ``||F_i U||`` within ``||F_i|| radius`` (a norm of a linear map moves by at most the
    map's norm) and ``sigma_i(U) = ||(F_i U, c_i)||`` with it (it rises with ``||F_i U||``),
    ``t_i >= sigma_i / w_i >= sL_i / wU_i`` (``lam_i sigma_i <= w_i``), and each ``t_i``'s
    upper end follows by :func:`cap_t`. Every end is widened past the rounding of its
    evaluation.

    Parameters
    ----------
    env : Envelope
        The relaxation's ranges (narrowed in place).
    centre : ndarray, shape (n,)
        The ball's centre, ``U``.
    radius : float
        Its radius (finite).

    Returns
    -------
    bool
        False when a range came out empty: no plan in the ball.

    """
    rows, base = env.e_u[env.random], env.base[env.random]
    n = centre.size
    u_slack = 4.0 * EPS * (np.abs(centre) + radius)
    env.u_low = np.maximum(env.u_low, down(centre - radius - u_slack))
    env.u_high = np.minimum(env.u_high, up(centre + radius + u_slack))
    gamma = (n + 4) * EPS / (1.0 - (n + 4) * EPS)
    w_mid = base - rows @ centre
    w_reach = env.e_norm * radius
    # |fl(w_mid) - w_mid| <= gamma (|h| + |e| |U|), then the sums below
    w_slack = (gamma * (np.abs(base) + np.abs(rows) @ np.abs(centre))
               + 4.0 * EPS * (np.abs(w_mid) + w_reach))
    env.w_low = np.maximum(env.w_low, down(w_mid - w_reach - w_slack))
    env.w_high = np.minimum(env.w_high, up(w_mid + w_reach + w_slack))
    # sigma_i = ||(F_i U, c_i)|| rises with ||F_i U||, which is within ||F_i|| radius of
    # its value at the centre (a half-space without factor rows: 0 either way)
    c = np.abs(env.c[env.random])
    moved = env.f_stack @ centre
    mid = np.sqrt(env.by_factor(moved * moved))
    # |fl(F U) - F U| <= gamma |F| |U| by entry, then the root of the sum of squares
    # (relative, a few ulps an entry)
    size = np.abs(env.f_stack) @ np.abs(centre)
    reach = env.f_norm * radius
    slack = (2.0 * gamma * np.sqrt(env.by_factor(size * size))
             + 4.0 * (env.f_size + 4) * EPS * mid + 4.0 * EPS * (mid + reach))
    norm_low = np.maximum(mid - reach - slack, 0.0)
    norm_high = mid + reach + slack
    s_low = np.sqrt(norm_low * norm_low + c * c) * (1.0 - 8.0 * EPS)
    s_high = np.sqrt(norm_high * norm_high + c * c) * (1.0 + 8.0 * EPS)
    env.s_low = np.maximum(env.s_low, down(s_low))
    env.s_high = np.minimum(env.s_high, up(s_high))
    if env.empty():
        return False
    # t_i >= s_i / w_i at every plan, with s_i >= sL_i and 0 < w_i <= wU_i
    with np.errstate(divide='ignore', invalid='ignore'):
        floor = np.where(env.w_high > 0.0, env.s_low / env.w_high, 0.0)
    floor = np.where(np.isfinite(floor), down(floor * (1.0 - 4.0 * EPS)), 0.0)
    env.t_low = np.maximum(env.t_low, np.maximum(floor, 0.0))
    return cap_t(env) and bool(np.all(env.t_low <= env.t_high))


def narrow(env: Envelope, solve: Solve, rows: Any, into: Envelope | None = None, *,
           s: bool = True, w: bool = True, t: bool = False) -> bool:
    """
    Tighten the ranges of ``rows`` by their least and greatest values over this program.

    Each is a program over this relaxation (``min s_i``, ``max s_i``, ``min w_i``, ``max
    w_i``, ``max t_i``): each plan's ``(U, t, s = sigma, r)`` is a point of it, so its
    ``sigma_i``, ``w_i`` and ``t_i`` stay within them. The fraction's envelope
    (:func:`~ccoc_ros.solvers.proofs.program.build`) tightens with the ``s`` range, and the
    next ranges with it.

    Parameters
    ----------
    env : Envelope
        The relaxation's ranges.
    solve : callable
        Its sound bounds of linear objectives.
    rows : sequence of int
        Random half-spaces (indices into ``random``).
    into : Envelope, optional
        The relaxation whose bounds take the result (default: ``env``), e.g. one without
        the budget bounded by this one with it.
    s, w, t : bool
        Which ranges: ``s`` and ``w`` both ends, ``t`` its upper end.

    Returns
    -------
    bool
        False when a range came out empty: no plan within these bounds.

    """
    target = env if into is None else into
    rows = [int(q) for q in rows]
    n, k = env.n, env.random.size
    objectives = []
    for q in rows:
        for on, column in ((s, n + k + q), (w, n + 3 * k + q)):
            if on:
                grad = np.zeros(env.nv)
                grad[column] = 1.0
                objectives += [grad, -grad]                # min s_i, -max s_i; w_i too
        if t:
            grad = np.zeros(env.nv)
            grad[n + q] = -1.0
            objectives.append(grad)                        # -max t_i
    found = iter(solve(objectives) if objectives else [])
    for q in rows:
        if s:
            low, high = next(found), next(found)
            if math.isfinite(low):
                target.s_low[q] = max(target.s_low[q], float(down(low)))
            if math.isfinite(high):
                target.s_high[q] = min(target.s_high[q], float(up(-high)))
        if w:
            low, high = next(found), next(found)
            if not math.isnan(low):         # -inf: no bound, no change; inf: empty
                target.w_low[q] = max(target.w_low[q], float(down(low)))
            if not math.isnan(high):
                target.w_high[q] = min(target.w_high[q], float(up(-high)))
        if t:
            high = next(found)
            if math.isfinite(high):
                target.t_high[q] = min(target.t_high[q], float(up(-high)))
    return not target.empty()


def cap_t(env: Envelope) -> bool:
    """
    Lower each ``t_i``'s upper bound to what the budget leaves it: ``f(t_i) <= alpha - rest``.

    Every plan within the budget has ``sum_j f(t_j) <= alpha`` and ``f(t_j) >= f(t_low_j)``
    (``f`` rises), so ``f(t_i) <= alpha - sum_{j != i} f(t_low_j)``: closed form, no
    program. The others' risks are taken low and the cap widened, so no plan is cut off.

    Parameters
    ----------
    env : Envelope
        The relaxation's ranges (its ``t_high`` lowered in place).

    Returns
    -------
    bool
        False when the box's lower ends alone spend more than alpha: no plan in it.
        (A relaxation without the budget is left as it is.)

    """
    if not env.budget:
        return True
    tl = env.t_low
    floor = risk(env.scale, tl) * (1.0 - 8.0 * EPS)
    total = float(np.sum(floor))
    if total * (1.0 - 8.0 * EPS * floor.size) > env.alpha:
        return False
    # the rounding of the sums, as an absolute slack (rest may be a small difference);
    # a rest at or below 0 (the others alone above alpha, past that slack) caps t at 0
    rest = (env.alpha - (total - floor)) + 16.0 * EPS * (env.alpha + total)
    rest = np.maximum(rest, 0.0)
    with np.errstate(divide='ignore', invalid='ignore'):
        cap = np.where(rest < env.scale, np.sqrt(rest / (env.scale - rest)), math.inf)
    env.t_high = np.minimum(env.t_high, up(cap * (1.0 + 1e-9)))
    return bool(np.all(env.t_high >= tl))
