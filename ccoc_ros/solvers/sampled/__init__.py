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
Sample certification: plans that spend the risk budget, certified on fresh draws of ``B(k)``.

:mod:`.search` (``solve_sampled``: the calibration search over the surrogate's level, the
validation and the choice against VP) over :mod:`.draws` (the draws of the model or of
recorded multipliers, and the count of a plan's violations on them). The surrogate solves are
the default joint solve's (:mod:`ccoc_ros.solvers.joint`).
"""
