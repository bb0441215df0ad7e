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
Global optimality by branch-and-bound over the convex relaxation of :mod:`.relaxation`.

A node is a box of the ``t_i = 1 / lam_i`` ranges; its bound is the relaxation's sound lower
bound there (``inf`` when the relaxation is proven infeasible). Best-bound search: the node
of least bound is split on the half-space whose relaxed point is furthest from meeting its
product ``s_i <= t_i w_i`` (measured as the risk it is short of), at a point between its
relaxed ``t_i`` and the ``t_i`` it would need. The incumbent is a certified plan of the
package (the default solve, then polished from relaxed points as the search goes), so the
plan returned is certified by the same certificate as every other, and the bound is the least
bound of the open and pruned nodes: each is sound, and the nodes cover every ``t``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import enum
import heapq
import math
import time
from typing import Any

from ccoc_ros.bounds.base import RationalTailBound
from ccoc_ros.errors import ConfigError
from ccoc_ros.model.problem import Cost, InputSetKind
from ccoc_ros.solvers.proofs.relaxation import has_lower_bound, relative_gap, Relaxation
from ccoc_ros.solvers.proofs.tightening import BALL_STEPS
from ccoc_ros.solvers.result import Solution, Status
import numpy as np


class ProofStatus(enum.Enum):
    """How a proof ended."""

    OPTIMAL = 'optimal'
    """A certified plan and a lower bound within the gap asked."""

    INFEASIBLE = 'infeasible'
    """Proven: no plan has a total risk bound at most alpha."""

    TIME_LIMIT = 'time_limit'
    """The time ran out: the best plan and bound so far."""


