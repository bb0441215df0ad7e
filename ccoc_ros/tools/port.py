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
U-step as the cvxpy program :class:`~ccoc_ros.solvers.ustep.CvxpyUStep` (solved by Clarabel
through cvxpy at every iteration, no stored solver data, no working set) and the authors'
lambda-step (``paper`` allocation, :func:`~ccoc_ros.solvers.lambda_steps.paper_step`). Timed by
``ccoc bench --only solve`` beside the default solve; it is not a solver of the package.
"""

from __future__ import annotations

from dataclasses import replace

from ccoc_ros.bounds import parse_bound
from ccoc_ros.model.problem import Scenario
from ccoc_ros.solvers.acs import acs_settings, run_acs
from ccoc_ros.solvers.parts import CompiledParts, CompiledScenario
from ccoc_ros.solvers.result import Allocation, Solution
from ccoc_ros.solvers.ustep import CvxpyUStep
import numpy as np


def compile_port(scenario: Scenario) -> CompiledScenario:
    """
    Compile a scenario for the port: its moment maps, with the cvxpy U-step.

    Parameters
    ----------
    scenario : Scenario
        The problem.

    Returns
    -------
    CompiledScenario

    """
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
    return run_acs(problem, settings)
