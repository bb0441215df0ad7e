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
The package's front door: :func:`solve`, a thin wrapper around the compiled problem.

Repeated calls on scenarios of the same structure reuse one compiled problem (see
:class:`~ccoc_ros.solvers.compiled.ProblemCache`); answers are never cached.
"""

from __future__ import annotations

import os
from typing import Any, Mapping

from ccoc_ros.model.problem import Scenario
from ccoc_ros.model.scenario_file import load_scenario
from ccoc_ros.solvers.compiled import compile_problem
from ccoc_ros.solvers.result import Allocation, Method, Solution
import numpy as np


def solve(scenario: Scenario | str | os.PathLike[str] | Mapping[str, Any], *,
          method: str | Method = 'vp', allocation: str | Allocation = Allocation.JOINT,
          x0: np.ndarray | None = None, alpha: float | None = None, seed: int | None = 0,
          max_iterations: int | None = None, time_limit: float | None = None,
          confidence: float = 1.0 - 1e-6, samples: int = 20_000,
          draws: np.ndarray | None = None, lower_bound: bool = False,
          lower_bound_time: float | None = None) -> Solution:
    """
    Solve the chance-constrained problem of a scenario.

    Parameters
    ----------
    scenario : Scenario, path, shipped name or mapping
        The problem.
    method : str or Method
        A registered bound (``vp``: the paper's VP-ACS, ``cantelli``, ``gaussian``,
        ``sampled``: certified by fresh draws of B(k)), ``scenario`` or ``uniform`` (one SOCP,
        risk spread evenly, the scenario's bound).
    allocation : str or Allocation
        Risk allocation: ``joint`` (default: a KKT point of the joint problem), ``improved``,
        ``paper`` (the authors', for reproduction) or ``refined``.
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
    confidence : float
        ``sampled``: confidence ``1 - beta`` of the certificate.
    samples : int
        ``sampled``: fresh validation draws per solve.
    draws : ndarray, shape (S, N, p), optional
        ``sampled``: recorded multipliers (e.g. :func:`ccoc_ros.logs.multipliers.load_multipliers`)
        used instead of the scenario's model.
    lower_bound : bool
        VP and Cantelli joint solves: also a sound lower bound on the global optimum
        (``Solution.lower_bound``, ``gap``).
    lower_bound_time : float, optional
        Time box of the bound's steps, s (None: none; ``ccoc solve`` boxes it at 2 s).

    Returns
    -------
    Solution
        ``status``, ``certified``, ``cost``, ``inputs`` (N x m), ``lambdas``, ``risk_bound``,
        ``iterations``, ``solve_time_s``.

    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    return compile_problem(sc).solve(method=method, allocation=allocation, x0=x0, alpha=alpha,
                                     seed=seed, max_iterations=max_iterations,
                                     time_limit=time_limit, confidence=confidence,
                                     samples=samples, draws=draws, lower_bound=lower_bound,
                                     lower_bound_time=lower_bound_time)
