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
The straightforward port of the paper's VP-ACS: the reference the speed figures stand next to.

The authors' alternate convex search written plainly, reusing what the package already has: the
ACS loop of the ``paper`` allocation, the U-step as the cvxpy program
:class:`~ccoc_ros.solvers.ustep.CvxpyUStep` (solved by Clarabel through cvxpy at every iteration,
no stored solver data, no working set) and the authors' lambda-step as it was first written
(:func:`plain_paper_step`, frozen here so that the reference does not move with the package's
faster :func:`~ccoc_ros.solvers.paper.lambda_steps.paper_step`). Timed by ``ccoc bench --only
solve`` beside the default solve; it is not a solver of the package.
"""

from __future__ import annotations

from dataclasses import replace

from ccoc_ros.bounds import parse_bound
from ccoc_ros.model.problem import Scenario
from ccoc_ros.solvers.paper.acs import acs_settings, run_acs
from ccoc_ros.solvers.paper.lambda_steps import _solve_nu, paper_start, RiskBudget
from ccoc_ros.solvers.paper.strategies import PaperStrategy
from ccoc_ros.solvers.parts import CompiledParts, CompiledScenario
from ccoc_ros.solvers.result import Allocation, Certificate, Solution
from ccoc_ros.solvers.ustep import CvxpyUStep, StepResult
import numpy as np


def plain_paper_step(rho: np.ndarray, budget: RiskBudget) -> np.ndarray:
    """Take the authors' lambda-step as first written (arguments and result as ``paper_step``)."""
    bound, cap = budget.bound, budget.cap
    base, rho_c, alpha = paper_start(rho, budget)
    if np.sum(bound.risk(base)) <= alpha:
        return base

    def lam_of(nu: float) -> np.ndarray:
        lo = base.copy()
        hi = base + 0.5 * nu * bound.slope(base)
        lam = lo.copy()
        for _ in range(60):
            phi = 2.0 * (lam - rho_c) - nu * bound.slope(lam)
            lo = np.where(phi < 0.0, lam, lo)
            hi = np.where(phi >= 0.0, lam, hi)
            dphi = 2.0 - nu * bound.slope_derivative(lam)
            new = lam - phi / dphi
            new = np.where((new <= lo) | (new >= hi), 0.5 * (lo + hi), new)
            if np.all(np.abs(new - lam) <= 1e-14 * np.maximum(lam, 1.0)):
                lam = new
                break
            lam = new
        return np.minimum(np.where(2.0 * (base - rho_c) >= nu * bound.slope(base), base, lam), cap)

    nu = _solve_nu(lambda nu: float(np.sum(bound.risk(lam_of(nu)))), alpha, 1.0)
    return lam_of(nu)


class PortStrategy(PaperStrategy):
    """The ``paper`` allocation with :func:`plain_paper_step` as its lambda-step."""

    def next_lam(self, lam: np.ndarray, rho: np.ndarray, std: np.ndarray, step: StepResult,
                 cert: Certificate, budget: RiskBudget) -> np.ndarray:
        """Return the multipliers of the next U-step (:func:`plain_paper_step`)."""
        return plain_paper_step(rho, budget)


def compile_port(scenario: Scenario) -> CompiledScenario:
    """Compile ``scenario`` for the port: its moment maps, with the cvxpy U-step."""
    parts = CompiledParts.build(scenario)
    return CompiledScenario(scenario, replace(parts, ustep=CvxpyUStep(scenario, parts.moments),
                                              cache={}))


def solve_port(problem: CompiledScenario, x0: np.ndarray | None = None,
               alpha: float | None = None) -> Solution:
    """
    Run the port: the authors' VP-ACS with the cvxpy U-step.

    Parameters
    ----------
    problem : CompiledScenario
        From :func:`compile_port`.
    x0 : ndarray, shape (n,), optional
        Initial state (default: the scenario's).
    alpha : float, optional
        Joint violation level (default: the scenario's).

    Returns
    -------
    Solution
        The ACS result, ``solve_time_s`` its wall time.

    """
    settings = acs_settings(problem, parse_bound('vp', 'method'), Allocation.PAPER, x0=x0,
                            alpha=alpha)
    return run_acs(problem, settings, PortStrategy())
