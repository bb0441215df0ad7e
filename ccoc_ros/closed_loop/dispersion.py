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

"""Dispersed initial states, as GNC Monte Carlo campaigns fly them."""

from __future__ import annotations

from dataclasses import dataclass
import enum
from typing import Any

from ccoc_ros.closed_loop.streams import DISPERSION_STREAM
from ccoc_ros.errors import ConfigError
from ccoc_ros.validation import finite_number, parse_enum
import numpy as np


class Spread(enum.Enum):
    """Distribution of the initial-state offset."""

    UNIFORM = 'uniform'
    """Independent uniform offsets in ``[-width, width]`` per component."""

    NORMAL = 'normal'
    """Independent Gaussian offsets with standard deviation ``width`` per component."""


@dataclass(frozen=True)
class Dispersion:
    """
    Offsets added to the nominal initial state of every episode.

    Parameters
    ----------
    distribution : Spread or str
        ``uniform`` (``width`` = half-widths) or ``normal`` (``width`` = standard deviations).
    width : array_like, shape (n,)
        Per state component, in state units (m, m/s); non-negative.

    """

    distribution: Spread
    width: np.ndarray

    def __init__(self, distribution: Spread | str, width: Any) -> None:
        object.__setattr__(self, 'distribution',
                           parse_enum(Spread, distribution, 'dispersion.distribution'))
        values = np.atleast_1d(np.asarray(width, dtype=object))
        checked = [finite_number(v, f'dispersion.width[{i}]', low=0.0)
                   for i, v in enumerate(values)]
        object.__setattr__(self, 'width', np.array(checked, dtype=float))

    def check(self, n: int) -> None:
        """
        Refuse a width vector that does not fit the state.

        Parameters
        ----------
        n : int
            State dimension.

        Raises
        ------
        ConfigError
            When ``width`` does not have ``n`` entries.

        """
        if self.width.shape != (n,):
            raise ConfigError('dispersion.width', f'expected {n} values (one per state '
                              f'component), got {self.width.size}')

    def sample(self, seed: int, episode: int) -> np.ndarray:
        """
        Offset of one episode, from its own random stream.

        Parameters
        ----------
        seed : int
            Campaign seed.
        episode : int
            Episode index.

        Returns
        -------
        ndarray, shape (n,)

        """
        rng = np.random.default_rng(
            np.random.SeedSequence(seed, spawn_key=(episode, DISPERSION_STREAM)))
        if self.distribution is Spread.UNIFORM:
            return rng.uniform(-1.0, 1.0, self.width.size) * self.width
        return rng.standard_normal(self.width.size) * self.width
