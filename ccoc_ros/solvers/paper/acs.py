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
Alternate convex search (ACS) for the Boole + tail-bound reformulation (the paper's Algorithm 1).

The U-step (:mod:`ccoc_ros.solvers.ustep`) and the lambda-step of an allocation strategy
(:mod:`ccoc_ros.solvers.paper.strategies`) alternate until the strategy says the plan has
converged.
Every plan is checked by :func:`~ccoc_ros.solvers.certificate.certify` in floating point on the
final ``U``; only certified plans are returned.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import time

from ccoc_ros.bounds.base import TailBound
from ccoc_ros.model.problem import plan_cost
from ccoc_ros.solvers.certificate import certify, proof_reason
from ccoc_ros.solvers.paper.lambda_steps import lam_cap, RiskBudget
from ccoc_ros.solvers.paper.strategies import PaperStrategy, Plan, STRATEGIES
from ccoc_ros.solvers.parts import CompiledScenario
from ccoc_ros.solvers.result import Allocation, Certificate, Method, Solution, Status
from ccoc_ros.solvers.ustep import StepResult, StepStatus
import numpy as np

# A half-space is "near binding" for the next U-step when the plan supports at most this
# multiple of its new multiplier (plus one standard deviation).
_NEAR = 1.25


@dataclass(frozen=True, kw_only=True)
class AcsSettings:
    """
    Everything one ACS run is asked to do.

    Attributes
    ----------
    bound : TailBound
        Tail bound turning a std into a risk.
    allocation : Allocation
        Lambda-step strategy.
    x0 : ndarray, shape (n,)
        Initial state.
    alpha : float
        Joint violation probability allowed (checked against the bound's domain).
    max_iterations : int
        Most rounds.
    tolerance : float
        Change of plan below which the search has converged.
    cost_tolerance : float
        Relative cost decrease below which the improved search has converged.
    time_limit : float or None
        Wall-time budget, s: no new round starts after it.
    start : ndarray, shape (N, m), or None
        A start plan for the joint solve (e.g. the previous certified plan of a receding
        horizon, shifted by one step); the ACS ignores it.

    """

    bound: TailBound
    allocation: Allocation
    x0: np.ndarray
    alpha: float
    max_iterations: int
    tolerance: float
    cost_tolerance: float
    time_limit: float | None = None
    start: np.ndarray | None = None


def acs_settings(problem: CompiledScenario, bound: TailBound, allocation: Allocation, *,
                 x0: np.ndarray | None = None, alpha: float | None = None,
                 max_iterations: int | None = None, tolerance: float | None = None,
                 cost_tolerance: float | None = None,
                 time_limit: float | None = None,
                 start: np.ndarray | None = None) -> AcsSettings:
    """
    Fill the ACS settings of a solve, every option not given from the scenario.

    Parameters
    ----------
    problem : CompiledScenario
        The compiled problem (its scenario gives the defaults).
    bound : TailBound
        Tail bound (or surrogate) turning a std into a risk.
    allocation : Allocation
        Lambda-step strategy.
    x0 : ndarray, shape (n,), optional
        Initial state (default: the scenario's).
    alpha : float, optional
        Joint risk level (default: the scenario's).
    max_iterations, tolerance, cost_tolerance : optional
        Override the scenario's ``acs`` options.
    time_limit : float, optional
        Wall-time budget, s.
    start : ndarray, shape (N, m), optional
        Start plan of the joint solve (ignored unless its shape is (N, m) and finite).

    Returns
    -------
    AcsSettings

    """
    sc = problem.scenario
    opts = sc.acs
    return AcsSettings(
        bound=bound, allocation=allocation,
        x0=sc.x0 if x0 is None else problem.initial_state(x0),
        alpha=sc.alpha if alpha is None else float(alpha),
        max_iterations=opts.max_iterations if max_iterations is None else int(max_iterations),
        tolerance=opts.tolerance if tolerance is None else float(tolerance),
        cost_tolerance=opts.cost_tolerance if cost_tolerance is None
        else float(cost_tolerance),
        time_limit=time_limit, start=_start_plan(problem, start))


def _start_plan(problem: CompiledScenario, start: np.ndarray | None) -> np.ndarray | None:
    """Keep a start plan of shape (N, m) with finite entries, else None (a cold start)."""
    if start is None:
        return None
    sc = problem.scenario
    plan = np.asarray(start, dtype=float)
    if plan.shape != (sc.horizon, sc.m) or not np.all(np.isfinite(plan)):
        return None
    return plan


@dataclass
class _Search:
    """Mutable state of one ACS run."""

    lam: np.ndarray
    start: float
    history: list[float] = field(default_factory=list)
    best: Plan | None = None
    notes: list[str] = field(default_factory=list)
    rounds: int = 0
    status: Status = Status.ITERATION_LIMIT
    reason: str = ''


def run_acs(problem: CompiledScenario, settings: AcsSettings,
            strategy: PaperStrategy | None = None) -> Solution:
    """
    Run alternate convex search on a compiled problem.

    Parameters
    ----------
    problem : CompiledScenario
        Moment maps and U-step of the scenario.
    settings : AcsSettings
        Bound, allocation, initial state, alpha and stopping rules.
    strategy : PaperStrategy, optional
        The lambda-step strategy (default: that of ``settings.allocation``; the benchmark's
        port passes its own).

    Returns
    -------
    Solution
        A certified plan, or a failure status with its reason. When ``time_limit`` runs out
        the best certified plan so far is returned (status ``SOLVED`` with a note) by the
        strategies that keep every iterate certified; without one the status is
        ``ITERATION_LIMIT``.

    """
    start = time.perf_counter()
    s = settings
    s.bound.check_alpha(s.alpha)
    strategy = STRATEGIES[s.allocation] if strategy is None else strategy
    big_m = problem.moments.size
    budget = RiskBudget(s.bound, s.alpha, lam_cap(s.bound, s.alpha, big_m))
    # The authors' start: four times the budget spread evenly (not budget-feasible); the first
    # lambda-step makes it feasible. Every strategy starts the same way.
    share = min(4.0 * s.alpha / big_m, s.bound.max_risk)
    search = _Search(lam=np.full(big_m, float(s.bound.lam_for_risk(np.array(share)))),
                     start=start, reason=f'no convergence in {s.max_iterations} iterations')
    _alternate(problem, s, strategy, search, budget)
    if (search.best is not None and search.status is Status.SOLVED
            and (s.time_limit is None or time.perf_counter() - start < s.time_limit)):
        search.best, trials, note = strategy.polish(problem, search.best, s.x0, budget,
                                                    search.history, s.max_iterations)
        search.rounds += trials
        if note:
            search.notes.append(note)
    return _result(problem, s, search, time.perf_counter() - start)


def _alternate(problem: CompiledScenario, s: AcsSettings, strategy: PaperStrategy,
               search: _Search, budget: RiskBudget) -> None:
    """Alternate U-steps and lambda-steps until the strategy converges or the search stops."""
    sc, moments = problem.scenario, problem.moments
    u_prev: np.ndarray | None = None
    certified_prev = False
    step: StepResult | None = None
    working: np.ndarray | None = None     # half-spaces the next U-step starts from (None: all)
    lam = lam_prev = search.lam
    rho = np.full(moments.size, np.inf)
    for it in range(s.max_iterations):
        if s.time_limit is not None and it > 0 \
                and time.perf_counter() - search.start > s.time_limit:
            if search.best is not None and strategy.keeps_best:
                search.status, search.reason = Status.SOLVED, ''
                search.notes.append(f'time limit {s.time_limit:g} s reached; kept the best '
                                    'certified plan')
            else:
                search.reason = f'time limit {s.time_limit:g} s reached without a converged plan'
            return
        search.rounds = it + 1
        if step is not None and np.all(lam >= lam_prev) and np.all(lam <= rho):
            # Every constraint only tightened and the previous plan still meets them all: it
            # stays optimal, so the U-step is answered without calling the solver.
            pass
        else:
            step, lam = _ustep(problem, s, strategy, search, lam, working, first=it == 0)
            if step is None:
                return
        assert step.u is not None and step.duals is not None
        u = sc.inputs_project(step.u)
        search.history.append(plan_cost(sc.cost, u))
        cert = certify(moments, s.x0, u, lam, s.bound, s.alpha)
        if cert.certified:
            search.best = (u, lam.copy(), cert)
        if strategy.converged(u, u_prev, cert, certified_prev, search.history, s.tolerance,
                              s.cost_tolerance):
            search.status, search.reason = Status.SOLVED, ''
            return
        certified_prev = cert.certified
        u_prev = u
        lam_prev = lam
        std, rho = _supported(problem, cert)
        lam = strategy.next_lam(lam, rho, std, step, cert, budget)
        # Start the next U-step from the half-spaces near binding under the new multipliers
        # (the U-step adds any other that its answer violates, so this only saves time).
        working = (rho <= _NEAR * lam + 1.0) | (step.duals > 1e-6 * np.max(step.duals))


def _ustep(problem: CompiledScenario, s: AcsSettings, strategy: PaperStrategy, search: _Search,
           lam: np.ndarray, working: np.ndarray | None,
           first: bool) -> tuple[StepResult | None, np.ndarray]:
    """
    Solve the U-step for ``lam``; on failure set the search's status and return ``None``.

    The authors' start can be infeasible (long horizons). Every multiplier at the bound's
    minimum gives the largest feasible set any allocation can have: the first round then starts
    from there, or concludes that no certified plan exists.
    """
    step = problem.ustep.solve(lam, s.x0, working)
    if first and step.status is StepStatus.INFEASIBLE:
        lam = np.full(problem.moments.size, max(s.bound.lam_min, 1e-9))
        step = problem.ustep.solve(lam, s.x0)
        if step.status is StepStatus.INFEASIBLE:
            search.status = Status.INFEASIBLE
            search.reason = proof_reason(max(s.bound.lam_min, 1e-9))
            return None, lam
        search.notes.append("authors' start infeasible; started from lam = lam_min")
    if step.status is StepStatus.OPTIMAL:
        return step, lam
    if search.best is not None and strategy.keeps_best:
        # A search that only lowers the cost from a certified plan ends at a solver failure
        # with that plan.
        search.status, search.reason = Status.SOLVED, ''
        search.notes.append(f'U-step {search.rounds}: {step.detail}; kept the last certified '
                            'plan')
    else:
        search.status = (Status.INFEASIBLE if step.status is StepStatus.INFEASIBLE
                         else Status.SOLVER_ERROR)
        search.reason = f'U-step {search.rounds}: {step.detail}'
    return None, lam


def _supported(problem: CompiledScenario,
               cert: Certificate) -> tuple[np.ndarray, np.ndarray]:
    """Std and supported multiplier ``(h - margin - E) / std`` (``inf`` where std is 0)."""
    mean, std = cert.mean, cert.std
    with np.errstate(divide='ignore', invalid='ignore'):
        rho = np.where(std > 0.0, (problem.h_tight - mean) / std, np.inf)
    return std, rho


def _result(problem: CompiledScenario, s: AcsSettings, search: _Search,
            elapsed: float) -> Solution:
    """Build the Solution of a finished search."""
    method = Method(s.bound.name)
    if search.best is None:
        status, reason = search.status, search.reason
        if status is Status.SOLVED:
            status = Status.NOT_CERTIFIED
            reason = 'converged plan failed the certificate'
        return Solution.failure(status, method, reason, alpha=s.alpha, solve_time_s=elapsed,
                                allocation=s.allocation, iterations=search.rounds,
                                history=tuple(search.history))
    u, lam, cert = search.best
    return Solution(status=search.status, certified=True, method=method,
                    allocation=s.allocation, cost=plan_cost(problem.scenario.cost, u), inputs=u,
                    lambdas=lam, risk_bound=cert.risk_bound, risk=cert.risk,
                    iterations=search.rounds, solve_time_s=elapsed, reason=search.reason,
                    alpha=s.alpha, history=tuple(search.history),
                    extra={'note': '; '.join(search.notes)} if search.notes else {})
