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
reformulation solved by alternate convex search (VP-ACS), with baselines, validation, MCAP logs
and ROS 2 nodes. The names below are imported on first use (PEP 562), so importing a subpackage
such as :mod:`ccoc_ros.bounds` does not load the convex solvers.

>>> from ccoc_ros import load_scenario, solve, monte_carlo
>>> sc = load_scenario('paper_gamma')
>>> sol = solve(sc, method='vp', allocation='paper')
>>> mc = monte_carlo(sc, sol.inputs, samples=100_000)
"""

from __future__ import annotations

from ccoc_ros.lazy import lazy_exports

# Public name -> module that defines it.
_EXPORTS = {
    'load_scenario': 'ccoc_ros.model.scenario_file',
    'solve': 'ccoc_ros.solvers.api',
    'compile_problem': 'ccoc_ros.solvers.compiled',
    'CompiledProblem': 'ccoc_ros.solvers.compiled',
    'monte_carlo': 'ccoc_ros.analysis.montecarlo',
    'unimodality': 'ccoc_ros.analysis.unimodality',
    'Solution': 'ccoc_ros.solvers.result',
    'Status': 'ccoc_ros.solvers.result',
    'Method': 'ccoc_ros.solvers.result',
    'Allocation': 'ccoc_ros.solvers.result',
    'CcocError': 'ccoc_ros.errors',
    'ConfigError': 'ccoc_ros.errors',
    'DimensionError': 'ccoc_ros.errors',
    'BoundError': 'ccoc_ros.errors',
    'SolverError': 'ccoc_ros.errors',
    'ReaderError': 'ccoc_ros.errors',
    'WriterError': 'ccoc_ros.errors',
}

__all__ = list(_EXPORTS)
__version__ = '0.1.0'


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
