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
ccoc_ros: chance-constrained stochastic optimal control with a random control matrix.

Reference implementation of Priore & Oishi's Boole + one-sided Vysochanskij-Petunin
reformulation solved by alternate convex search (VP-ACS), with baselines, validation and
(in later modules) ROS 2 nodes. The numerical core imports no ROS package.

>>> from ccoc_ros import load_scenario, solve, monte_carlo
>>> sc = load_scenario('paper_gamma')
>>> sol = solve(sc, method='vp', allocation='paper')
>>> mc = monte_carlo(sc, sol.inputs, samples=100_000)
"""

from ccoc_ros.api import solve
from ccoc_ros.errors import BoundError, CcocError, ConfigError, DimensionError, SolverError
from ccoc_ros.montecarlo import monte_carlo, unimodality
from ccoc_ros.result import Allocation, Method, Solution, Status
from ccoc_ros.scenario import load_scenario

__all__ = ['load_scenario', 'solve', 'monte_carlo', 'unimodality', 'Solution', 'Status', 'Method',
           'Allocation', 'CcocError', 'ConfigError', 'DimensionError', 'BoundError', 'SolverError']
__version__ = '0.1.0'
