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
The package's front door: ``solve`` and the compiled-problem cache behind it.

Repeated calls on the same scenario reuse its compiled U-step (keyed by the scenario's content,
not by object identity); answers are never cached.
"""

from __future__ import annotations

from collections import OrderedDict
import os
from typing import Any, Mapping

from ccoc_ros.bounds.legacy import TailBound
from ccoc_ros.errors import ConfigError
from ccoc_ros.model.problem import plan_cost, Scenario
from ccoc_ros.model.scenario_file import load_scenario
from ccoc_ros.solvers.acs import AcsSolver, certify
from ccoc_ros.solvers.result import Allocation, Method, Solution, Status
from ccoc_ros.solvers.scenario_approach import solve_scenario
from ccoc_ros.solvers.ustep import StepStatus
from ccoc_ros.validation import finite_number
import numpy as np

_CACHE: 'OrderedDict[str, AcsSolver]' = OrderedDict()
_CACHE_SIZE = 64


def parse_method(value: str | Method) -> Method:
    """Parse a method name; the error lists the accepted names."""
    if isinstance(value, Method):
        return value
    try:
        return Method(str(value).lower())
    except ValueError:
        raise ConfigError('method', f'unknown method {value!r}; expected one of '
                          + ', '.join(m.value for m in Method)) from None


def parse_allocation(value: str | Allocation) -> Allocation:
    """Parse an allocation name; the error lists the accepted names."""
    if isinstance(value, Allocation):
        return value
    try:
        return Allocation(str(value).lower())
    except ValueError:
        raise ConfigError('allocation', f'unknown allocation {value!r}; expected one of '
                          + ', '.join(a.value for a in Allocation)) from None


def compiled(scenario: Scenario) -> AcsSolver:
    """
    Return the compiled solver of a scenario, built on first use and kept (LRU of 64).

    Parameters
    ----------
    scenario : Scenario
        The problem.

    Returns
    -------
    AcsSolver

    """
    key = scenario.fingerprint()
    solver = _CACHE.get(key)
    if solver is None:
        solver = AcsSolver(scenario)
        _CACHE[key] = solver
        if len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return solver


def _as_scenario(scenario: Scenario | str | os.PathLike[str] | Mapping[str, Any]) -> Scenario:
    return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)


def _bound_for(method: Method, scenario: Scenario) -> TailBound:
    if method is Method.VP:
        return TailBound.VP
    if method is Method.CANTELLI:
        return TailBound.CANTELLI
    if method is Method.GAUSSIAN:
        return TailBound.GAUSSIAN
    return scenario.bound


def solve(scenario: Scenario | str | os.PathLike[str] | Mapping[str, Any], *,
          method: str | Method = Method.VP, allocation: str | Allocation = Allocation.IMPROVED,
          x0: np.ndarray | None = None, alpha: float | None = None, seed: int | None = 0,
          max_iterations: int | None = None, time_limit: float | None = None) -> Solution:
    """
    Solve the chance-constrained problem of a scenario.

    Parameters
    ----------
    scenario : Scenario, path, shipped name or mapping
        The problem.
    method : {'vp', 'cantelli', 'gaussian', 'scenario', 'uniform'}
        ``vp`` is the paper's VP-ACS; ``uniform`` solves one SOCP with the risk spread evenly
        using the scenario's bound.
    allocation : {'improved', 'paper'}
        Lambda-step of the ACS methods.
    x0 : ndarray, shape (n,), optional
        Initial state overriding the scenario's.
    alpha : float, optional
        Joint violation level overriding the scenario's.
    seed : int or None
        Sample seed of the scenario approach.
    max_iterations : int, optional
        ACS iteration limit overriding the scenario's.
    time_limit : float, optional
        ACS wall-time budget, s (the best certified plan so far is returned when it runs out).

    Returns
    -------
    Solution
        ``status``, ``certified``, ``cost``, ``inputs`` (N x m), ``lambdas``, ``risk_bound``,
        ``iterations``, ``solve_time_s``.

    """
    sc = _as_scenario(scenario)
    method = parse_method(method)
    allocation = parse_allocation(allocation)
    if x0 is not None:
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (sc.n,) or not np.all(np.isfinite(x0)):
            raise ConfigError('x0', f'expected {sc.n} finite numbers, got {x0.tolist()}')
    if alpha is not None:
        finite_number(alpha, 'alpha')
    if method is Method.GAUSSIAN and not (sc.model.gaussian):
        raise ConfigError('method', 'the exact Gaussian quantile needs a Gaussian model (normal '
                          'multipliers or the covariance form); use vp or cantelli')
    # The compiled problem is shared by every scenario of the same structure, so everything
    # else (initial state, alpha, ACS options) is passed from this scenario explicitly.
    solver = compiled(sc)
    x0 = sc.x0 if x0 is None else x0
    alpha = sc.alpha if alpha is None else alpha
    if method is Method.SCENARIO:
        return solve_scenario(sc, solver.moments, x0=x0, alpha=alpha, seed=seed)
    bound = _bound_for(method, sc)
    if method is Method.UNIFORM:
        return _uniform(solver, bound, x0, alpha)
    return solver.solve(bound=bound, allocation=allocation, x0=x0, alpha=alpha,
                        max_iterations=sc.acs.max_iterations if max_iterations is None
                        else max_iterations,
                        tolerance=sc.acs.tolerance, cost_tolerance=sc.acs.cost_tolerance,
                        time_limit=time_limit)


def _uniform(solver: AcsSolver, bound: TailBound, x0: np.ndarray, alpha: float) -> Solution:
    """One SOCP with ``alpha / M`` on every half-space."""
    import time
    sc = solver.scenario
    start = time.perf_counter()
    alpha = float(alpha)
    bound.check_alpha(alpha)
    big_m = solver.moments.size
    lam = np.full(big_m, float(bound.lam_for_risk(np.array(alpha / big_m * (1.0 - 1e-12)))))
    step = solver.ustep.solve(lam, x0)
    elapsed = time.perf_counter() - start
    if step.u is None:
        infeasible = step.status is StepStatus.INFEASIBLE
        status = Status.INFEASIBLE if infeasible else Status.SOLVER_ERROR
        return Solution.failure(status, Method.UNIFORM, f'uniform allocation: {step.detail}',
                                alpha=alpha, solve_time_s=elapsed, iterations=1)
    u = sc.inputs_project(step.u)
    cert = certify(solver.moments, x0, u, lam, bound, alpha)
    if not cert.certified:
        return Solution.failure(Status.NOT_CERTIFIED, Method.UNIFORM, cert.reason, alpha=alpha,
                                solve_time_s=elapsed, iterations=1)
    return Solution(Status.SOLVED, True, Method.UNIFORM, None, plan_cost(sc.cost, u), u, lam,
                    cert.risk_bound, cert.risk, 1, elapsed, '', alpha, (plan_cost(sc.cost, u),))
