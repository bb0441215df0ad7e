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
The paper's published numbers (Tables I and II), in one place for the paper tool and the tests.

Priore & Oishi ran MATLAB + CVX + Gurobi on a 1.8 GHz i7; see ``shared/spec/paper-problem.md``.
Keys are ``(case, method)`` with case ``gamma`` or ``beta`` (the shipped ``paper_<case>``
scenarios) and the method names of :func:`ccoc_ros.solve`.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class PublishedResult:
    """
    One row of the paper's tables.

    Attributes
    ----------
    time_s : float
        Solve time printed, s.
    iterations : int or None
        ACS iterations printed (None for the scenario approach).
    cost : float
        Objective ``sum_k ||u(k)||^2``, (m/s)^2.
    mc : float
        Monte Carlo satisfaction of the joint constraint printed.

    """

    time_s: float
    iterations: int | None
    cost: float
    mc: float


PUBLISHED: dict[tuple[str, str], PublishedResult] = {
    ('gamma', 'vp'): PublishedResult(time_s=1.8740, iterations=2, cost=1.030e-3, mc=1.000),
    ('gamma', 'cantelli'): PublishedResult(time_s=2.1188, iterations=2, cost=1.282e-3, mc=1.000),
    ('beta', 'vp'): PublishedResult(time_s=22.2034, iterations=2, cost=1.024e-3, mc=0.9996),
    ('beta', 'scenario'): PublishedResult(time_s=39.6245, iterations=None, cost=0.969e-3,
                                          mc=0.9893),
}

#: Relative tolerance within which the paper allocation reproduces the ACS costs.
ACS_COST_RTOL = 0.015
#: Relative tolerance of the scenario approach's median cost over seeded draws.
SCENARIO_COST_RTOL = 0.05