@dataclass(frozen=True)
class Proof:
    """
    Outcome of :func:`prove`.

    Attributes
    ----------
    status : ProofStatus
    solution : Solution
        The best certified plan (the default solve's, or a cheaper one the search found).
    lower_bound : float
        No certified plan costs less (sound; ``-inf`` without one).
    gap : float
        ``(cost - lower_bound) / cost``.
    nodes : int
        Nodes solved.
    time_s : float
        Wall time, s.
    least_risk : float
        Where no plan was found: the least bound on the total risk over the boxes of the
        search (``inf`` when every box was proven empty, or from the lam_min program's
        proof). The boxes are narrowed within the budget, so together they hold every plan of
        total risk bound at most alpha: above alpha, there is none (``INFEASIBLE``). It bounds
        the risk of the plans in the boxes only, not the least risk of every plan. ``nan``
        where a plan was found.

    """

    status: ProofStatus
    solution: Solution
    lower_bound: float
    gap: float
    nodes: int
    time_s: float
    least_risk: float = math.nan

    @property
    def reason(self) -> str:
        """Say what the proof rests on (empty for a time limit)."""
        if self.status is ProofStatus.INFEASIBLE:
            if math.isinf(self.least_risk):
                return ('no plan has a total risk bound <= alpha: every program such plans '
                        'satisfy has no solution')
            return (f'no plan has a total risk bound <= alpha: every box that could hold one '
                    f'bounds its risk above alpha (least {self.least_risk:.6g})')
        if self.status is ProofStatus.OPTIMAL:
            return f'no certified plan costs less than {self.lower_bound:.7e}'
        return ''

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the ``ccoc prove --json`` object)."""
        return {'status': self.status.value,
                'cost': self.solution.cost if self.solution.ok else None,
                'lower_bound': self.lower_bound if math.isfinite(self.lower_bound) else None,
                'gap': self.gap if math.isfinite(self.gap) else None,
                'nodes': self.nodes, 'time_s': self.time_s,
                'least_risk': self.least_risk if math.isfinite(self.least_risk) else None,
                'proof': self.reason,
                'inputs': None if self.solution.inputs is None
                else self.solution.inputs.tolist()}


#: Clarabel's tolerances at the nodes (the bound stays sound at any).
TOLERANCE = 1e-7
#: The risk's tangents at a node: evenly spaced, geometric (and three at the parent's t).
NODE_CUTS = (5, np.geomspace(1e-2, 1.0, 3))


def _no_plan(problem: Any, method: str, bound: RationalTailBound, x0: np.ndarray,
             alpha: float, failure: Solution, deadline: float, rounds: int,
             rows: int) -> Solution | Proof:
    """
    Find a certified plan or prove there is none: branch-and-bound on the least total risk.

    The relaxation without a cost cap, its ``w`` and ``t`` bounds tightened with the budget
    ``sum r_i <= alpha`` (bounds every plan within the budget keeps), then the budget dropped
    and ``sum r_i`` minimised over boxes of ``t``: a box whose sound bound is above alpha holds
    no plan within the budget (the least of these box bounds bounds the plans in the boxes
    only). Relaxed points are polished by the default solve (their plan as its start); the
    first certified plan is returned, for the optimality search.
    """
    tight = Relaxation(problem, x0, bound, alpha, math.inf)
    tight.tighten(rounds, rows, deadline)
    if tight.empty():                            # a tightening program proved infeasible
        return Proof(ProofStatus.INFEASIBLE, failure, math.inf, math.inf, 0, 0.0, math.inf)
    relax = Relaxation(problem, x0, bound, alpha, math.inf, budget=False)
    n, k = relax.n, relax.random.size
    nv = relax.nv
    risk = np.zeros(nv)
    risk[n + 2 * k:n + 3 * k] = 1.0
    shape = (problem.scenario.horizon, problem.scenario.m)
    for rx in (relax, tight):
        rx.tolerance = TOLERANCE
        rx.cuts_even, rx.cuts_geometric = NODE_CUTS

    def evaluate(t_low: np.ndarray, t_high: np.ndarray, ranges: np.ndarray, row: int,
                 floor: float, focus: np.ndarray | None) -> tuple[Any, ...]:
        """Bound the least risk in a box: the split row's w range tightened (budget) first."""
        tight.t_low, tight.t_high = t_low, t_high
        if not tight.cap_t():
            return math.inf, None, t_high, ranges
        for rx in (relax, tight):
            rx.t_low, rx.t_high, rx.focus = t_low, tight.t_high, focus
            rx.ranges = ranges
        if row >= 0 and not tight.narrow([row], into=relax, s=False):
            return math.inf, None, relax.t_high, relax.ranges
        value, x = relax.solve_point(risk)
        return _at_least(value, floor), x, relax.t_high, relax.ranges

    value, x, t_high, ranges = evaluate(tight.t_low.copy(), tight.t_high.copy(), tight.ranges,
                                        -1, -math.inf, None)
    heap: list[tuple[float, int, np.ndarray, np.ndarray, np.ndarray, Any]] = []
    nodes, order, pruned = 1, 0, math.inf
    # A box is dropped only on its sound bound above alpha (inf: proven empty). A box whose
    # program failed or whose infeasibility did not verify keeps its parent's bound and is
    # split without a point: it is never taken as empty.
    if value > alpha:
        pruned = value
    else:
        heap.append((value, 0, relax.t_low.copy(), t_high, ranges, x))
    while heap and time.perf_counter() <= deadline:
        value, _, t_low, t_high, ranges, x = heapq.heappop(heap)
        if x is not None and nodes % 4 == 1:
            found = problem.solve(method=method, x0=x0, alpha=alpha,
                                  start=x[:n].reshape(shape))
            if found.ok:
                return found
        q, boxes = _children(relax, x, t_low, t_high)
        for lo, hi in boxes:
            child, cx, c_t, c_ranges = evaluate(lo, hi, ranges, q, value,
                                                None if x is None else x[n:n + k])
            nodes += 1
            if child > alpha:
                pruned = min(pruned, child)
                continue
            order += 1
            heapq.heappush(heap, (child, order, lo, c_t, c_ranges, cx))
    least = min(heap[0][0] if heap else math.inf, pruned)
    proven = not heap and least > alpha
    status = ProofStatus.INFEASIBLE if proven else ProofStatus.TIME_LIMIT
    return Proof(status, failure, math.inf if proven else -math.inf, math.inf, nodes, 0.0,
                 least)


def _at_least(value: float, floor: float) -> float:
    """Return a box's bound: its own, or its parent's where higher or where its own is NaN."""
    return floor if math.isnan(value) else max(value, floor)


