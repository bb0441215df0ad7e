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
Unimodality of every half-space function ``g_ki = G_ki x(k)`` under a plan (Assumption 2).

The one-sided Vysochanskij-Petunin bound needs each ``g_ki`` unimodal. This checks it by
sampling, with Hartigan's dip test (the ``diptest`` package, the test the paper cites), and
reports whether it also holds analytically (independent log-concave multipliers).
"""

from __future__ import annotations

from dataclasses import dataclass

from ccoc_ros.analysis.montecarlo import check_plan, draw
from ccoc_ros.model.moments import Moments
from ccoc_ros.model.problem import Scenario
from ccoc_ros.validation import integer
import numpy as np


@dataclass(frozen=True)
class UnimodalityReport:
    """
    Dip test of every half-space function ``g_ki`` under a plan.

    Attributes
    ----------
    dip : ndarray, shape (M,)
        Hartigan's dip statistic (``nan`` where ``g_ki`` is deterministic).
    p_value : ndarray, shape (M,)
        p-value of the null hypothesis "unimodal"; small values reject unimodality.
    unimodal : ndarray of bool, shape (M,)
        ``p_value >= level`` (True for deterministic half-spaces).
    level : float
    provable : bool
        The random model is made of independent log-concave coordinates, so unimodality of
        every ``g_ki`` also holds analytically (strong unimodality).

    """

    dip: np.ndarray
    p_value: np.ndarray
    unimodal: np.ndarray
    level: float
    provable: bool


def unimodality(scenario: Scenario, inputs: np.ndarray, *, samples: int = 20_000,
                seed: int | None = 0, x0: np.ndarray | None = None, level: float = 0.05,
                moments: Moments | None = None) -> UnimodalityReport:
    """
    Empirical unimodality check of every ``g_ki = G_ki x(k)`` (Assumption 2 of the paper).

    Parameters
    ----------
    scenario, inputs
        The problem and its open-loop plan (as in
        :func:`~ccoc_ros.analysis.montecarlo.monte_carlo`).
    samples : int
        Draws per half-space (>= 4).
    seed, x0
        As in :func:`~ccoc_ros.analysis.montecarlo.monte_carlo`.
    level : float
        Significance level of the dip test.
    moments : Moments, optional
        Moment maps of the scenario.

    Returns
    -------
    UnimodalityReport

    """
    import diptest

    u, x0, moments = check_plan(scenario, inputs, x0, moments)
    samples = integer(samples, 'samples', low=4)
    xi, noise = draw(scenario, np.random.default_rng(seed), samples)
    g = moments.realised(u, x0, xi, noise)
    dip = np.full(moments.size, np.nan)
    pval = np.full(moments.size, 1.0)
    std = moments.std(u)
    for i in range(moments.size):
        if std[i] > 0.0:
            dip[i], pval[i] = diptest.diptest(g[:, i])
    return UnimodalityReport(dip, pval, pval >= level, level, scenario.model.log_concave)
