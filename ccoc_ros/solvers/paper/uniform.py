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

"""Baseline: one SOCP with the risk budget spread evenly over the half-spaces."""

from __future__ import annotations

import time

from ccoc_ros.bounds.base import TailBound
from ccoc_ros.model.problem import plan_cost
from ccoc_ros.solvers.certificate import certify
from ccoc_ros.solvers.parts import CompiledScenario
from ccoc_ros.solvers.result import Method, Solution, Status
from ccoc_ros.solvers.ustep import StepStatus
import numpy as np


def solve_uniform(problem: CompiledScenario, bound: TailBound, x0: np.ndarray,
                  alpha: float) -> Solution:
    """
    Solve one U-step with ``alpha / M`` of risk on every half-space.

    Parameters
    ----------
    problem : CompiledScenario
        The compiled problem.
    bound : TailBound
        Tail bound turning a std into a risk.
    x0 : ndarray, shape (n,)
        Initial state.
    alpha : float
        Joint violation probability allowed.

    Returns
    -------
    Solution

    """
    sc = problem.scenario
    start = time.perf_counter()
    alpha = float(alpha)
    bound.check_alpha(alpha)
    method = Method('uniform')
    big_m = problem.moments.size
    # (at least lam_min: at alpha / M above the bound's max_risk the budget does not imply it)
    lam = np.full(big_m, max(float(bound.lam_for_risk(np.array(alpha / big_m * (1.0 - 1e-12)))),
                             bound.lam_min))
    step = problem.ustep.solve(lam, x0)
    elapsed = time.perf_counter() - start
    if step.u is None:
        infeasible = step.status is StepStatus.INFEASIBLE
        status = Status.INFEASIBLE if infeasible else Status.SOLVER_ERROR
        return Solution.failure(status, method, f'uniform allocation: {step.detail}',
                                alpha=alpha, solve_time_s=elapsed, iterations=1)
    u = sc.inputs_project(step.u)
    cert = certify(problem.moments, x0, u, lam, bound, alpha)
    if not cert.certified:
        return Solution.failure(Status.NOT_CERTIFIED, method, cert.reason, alpha=alpha,
                                solve_time_s=elapsed, iterations=1)
    cost = plan_cost(sc.cost, u)
    return Solution(status=Status.SOLVED, certified=True, method=method, allocation=None,
                    cost=cost, inputs=u, lambdas=lam, risk_bound=cert.risk_bound,
                    risk=cert.risk, iterations=1, solve_time_s=elapsed, alpha=alpha,
                    history=(cost,))