def _children(relax: Relaxation, x: np.ndarray | None, t_low: np.ndarray,
              t_high: np.ndarray) -> tuple[int, tuple[tuple[np.ndarray, np.ndarray], ...]]:
    """
    Split a box where :func:`_split` says: the row and the two boxes' ``(t_low, t_high)``.

    A box without a relaxed point (its program failed) is halved on its widest range.
    """
    q, point = _split(relax, x, t_low, t_high)
    left_high, right_low = t_high.copy(), t_low.copy()
    left_high[q] = point
    right_low[q] = point
    return q, ((t_low, left_high), (right_low, t_high))


def _split(relax: Relaxation, x: np.ndarray | None, t_low: np.ndarray,
           t_high: np.ndarray) -> tuple[int, float]:
    """
    Choose the row and point to split a box at, from its relaxed point ``x``.

    The row whose relaxed risk falls shortest of what its relaxed ``s`` and ``w`` need
    (``f(s / w) - r``); the point halfway between its relaxed ``t`` and the ``t`` it needs,
    kept a tenth of the range from either end. With no row short, the widest range's middle.
    """
    width = t_high - t_low
    if x is None:
        q = int(np.argmax(width))
        return q, float(t_low[q] + 0.5 * width[q])
    n, k = relax.n, relax.random.size
    u, t, s, r = x[:n], x[n:n + k], x[n + k:n + 2 * k], x[n + 2 * k:n + 3 * k]
    w = relax.base[relax.random] - relax.e_u[relax.random] @ u
    need = np.where(w > 0.0, s / np.maximum(w, 1e-300), relax.t_max)
    need = np.clip(need, t_low, t_high)
    short = relax.risk(need) - r
    short[width <= 1e-9 * relax.t_max] = -math.inf
    q = int(np.argmax(short))
    if not short[q] > 0.0:
        q = int(np.argmax(width))
        return q, float(t_low[q] + 0.5 * width[q])
    point = 0.5 * (t[q] + need[q])
    return q, float(min(max(point, t_low[q] + 0.1 * width[q]), t_high[q] - 0.1 * width[q]))


