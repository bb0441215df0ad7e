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
Range tightening: the ``w``, ``t`` and ``s`` ranges a relaxation is built on, narrowed.

Optimisation-based bound tightening (:func:`narrow`: each range's least and greatest value over
the relaxation itself, every plan a point of it), the closed-form cap of each ``t_i`` by the
budget the others leave (:func:`cap_t`), and the rounds of both with the cost's bound after
each (:func:`tighten`). Each function takes the relaxation's ranges (an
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


def tighten(env: Envelope, solve: Solve, rounds: int, rows: int,
            deadline: float | None = None, enough: float = math.inf) -> tuple[float, int, int]:
    """
    Tighten the ``w``, ``t`` and ``s`` bounds in place and bound the cost after each round.

    Parameters
    ----------
    env : Envelope
        The relaxation's ranges (changed in place).
    solve : callable
        Its sound bounds of linear objectives (``None``: of the cost).
    rounds : int
        Rounds (0: the cost's bound with the bounds as they are).
    rows : int
        Half-spaces whose ``w`` and ``t`` bounds each round tightens (the widest relative
        ``w`` ranges); then every ``s`` range (:func:`narrow`).
    deadline : float, optional
        ``time.perf_counter()`` value after which no new program is solved (the bounds
        found so far are kept).
    enough : float
        A bound on the cost at which no further round is started (a proof's target).

    Returns
    -------
    tuple
        The best bound on the cost, the programs solved, the rounds run.

    """
    env.cut_short = False
    best = solve(None)[0]
    solves, done = 1, 0
    k = env.random.size
    keep, env.deadline = env.deadline, deadline
    try:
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
            best = max(best, solve(None)[0])
            env.deadline = deadline
            solves += 1
            done += 1
    finally:
        env.deadline = keep
    return best, solves, done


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
    k = env.random.size
    objectives = []
    for q in rows:
        if s:
            grad = np.zeros(env.n + 3 * k)
            grad[env.n + k + q] = 1.0
            objectives += [grad, -grad]                    # min s_i, -max s_i
        if w:
            grad = np.zeros(env.n + 3 * k)
            grad[:env.n] = env.e_u[env.random[q]]
            objectives += [-grad, grad]   # min w_i = h_i + min(-e_i U); max w_i = h_i - min
        if t:
            grad = np.zeros(env.n + 3 * k)
            grad[env.n + q] = -1.0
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
            i = env.random[q]
            low, high = next(found), next(found)
            if not math.isnan(low):         # -inf: no bound, no change; inf: empty
                target.w_low[q] = max(target.w_low[q], float(down(env.base[i] + low)))
            if not math.isnan(high):
                target.w_high[q] = min(target.w_high[q], float(up(env.base[i] - high)))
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
