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

"""Build a plant by kind: the CWH model, or Basilisk (imported only for it)."""

from __future__ import annotations

from ccoc_ros.model.problem import Scenario
from ccoc_ros.plants.base import parse_plant, Plant, PlantKind
from ccoc_ros.plants.cwh import CwhPlant


def make_plant(kind: PlantKind | str, scenario: Scenario) -> Plant:
    """
    Build the plant of a kind (Basilisk is imported here, and only for ``basilisk``).

    Parameters
    ----------
    kind : PlantKind or str
        ``cwh`` or ``basilisk``.
    scenario : Scenario
        The problem flown.

    Returns
    -------
    Plant

    Raises
    ------
    ConfigError
        An unknown kind (field ``plant``), or a scenario the plant cannot fly.

    """
    kind = parse_plant(kind)
    if kind is PlantKind.BASILISK:
        from ccoc_ros.plants.basilisk import BasiliskPlant
        return BasiliskPlant(scenario)
    return CwhPlant(scenario)