def prove(problem: Any, *, method: str = 'vp', x0: np.ndarray | None = None,
          alpha: float | None = None, gap: float = 1e-3, time_limit: float = 60.0,
          rounds: int = 3, rows: int = 16, steps: int = BALL_STEPS) -> Proof:
    """
    Prove a certified plan globally optimal to within ``gap``, or say how far it got.

    Parameters
    ----------
    problem : CompiledProblem
        The compiled scenario (box inputs, quadratic cost).
    method : str
        ``vp`` or ``cantelli``.
    x0 : ndarray, shape (n,), optional
        Initial state (default: the scenario's).
    alpha : float, optional
        Joint violation level (default: the scenario's).
    gap : float
        Relative gap at which the search stops, in (0, 1).
    time_limit : float
        Wall time, s.
    rounds, rows, steps : int
        Bound tightening at the root (see :func:`.relaxation.lower_bound`): rounds of
        range programs, their rows, and ball steps at most after each bound of the cost.

    Returns
    -------
    Proof

    Raises
    ------
    ConfigError
        On a bad argument or a problem the relaxation does not cover.

    """
    start = time.perf_counter()
    if not 0.0 < gap < 1.0:
        raise ConfigError('gap', f'expected a number in (0, 1), got {gap!r}')
    if not time_limit > 0.0:
        raise ConfigError('time_limit', f'expected a positive number of seconds, got '
                          f'{time_limit!r}')
    sc = problem.scenario
    x0 = sc.x0 if x0 is None else problem.initial_state(x0)
    alpha = sc.alpha if alpha is None else float(alpha)
    from ccoc_ros.bounds import parse_bound
    bound = parse_bound(method, 'method', tail_only=True)
    if not isinstance(bound, RationalTailBound):
        raise ConfigError('method', f'prove takes vp or cantelli, got {method!r}')
    if sc.inputs.kind is not InputSetKind.BOX or sc.cost is not Cost.QUADRATIC:
        raise ConfigError('scenario', 'prove needs box inputs and the quadratic cost')
    deadline = start + time_limit
    best = problem.solve(method=method, x0=x0, alpha=alpha)
    if best.status is Status.INFEASIBLE:          # the lam_min program's proof
        return Proof(ProofStatus.INFEASIBLE, best, math.inf, math.inf, 0,
                     time.perf_counter() - start, least_risk=math.inf)
    if not has_lower_bound(problem, bound, best):
        found = _no_plan(problem, method, bound, x0, alpha, best, deadline, rounds, rows)
        if not isinstance(found, Solution):
            return replace(found, time_s=time.perf_counter() - start)
        best = found
    relax = Relaxation(problem, x0, bound, alpha, best.cost)
    if best.inputs is not None:          # the first cost program's tangent planes (any U)
        relax.tangent_at = np.asarray(best.inputs, float).ravel()
    # no round past the one whose bound already proves the gap asked (the search confirms it)
    root, _, _ = relax.tighten(rounds, rows, deadline, enough=best.cost * (1.0 - gap),
                               steps=steps)
    # The nodes solve the cones themselves: a node's point may lie anywhere the root's ranges
    # allow, far from the root's tangent point (beta_wide_9 ran out of its 120 s after 4063
    # nodes with the root's planes; without them it is proven at its root).
    relax.tangent_at = None
    n, k = relax.n, relax.random.size
    shape = best.inputs.shape if best.inputs is not None else None
    relax.tolerance = TOLERANCE

    def evaluate(t_low: np.ndarray, t_high: np.ndarray, ranges: np.ndarray, tight: int,
                 floor: float, focus: np.ndarray | None) -> tuple[Any, ...]:
        """Solve a box (the split row's w range tightened first): its bound, point, bounds."""
        relax.t_low, relax.t_high = t_low, t_high
        relax.focus = focus
        relax.ranges = ranges
        if not relax.cap_t() or (tight >= 0 and not relax.narrow([tight], s=False)):
            return math.inf, None, relax.t_high, relax.ranges
        value, x = relax.solve_point()
        return _at_least(value, floor), x, relax.t_high, relax.ranges

    # (bound, order, t_low, t_high, w and s ranges, point): best bound first
    heap: list[tuple[float, int, np.ndarray, np.ndarray, np.ndarray, Any]] = []
    value, x, t_high, ranges = evaluate(relax.t_low.copy(), relax.t_high.copy(), relax.ranges,
                                        -1, root, None)
    relax.cuts_even, relax.cuts_geometric = NODE_CUTS
    nodes, order, pruned = 1, 0, math.inf
    heap.append((value, 0, relax.t_low.copy(), t_high, ranges, x))
    while heap:
        upper = best.cost
        if relative_gap(upper, min(heap[0][0], pruned)) <= gap or time.perf_counter() > deadline:
            break
        value, _, t_low, t_high, ranges, x = heapq.heappop(heap)
        if value >= upper * (1.0 - gap):
            pruned = min(pruned, value)
            continue
        if x is not None and nodes % 8 == 1 and shape is not None:   # polish a relaxed point
            found = problem.solve(method=method, x0=x0, alpha=alpha,
                                  start=x[:n].reshape(shape))
            if found.ok and found.cost < best.cost:
                best = found
        q, boxes = _children(relax, x, t_low, t_high)
        for lo, hi in boxes:
            child, cx, c_t, c_ranges = evaluate(lo, hi, ranges, q, value,
                                                None if x is None else x[n:n + k])
            nodes += 1
            if child >= best.cost * (1.0 - gap):      # a sound bound (a failed box: its
                pruned = min(pruned, child)           # parent's) at the incumbent's cost
                continue
            order += 1
            heapq.heappush(heap, (child, order, lo, c_t, c_ranges, cx))
    floor = min(heap[0][0] if heap else math.inf, pruned)
    floor = min(floor, best.cost)
    status = (ProofStatus.OPTIMAL if relative_gap(best.cost, floor) <= gap
              else ProofStatus.TIME_LIMIT)
    return Proof(status, best, floor, relative_gap(best.cost, floor), nodes,
                 time.perf_counter() - start)
