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
(:mod:`.tightening`, optimisation-based bound tightening: each round narrows the envelopes the
next round solves with) and returns the best bound of the rounds; :func:`with_lower_bound`
puts it on a solution.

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
import math
import time
from typing import Any

from ccoc_ros.bounds.base import RationalTailBound, TailBound
from ccoc_ros.model.problem import Cost, InputSetKind
from ccoc_ros.solvers import conic
from ccoc_ros.solvers.dual_bound import bound_of, sane
from ccoc_ros.solvers.parts import CompiledScenario
from ccoc_ros.solvers.proofs.program import build, Envelope
from ccoc_ros.solvers.proofs.tightening import cap_t, narrow, tighten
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
                enough: float = math.inf) -> tuple[float, int, int]:
        """Tighten the ranges for ``rounds`` rounds (:func:`.tightening.tighten`)."""
        return tighten(self, self.solve, rounds, rows, deadline, enough)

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
        # A program may not run past the box either: the tightening's ones stop at the
        # deadline, the cost's after cost_time_limit (a large horizon's one solve can take
        # minutes). Clarabel's iterate at its time limit still gives a sound bound.
        if not linear_only:
            limit = self.cost_time_limit
        elif self.deadline is not None:
            limit = max(self.deadline - time.perf_counter(), 1e-3)
        else:
            limit = None
        solver = clarabel.DefaultSolver(p, q, a, b, cones, self._settings(limit))
        out = []
        for objective in ([q] if objectives is None else objectives):
            if self.deadline is not None and time.perf_counter() > self.deadline:
                self.cut_short = True
                out.append(-math.inf)               # past the deadline: no bound, no change
                continue
            if linear_only:
                solver.update(q=objective)
            found = solver.solve()
            if found.status == clarabel.SolverStatus.MaxTime:
                self.cut_short = True
            out.append(sane(*bound_of(found, p, objective, a, b, linear, soc, low, high))[0])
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
        return sane(*bound_of(clarabel.DefaultSolver(p, q, a, b, cones,
                                                     self._settings()).solve(),
                              p, q, a, b, linear, soc, low, high))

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
                alpha: float, cost: float, *, rounds: int = 1, rows: int = 16,
                time_limit: float | None = None) -> LowerBound:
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
        Bound-tightening rounds (0: the relaxation with the a-priori bounds only).
    rows : int
        Half-spaces whose bounds each round tightens: those of the widest ``w`` range
        ``wU - wL`` relative to ``wU`` (see Notes).
    time_limit : float, optional
        Time box, s: no tightening program starts after it or runs past it, and each
        program of the cost (the first, and a round's last) may take as long (Clarabel's
        time limit; a bound stopped by it is looser, still sound, and says ``stopped``).
        At most about twice the box, plus the programs' set-up.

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
    0.18% / 0.49% (gamma / beta), about 0.9 s; two rounds 0.018% / 0.064% in ~2.1 s.

    """
    start = time.perf_counter()
    relax = Relaxation(problem, x0, bound, alpha, cost)
    relax.cost_time_limit = time_limit
    deadline = None if time_limit is None else start + time_limit
    best, solves, done = relax.tighten(rounds, rows, deadline)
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
    found = lower_bound(problem, x0, bound, alpha, sol.cost, time_limit=time_limit)
    extra = {**sol.extra, 'lower_bound_time_s': found.time_s,
             'lower_bound_solves': found.solves, 'lower_bound_stopped': found.stopped}
    return replace(sol, lower_bound=found.value, gap=found.gap, extra=extra)
