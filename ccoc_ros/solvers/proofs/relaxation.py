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

:class:`Relaxation` is the program of :mod:`.program` over the ranges of its
:class:`~ccoc_ros.solvers.proofs.program.Envelope` (the formulation is there), solved by
Clarabel and bounded by :mod:`.dual_bound`; :func:`lower_bound` tightens its ranges
(:mod:`.tightening`: ball steps, each narrowing every range to the ball every plan within the
cap lies in, and optionally rounds of range programs) and returns the best bound found;
:func:`with_lower_bound` puts it on a solution.

Soundness in floating point: a value from the solver is never used as the bound. The bound is
the Lagrangian dual function at the solver's dual point projected into the dual cone (so it is
a valid dual point, whatever the solver's accuracy), minimised in closed form over the
variables' bounds (the cost is separable), less an a-priori bound of every rounding error made
in evaluating it (``gamma_k`` of the dot products). Tangent cuts are shifted down by a margin
above their coefficients' rounding, the envelopes' and the pairs' coefficients lowered by a
relative ``1e-9`` (far above theirs), and every bound that enters the relaxation (``lam_lo``,
the ``w``, ``t``, ``s`` and ``U`` bounds) is itself such a sound bound (a dual bound, or a
ball's from the same dual point), widened by a relative ``1e-12``. What remains assumed: the
moment maps and the right-hand sides as computed are the problem (as they are for the
certificate itself).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
import time
from typing import Any

from ccoc_ros.bounds.base import RationalTailBound, TailBound
from ccoc_ros.model.problem import Cost, InputSetKind
from ccoc_ros.solvers import conic
from ccoc_ros.solvers.dual_bound import ball_of, bound_of, sane
from ccoc_ros.solvers.parts import CompiledScenario
from ccoc_ros.solvers.proofs.program import build, Envelope
from ccoc_ros.solvers.proofs.tightening import BALL_STEPS, cap_t, narrow, tighten
from ccoc_ros.solvers.result import Allocation, Solution
import numpy as np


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
        The time limit ended the tightening before its steps were done (the bound is then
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


#: The relative gap at which :func:`lower_bound` starts no further program.
GAP = 2e-3
#: The risk's tangents of :func:`lower_bound`'s programs: evenly spaced, geometric (and
#: three at and around the last program's ``t``, once there is one).
BALL_CUTS = (4, np.geomspace(1e-2, 1.0, 3))


class Relaxation(Envelope):
    """
    The convex relaxation of one joint problem (initial state, bound, alpha, cost cap).

    Built as its :class:`~ccoc_ros.solvers.proofs.program.Envelope` (the data and the ranges;
    the same parameters); this adds the solves, and the tightening of :mod:`.tightening`.

    """

    def _program(self, objective: np.ndarray | None) -> tuple[Any, ...]:
        """Build the conic program over the current ranges (:func:`.program.build`)."""
        return build(self, objective)

    def cuts(self, t_low: float, t_high: float) -> list[tuple[float, float]]:
        """Return the tangents of ``f`` below it on ``[t_low, t_high]`` as (slope, intercept)."""
        slope, intercept = self.cut_table(np.array([t_low]), np.array([t_high]))
        return list(zip(slope[0].tolist(), intercept[0].tolist()))

    def tighten(self, rounds: int, rows: int, deadline: float | None = None,
                enough: float = math.inf, steps: int = BALL_STEPS) -> tuple[float, int, int]:
        """Tighten the ranges: balls, ``rounds`` rounds (:func:`.tightening.tighten`)."""
        return tighten(self, self.solve, rounds, rows, deadline, enough, self.solve_ball,
                       steps)

    def narrow(self, rows: Any, into: Envelope | None = None, *, s: bool = True,
               w: bool = True, t: bool = False) -> bool:
        """Narrow the ranges of ``rows`` over this program (:func:`.tightening.narrow`)."""
        return narrow(self, self.solve, rows, into, s=s, w=w, t=t)

    def cap_t(self) -> bool:
        """Cap each ``t_i`` by the budget the others leave (:func:`.tightening.cap_t`)."""
        return cap_t(self)

    def solve(self, objectives: list[np.ndarray] | None = None) -> list[float]:
        """
        Return sound lower bounds on the relaxation's minima (``-inf`` where there is none).

        Parameters
        ----------
        objectives : list of ndarray, shape (n + 4k,), optional
            Linear objectives over ``(U, t, s, r, w)``, one program each (the same constraints:
            one factorisation pattern, the objective updated); default: the cost ``U^T U``.

        Returns
        -------
        list of float

        """
        if objectives is None:
            return [self.solve_ball()[0]]
        if self._past():
            return [-math.inf] * len(objectives)
        p, q, a, b, cones, (low, high), (linear, soc) = self._program(objectives[0])
        solver = self._solver(p, q, a, b, cones, linear_only=True)
        out = []
        for objective in objectives:
            if self._past():
                out.append(-math.inf)               # past the deadline: no bound, no change
                continue
            solver.update(q=objective)
            found = self._solved(solver)
            out.append(sane(*bound_of(found, p, objective, a, b, linear, soc, low, high))[0])
        return out

    def solve_ball(self) -> tuple[float, np.ndarray | None, float, np.ndarray | None]:
        """
        Bound the cost, and find the ball every plan within the cap is in.

        Returns
        -------
        tuple
            The sound bound of :meth:`solve` (``-inf``: none); the ball of
            :func:`~ccoc_ros.solvers.dual_bound.dual_ball` at the same dual point: its centre
            ``U*`` (ndarray, shape (n,); None without one) and radius (``inf``: no ball), every
            certified plan of cost at most the cap having ``||U - U*|| <= radius``; and the
            ``t`` of the solver's point (ndarray, shape (k,); None without one), where the
            next programs' tangents go (``focus``).

        """
        if self._past():
            return -math.inf, None, math.inf, None
        p, q, a, b, cones, (low, high), (linear, soc) = self._program(None)
        found = self._solved(self._solver(p, q, a, b, cones, linear_only=False))
        scale = self.cost_scale                      # a power of two: exact both ways
        value, centre, radius = ball_of(found, p, q, a, b, linear, soc, low, high,
                                        self.cap / scale)
        x = np.asarray(found.x, float)
        k = self.random.size
        point = (x[self.n:self.n + k] if x.size == q.size and np.all(np.isfinite(x))
                 else None)
        # ball_of gives no centre (radius inf) wherever its bound is not finite
        return sane(value, None)[0] * scale, centre, radius, point

    def _past(self) -> bool:
        """Tell whether the deadline has passed (and say so: the bound was cut short)."""
        if self.deadline is not None and time.perf_counter() > self.deadline:
            self.cut_short = True
            return True
        return False

    def _solver(self, p: Any, q: np.ndarray, a: Any, b: np.ndarray, cones: list[Any], *,
                linear_only: bool) -> Any:
        """
        Set up Clarabel on one program, held to the box.

        A program may not run past the box: the tightening's ones stop at the deadline, the
        cost's after ``cost_time_limit`` (a large horizon's one solve can take minutes).
        Clarabel's iterate at its time limit still gives a sound bound.
        """
        import clarabel
        if not linear_only:
            limit = self.cost_time_limit
        elif self.deadline is not None:
            limit = max(self.deadline - time.perf_counter(), 1e-3)
        else:
            limit = None
        return clarabel.DefaultSolver(p, q, a, b, cones, self._settings(limit))

    def _solved(self, solver: Any) -> Any:
        """Solve, and note a program its time limit stopped."""
        import clarabel
        found = solver.solve()
        if found.status == clarabel.SolverStatus.MaxTime:
            self.cut_short = True
        return found

    def solve_point(self, objective: np.ndarray | None = None) -> tuple[float, np.ndarray | None]:
        """
        Solve the relaxation for the cost (or ``objective``): a sound bound and the point.

        Returns
        -------
        tuple
            The bound (``inf`` when the relaxation is proven infeasible: no certified plan
            within these bounds; ``-inf`` without a bound), and ``x = (U, t, s, r, w)`` (None
            when the solver has none).

        """
        import clarabel
        p, q, a, b, cones, (low, high), (linear, soc) = self._program(objective)
        value, x = sane(*bound_of(clarabel.DefaultSolver(p, q, a, b, cones,
                                                         self._settings()).solve(),
                                  p, q, a, b, linear, soc, low, high))
        # the cost's program is scaled by a power of two (exact); a linear objective is not
        return (value * self.cost_scale if objective is None else value), x

    def _settings(self, time_limit: float | None = None) -> Any:
        """Clarabel's settings: quiet, no presolve (objective updates), ``tolerance``."""
        settings = conic.settings()
        settings.presolve_enable = False
        # No iterative refinement of the KKT solves: a third faster (9.5 -> 6.2 ms a paper
        # program, 93 -> 58 ms at N = 20), objectives within ~1e-8, and any dual point bounds
        # soundly (dual_bound); the U-step, whose points are plans, keeps it.
        settings.iterative_refinement_enable = False
        if time_limit is not None:
            settings.time_limit = float(time_limit)
        if self.tolerance is not None:
            for name in ('tol_gap_abs', 'tol_gap_rel', 'tol_feas'):
                setattr(settings, name, self.tolerance)
        return settings


def lower_bound(problem: CompiledScenario, x0: np.ndarray, bound: RationalTailBound,
                alpha: float, cost: float, *, rounds: int = 0, rows: int = 16,
                time_limit: float | None = None, gap: float = GAP,
                steps: int = BALL_STEPS, plan: np.ndarray | None = None) -> LowerBound:
    """
    Bound the joint problem's global optimum from below, given a certified plan's cost.

    Parameters
    ----------
    problem, x0, bound, alpha
        The compiled problem (box inputs), the initial state, the tail bound (VP or
        Cantelli) and the joint violation probability allowed, as :class:`Relaxation` takes
        them.
    cost : float
        Cost ``U^T U`` of a certified plan (the relaxation's cap).
    rounds : int
        Rounds of range programs after the ball steps (0: none, the default; see Notes).
    rows : int
        Half-spaces whose ``w`` and ``t`` ranges each round tightens: those of the widest
        ``w`` range ``wU - wL`` relative to ``wU``.
    time_limit : float, optional
        Time box, s: no tightening program starts after it or runs past it, and each
        program of the cost (the first, and a round's last) may take as long (Clarabel's
        time limit; a bound stopped by it is looser, still sound, and says ``stopped``).
        At most about twice the box, plus the programs' set-up.
    gap : float
        The relative gap at which no further program starts (the bound is as sound at any;
        0: run the steps and rounds to their end).
    steps : int
        Ball steps at most after each bound of the cost (:func:`.tightening.shrink`).
    plan : ndarray, shape (n,), optional
        The plan's inputs: the first cost program takes each ``s_i >= sigma_i(U)`` cone as
        its tangent plane there (valid everywhere; 10-18% faster, the same gaps), the
        steps at their balls' centres.

    Returns
    -------
    LowerBound

    Notes
    -----
    The relaxation with the a-priori ranges (which give every ``lam_i`` its least value)
    bounds the paper cases (VP) within 7.8% / 9.7% (gamma / beta). Each ball step then
    narrows every ``U``, ``w``, ``s`` and ``t`` range to the ball that the last program's
    dual point puts every plan within the cap in (closed form,
    :func:`.tightening.narrow_ball`), with the risk's tangents at that program's point, and
    solves the relaxation again: one program a step, the gap 4-8 times smaller each, 0.17% /
    0.58% after three programs and 0.021% / 0.12% after four (the default stops at 3 / 4,
    ~20-35 ms), where one round of range programs (``rounds=1`` without the balls: 114
    programs, ~1 s) gave 0.18% / 0.49%. A round solves ``min w_i``, ``max w_i`` and ``max
    t_i`` for the ``rows`` half-spaces of the widest ``w`` ranges, then ``min s_i`` and ``max
    s_i`` for every half-space, then the relaxation with the new ranges, then its balls.
    Every new range is a sound bound of a relaxation of the same problem, so none is lost,
    and the best value found is returned.

    """
    start = time.perf_counter()
    relax = Relaxation(problem, x0, bound, alpha, cost)
    relax.cost_time_limit = time_limit
    relax.cuts_even, relax.cuts_geometric = BALL_CUTS
    if plan is not None and np.all(np.isfinite(plan)):
        relax.tangent_at = np.asarray(plan, float).ravel()
    deadline = None if time_limit is None else start + time_limit
    best, solves, done = relax.tighten(rounds, rows, deadline, enough=cost * (1.0 - gap),
                                       steps=steps)
    if math.isfinite(best):
        best = max(best, 0.0)   # U^T U >= 0: a solve stopped early may bound below even that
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
        Time box, s (:func:`lower_bound`: the tightening stops at it, and a relaxation of
        the cost may take as long again). None: the rounds run to their end.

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
    plan = None if sol.inputs is None else np.asarray(sol.inputs, float).ravel()
    found = lower_bound(problem, x0, bound, alpha, sol.cost, time_limit=time_limit, plan=plan)
    extra = {**sol.extra, 'lower_bound_time_s': found.time_s,
             'lower_bound_solves': found.solves, 'lower_bound_stopped': found.stopped}
    return replace(sol, lower_bound=found.value, gap=found.gap, extra=extra)
