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
Plans under the law the model check observed, when it rejected the random model (``widen``).

:func:`solve_widened_plan` plans under the widened model of :mod:`.widen` (VP, or Cantelli when
set or when the observed law's unimodality is in doubt: :func:`widen_bound`), and with the
``sampled`` method also on the multipliers set aside, flying the cheaper certified plan;
:func:`plan_under_point` plans under the estimate's point values when nothing is certified
under the widened model (a plan that certifies nothing). The planner
(:class:`~.planner.RecedingHorizonPlanner`) books and commands what they return.
"""

from __future__ import annotations

from typing import Any, Callable

from ccoc_ros.closed_loop.settings import PlannerConfig, RiskMode
from ccoc_ros.closed_loop.widen import Estimate, solve_observed, solve_widened
from ccoc_ros.errors import ConfigError
from ccoc_ros.model.problem import Scenario
from ccoc_ros.solvers.compiled import compile_problem, CompiledProblem
from ccoc_ros.solvers.result import Solution
import numpy as np


def widen_bound(method: str, est: Estimate) -> str:
    """Name the bound a plan under the observed law uses: Cantelli if set or if in doubt."""
    return 'cantelli' if method == 'cantelli' or not est.unimodal else 'vp'


def solve_widened_plan(cfg: PlannerConfig, tail: Scenario, est: Estimate,
                       rest: np.ndarray | None, first_reach: Callable[[float], Solution],
                       observed: Callable[[], Any], k: int, x: np.ndarray, budget: float,
                       sample_seed: int) -> tuple[Solution, CompiledProblem, Scenario, str]:
    """
    Plan from ``x`` under the multipliers observed since the change (:mod:`.widen`).

    The bound is :func:`widen_bound`'s; the budget less ``widen_delta``; the input reach tried
    from the last plan's up to the box (each a problem compiled for it). With ``sampled``
    also a plan certified on the multipliers set aside (:func:`~.widen.solve_observed`: the
    odd transitions after the rejection, of the episodes before this one) at the whole
    budget; the cheaper of the two certified plans is flown.

    Parameters
    ----------
    cfg : PlannerConfig
        The planner's settings.
    tail : Scenario
        The remaining horizon from step ``k``.
    est : Estimate
        The model check's estimate of the observed law.
    rest : ndarray, shape (N - k, m), or None
        The last certified plan's inputs from ``k`` (the first reach to try).
    first_reach : callable
        ``first_reach(level)``: the scenario's VP plan from ``x`` at that level, the first
        reach when there is no ``rest``.
    observed : callable
        Returns the rows of multipliers set aside (read only with ``sampled``).
    k : int
        Step planned for.
    x : ndarray, shape (n,)
        The state.
    budget : float
        Risk budget of the plan.
    sample_seed : int
        Seed of the sampled method's draws.

    Returns
    -------
    tuple
        The plan's solution, its compiled problem and scenario, and what the plan rests on
        when it is certified on observed rows (its solution's ``draws_from`` is ``data``; no
        ``widen_delta`` booked), else why no such plan was flown ('' without ``sampled``).

    Raises
    ------
    ConfigError
        ``widen_delta``: no budget left for it.

    """
    left = budget - est.delta
    if left <= 0.0:
        raise ConfigError('widen_delta', f'{est.delta:g} is more than the risk budget '
                          f'left ({budget:.3g})')
    if rest is None:          # the scenario's VP plan from here: a first reach to try
        first = first_reach(left)
        rest = first.inputs if first.ok else None
    carry = {'allocation': cfg.allocation, 'max_iterations': cfg.max_iterations,
             'time_limit': cfg.time_limit, 'split_first': cfg.risk_mode is RiskMode.CARRY}
    sol, problem, planned = solve_widened(tail, est, rest, widen_bound(cfg.method.value, est),
                                          x, left, **carry)
    if cfg.method.value != 'sampled':
        return sol, problem, planned, ''
    found = solve_observed(tail, est, observed(), k, x, budget, confidence=cfg.confidence,
                           samples=cfg.samples, seed=sample_seed, **carry)
    if isinstance(found, str):
        return sol, problem, planned, f'not certified on observed rows: {found}'
    if sol.ok and sol.cost < found[0].cost:
        return sol, problem, planned, (f'the plan certified on {found[0].extra["samples"]} '
                                       'observed rows costs more than the widened one')
    return (found[0], found[1], found[1].scenario,
            f'{found[0].extra["samples"]} validation rows of multipliers observed after '
            f'the rejection, {found[0].extra["violations"]} violating')


def plan_under_point(cfg: PlannerConfig, tail: Scenario, est: Estimate, x: np.ndarray,
                     budget: float) -> tuple[Solution, Scenario] | None:
    """
    Plan under the estimate's point values: a command for a world that is the estimate.

    The observed law's sample means and variances (no interval, no bound), the full input
    box, the bound of :func:`widen_bound` (else VP's: a Cantelli plan is often infeasible
    where VP's is not; else VP's least-risk plan, where the budget is out of reach). It
    certifies nothing.

    Parameters
    ----------
    cfg : PlannerConfig
        The planner's settings.
    tail : Scenario
        The remaining horizon.
    est : Estimate
        The model check's estimate.
    x : ndarray, shape (n,)
        The state.
    budget : float
        Risk budget of the plan.

    Returns
    -------
    tuple or None
        The plan and the point-estimate scenario it was made under; None when even that has
        no plan.

    """
    point = est.point(tail)
    problem = compile_problem(point)

    def plan(bound: str, level: float) -> Solution:         # it certifies nothing
        return problem.solve(method=bound, allocation=cfg.allocation, x0=x, alpha=level,
                             max_iterations=cfg.max_iterations, time_limit=cfg.time_limit)

    for bound in dict.fromkeys((widen_bound(cfg.method.value, est), 'vp')):
        sol = plan(bound, budget)
        if sol.ok and sol.inputs is not None:
            break
    else:       # the last was VP's: its least-risk plan, the budget being out of reach
        if 1.01 * sol.least_risk < 1.0 / 6.0:
            sol = plan('vp', 1.01 * sol.least_risk)
    return (sol, point) if sol.ok and sol.inputs is not None else None
