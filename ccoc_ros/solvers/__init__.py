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
Solvers: the compiled problem, U-step, lambda-step strategies, ACS, baselines, results.

Owns *how* a scenario is solved: :class:`~ccoc_ros.solvers.compiled.CompiledProblem` (moment maps
and U-step built once per scenario, re-solved for any initial state and alpha; the solvers below
it read only :class:`~ccoc_ros.solvers.parts.CompiledScenario`, so imports go one way), the
convex U-step (:mod:`.ustep`), the risk-allocation strategies (:mod:`.lambda_steps`), alternate
convex search (:mod:`.acs`), the default joint solve (:mod:`.default`), the floating-point
certificate (:mod:`.certificate`), the sample-certified method (:mod:`.sampled`), the baselines
(scenario approach, uniform allocation) and the result records (:mod:`.result`). It may import
:mod:`ccoc_ros.model`, :mod:`ccoc_ros.bounds`, :mod:`ccoc_ros.errors` and
:mod:`ccoc_ros.validation`, plus numpy, scipy, cvxpy and clarabel; never ROS, mcap or matplotlib.
"""
