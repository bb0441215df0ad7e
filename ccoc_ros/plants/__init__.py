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
The world the simulator flies: the next relative state from an input and a drawn ``B(k)``.

:class:`~ccoc_ros.plants.base.Plant` is the interface the simulator uses;
:class:`~ccoc_ros.plants.cwh.CwhPlant` is the planner's own model (``x(k+1) = A x + B(k) u``),
:class:`~ccoc_ros.plants.basilisk.BasiliskPlant` a chief and a deputy flown by Basilisk (AVS
Lab) about the scenario's central body. Basilisk is imported only when that plant is made. It
may import :mod:`ccoc_ros.model` and the foundation modules; never ROS, mcap or dask (Basilisk
itself loads matplotlib, so only inside the functions that build a Basilisk plant).
"""

from ccoc_ros.plants.base import parse_plant, Plant, PlantKind
from ccoc_ros.plants.factory import make_plant

__all__ = ['make_plant', 'parse_plant', 'Plant', 'PlantKind']
