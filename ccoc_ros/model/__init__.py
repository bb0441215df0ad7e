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
Problem data: scenario files, the Scenario record, dynamics, random control matrix, moments.

Owns everything that describes *what* is solved: loading and validating scenario YAML
(:mod:`.scenario_file`), the immutable :class:`~ccoc_ros.model.problem.Scenario` and its options
(:mod:`.problem`), Clohessy-Wiltshire and general linear dynamics (:mod:`.dynamics`), the random
``B(k)`` models (:mod:`.random_model`), the exact moment maps of every ``G_ki x(k)``
(:mod:`.moments`) and the target polytopes' geometry (:mod:`.targets`). It may import
:mod:`ccoc_ros.errors`, :mod:`ccoc_ros.validation`, :mod:`ccoc_ros.yaml_reader` and
:mod:`ccoc_ros.bounds` (for the scenario's ``bound`` field), plus numpy, scipy and PyYAML; never
ROS, mcap or matplotlib.
"""
