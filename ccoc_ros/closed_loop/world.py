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
A world whose ``B(k)`` is not the scenario's random model: faults the simulator flies on purpose.

Every certificate rests on the random model; a thruster that delivers 10% less, a valve that
sticks, a law of another shape break it, and a closed loop should be measured under them
(issue 27). A :class:`WorldFault` changes the law of the coordinates ``xi`` of ``B(k)`` from
step ``step`` on, after the simulator has drawn them from the model (so a faulty episode and a
nominal one of the same seed share their draws, common random numbers):

- ``efficiency``: every multiplier scaled, ``xi' = efficiency * xi`` (for whole-column
  multipliers, the delta-v delivered; 0.9: 10% less, its spread too);
- ``variance``: the spread about the mean scaled, ``xi' = mu + sqrt(variance) (xi - mu)``;
- ``stuck_axis``: input ``j`` delivers nothing, ``xi'_j = 0``;
- ``family``: ``uniform`` or ``two_point``, a law of the same mean and variance per coordinate
  (``mu + sqrt(3) sigma (2 U - 1)``, ``mu +- sigma``: the latter bimodal, which VP's unimodality
  assumption excludes), from a stream of the episode's own.

Faults need a column-multiplier model (one coordinate per input column, each scaling that
column alone and nothing else of ``B(k)``); others are refused naming ``fault``. The recorded
multipliers (``StepRecord.xi``, the simulator's log) are the world's, so that a plan certified
from recorded draws learns the law actually flown.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum

from ccoc_ros.errors import ConfigError
from ccoc_ros.model.problem import Scenario
from ccoc_ros.validation import finite_number, integer
import numpy as np


class FaultFamily(enum.Enum):
    """The law of the world's multipliers."""

    MODEL = 'model'
    """The scenario's (no change)."""

    UNIFORM = 'uniform'
    """Uniform with the model's mean and variance, per coordinate."""

    TWO_POINT = 'two_point'
    """``mu - sigma`` or ``mu + sigma``, each with probability 1/2: bimodal, same moments."""


@dataclass(frozen=True)
class WorldFault:
    """
    How the world's ``B(k)`` departs from the random model, from step ``step`` on.

    Parameters
    ----------
    efficiency : float
        Scale of every multiplier, in (0, 2] (1: none).
    variance : float
        Scale of the variance about the mean, in [0, 100] (1: none).
    stuck_axis : int
        Input column that delivers nothing (-1: none).
    family : FaultFamily or str
        ``model`` (none), ``uniform`` or ``two_point``.
    step : int
        First step (0-based) the fault acts on.

    """

    efficiency: float = 1.0
    variance: float = 1.0
    stuck_axis: int = -1
    family: FaultFamily = FaultFamily.MODEL
    step: int = 0

    def __post_init__(self) -> None:
        eff = finite_number(self.efficiency, 'fault.efficiency', low=0.0, strict_low=True,
                            high=2.0)
        var = finite_number(self.variance, 'fault.variance', low=0.0, high=100.0)
        object.__setattr__(self, 'efficiency', eff)
        object.__setattr__(self, 'variance', var)
        object.__setattr__(self, 'stuck_axis', integer(self.stuck_axis, 'fault.stuck_axis',
                                                       low=-1))
        object.__setattr__(self, 'step', integer(self.step, 'fault.step', low=0))
        try:
            family = FaultFamily(self.family.lower() if isinstance(self.family, str)
                                 else self.family)
        except (ValueError, TypeError):
            raise ConfigError('fault.family', f'unknown family {self.family!r}; expected '
                              + ', '.join(f.value for f in FaultFamily)) from None
        object.__setattr__(self, 'family', family)

    @property
    def none(self) -> bool:
        """Tell whether the world is the model."""
        return (self.efficiency == 1.0 and self.variance == 1.0 and self.stuck_axis < 0
                and self.family is FaultFamily.MODEL)

    def describe(self) -> str:
        """Say the fault in one line (``none`` for the model)."""
        if self.none:
            return 'none'
        parts = [f'efficiency {self.efficiency:g}' if self.efficiency != 1.0 else '',
                 f'variance x{self.variance:g}' if self.variance != 1.0 else '',
                 f'axis {self.stuck_axis} stuck' if self.stuck_axis >= 0 else '',
                 f'{self.family.value} law' if self.family is not FaultFamily.MODEL else '']
        return ', '.join(p for p in parts if p) + f' from step {self.step}'

    def check(self, scenario: Scenario) -> None:
        """
        Refuse a fault the scenario's model cannot carry.

        Parameters
        ----------
        scenario : Scenario
            The problem flown (its random model, inputs and horizon).

        Raises
        ------
        ConfigError
            ``fault``: not a column-multiplier model; ``fault.stuck_axis``: no such input;
            ``fault.step``: beyond the horizon.

        """
        if self.none:
            return
        model, m = scenario.model, scenario.m
        cols = model.columns()                                   # (N, n, p): b_l(k)
        whole = (cols is not None and np.all(np.any(cols != 0.0, axis=1))
                 and not np.any(model.offset))
        if not whole:
            raise ConfigError('fault', f'{scenario.name}: a fault scales multipliers of whole '
                              'input columns; its random model is not of that form (one '
                              'multiplier per column of B(k), no fixed part)')
        if self.stuck_axis >= m:
            raise ConfigError('fault.stuck_axis', f'expected -1 or an input column 0 .. {m - 1}, '
                              f'got {self.stuck_axis}')
        if self.step >= scenario.horizon:
            raise ConfigError('fault.step', f'expected a step 0 .. {scenario.horizon - 1}, got '
                              f'{self.step}')

    def apply(self, scenario: Scenario, k: int, xi: np.ndarray,
              rng: np.random.Generator) -> np.ndarray:
        """
        Turn the model's draw of step ``k`` into the world's.

        Parameters
        ----------
        scenario : Scenario
            Its model's mean and covariance of step ``k``.
        k : int
            Step, counted from the episode's start.
        xi : ndarray, shape (p,)
            The model's draw.
        rng : numpy.random.Generator
            The episode's fault stream (another family's draws).

        Returns
        -------
        ndarray, shape (p,)

        """
        if self.none or k < self.step:
            return xi
        mu = scenario.model.mean[k]
        sigma = np.sqrt(np.diag(scenario.model.cov[k]))
        out = np.asarray(xi, dtype=float).copy()
        if self.family is FaultFamily.UNIFORM:
            out = mu + np.sqrt(3.0) * sigma * (2.0 * rng.random(out.shape) - 1.0)
        elif self.family is FaultFamily.TWO_POINT:
            out = mu + sigma * np.where(rng.random(out.shape) < 0.5, -1.0, 1.0)
        out = mu + np.sqrt(self.variance) * (out - mu)
        out = self.efficiency * out
        if self.stuck_axis >= 0:
            out[self.stuck_axis] = 0.0
        return out
