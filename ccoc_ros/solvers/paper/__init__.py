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
The paper's method and the baselines: the references every other plan is measured against.

:mod:`.acs` (alternate convex search, the paper's Algorithm 1, and the settings every solve
takes), :mod:`.strategies` (one class per risk allocation: the paper's, the improved one, the
joint warm start) with their numerical lambda-steps (:mod:`.lambda_steps`), and the
baselines :mod:`.uniform` (the budget split evenly) and :mod:`.scenario_approach` (Campi,
Garatti and Prandini). They read the compiled problem and the U-step only.
"""
