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
The default plan: the joint problem in ``(U, lam)``, solved by two Newton phases.

How a plan is made, in the order the data flow: :mod:`.default` (``solve_joint``: the cold start,
the feasibility and optimality phases, the certificate, the fallbacks to the paper's ACS)
over :mod:`.newton` (the two phases on the reduced problem in ``U``) over :mod:`.risk` (the
reduced risk ``phi(U)`` with its exact derivatives) and :mod:`.kernels` (both phases compiled
by numba, loaded by :func:`.risk.kernels`). It may import the solvers' shared modules (result,
parts, U-step, certificate) and the paper's ACS (:mod:`ccoc_ros.solvers.paper`).
"""
