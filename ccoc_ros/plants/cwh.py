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

"""The planner's own model as a plant: ``x(k+1) = A(k) x(k) + B(k) u(k) (+ w(k))``."""

from __future__ import annotations

from ccoc_ros.plants.base import Plant, PlantKind
import numpy as np


class CwhPlant(Plant):
    """
    The linear dynamics of the scenario (CWH, or any ``linear`` model), exactly.

    Parameters
    ----------
    scenario : Scenario
        The problem (its ``a``).

    """

    kind = PlantKind.CWH

    def reset(self, x0: np.ndarray) -> None:
        """
        Start an episode (the linear plant keeps no state of its own).

        Parameters
        ----------
        x0 : ndarray, shape (n,)
            Initial state.

        """

    def advance(self, k: int, x: np.ndarray, b: np.ndarray, u: np.ndarray,
                w: np.ndarray | None) -> np.ndarray:
        """
        Return ``A(k) x + b u (+ w)``.

        Parameters
        ----------
        k : int
            Step.
        x : ndarray, shape (n,)
            ``x(k)``.
        b : ndarray, shape (n, m)
            The drawn ``B(k)``.
        u : ndarray, shape (m,)
            Applied input.
        w : ndarray, shape (n,) or None
            Process noise.

        Returns
        -------
        ndarray, shape (n,)

        """
        x_next = self.scenario.a[k] @ x + b @ u
        return x_next if w is None else x_next + w
