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
Solvers: the compiled problem, the rooms of each method, the shared records and certificates.

Owns *how* a scenario is solved, in rooms by role (the order data flow through a solve):
the front door, :mod:`.api` (``solve``) and :mod:`.compiled` (``CompiledProblem``: moment maps
and U-step built once per scenario, re-solved for any initial state and alpha); the methods'
rooms :mod:`.sampled` (sample certification), :mod:`.joint` (the default joint solve and its
compiled Newton phases), :mod:`.paper` (the paper's ACS and allocations, the baselines) and
:mod:`.proofs` (lower bounds, global optimality, infeasibility); and what they all share,
reading only :class:`~ccoc_ros.solvers.parts.CompiledScenario`: the convex U-step
(:mod:`.ustep`), the floating-point certificate (:mod:`.certificate`, with the sound dual bound
of :mod:`.dual_bound`), the result records (:mod:`.result`) and the one BLAS thread a solve
runs on (:mod:`.threads`). It may import
:mod:`ccoc_ros.model`, :mod:`ccoc_ros.bounds`, :mod:`ccoc_ros.errors` and
:mod:`ccoc_ros.validation`, plus numpy, scipy, cvxpy and clarabel; never ROS, mcap or matplotlib.
"""
