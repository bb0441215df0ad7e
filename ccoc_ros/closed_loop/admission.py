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
What a planner accepts: settings that hold for its scenario, and states that are plausible.

:func:`check_config` checks a planner's settings against a scenario without compiling
anything (a campaign checks every cell's before it starts). :class:`StateEnvelope` tells
plausible states from broken inputs (a position of ``1e300`` m) so that a caller can refuse
them before they reach the solver.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from ccoc_ros.bounds import parse_bound
from ccoc_ros.closed_loop.settings import PlannerConfig
from ccoc_ros.errors import ConfigError
from ccoc_ros.model.problem import InputSetKind, Scenario
from ccoc_ros.validation import finite_number
import numpy as np


def check_config(scenario: Scenario, config: PlannerConfig,
                 alpha: float | None = None) -> float:
    """
    Check planner settings against a scenario, without compiling anything.

    Parameters
    ----------
    scenario : Scenario
        The problem.
    config : PlannerConfig
        The settings.
    alpha : float, optional
        Joint violation level (default: ``config.alpha``, else the scenario's).

    Returns
    -------
    float
        The violation level the planner will use.

    Raises
    ------
    ConfigError
        The bound does not hold at that level (e.g. VP with alpha >= 1/6) or needs a Gaussian
        model the scenario does not have.

    """
    if alpha is None:
        alpha = scenario.alpha if config.alpha is None else float(config.alpha)
    bound = parse_bound(config.method.value, 'method')
    bound.check_alpha(alpha)
    if bound.gaussian_only and not scenario.model.gaussian:
        raise ConfigError('method', f'the {bound.name} bound needs a Gaussian model')
    return alpha


#: Derived envelope: ``POSITION_FACTOR * ||p(0)|| + POSITION_MARGIN`` metres, and
#: ``SPEED_FACTOR * (||v(0)|| + reach) + SPEED_MARGIN`` m/s with ``reach`` the speed the inputs
#: can add over the horizon.
POSITION_FACTOR, POSITION_MARGIN = 10.0, 1000.0
SPEED_FACTOR, SPEED_MARGIN = 10.0, 1.0


@dataclass(frozen=True)
class StateEnvelope:
    """
    The states a planner accepts as plausible: bounds on the norms of position and velocity.

    ``||position|| <= max_position`` and ``||velocity|| <= max_speed``. A state outside is not
    a hard problem to solve but a broken input (a sensor fault, a unit error, ``1e300``): it is
    refused instead of being handed to the solver. States are ``(position, velocity)``, the
    first and second halves of ``x`` (the Hill frame of the nodes: m and m/s).

    Parameters
    ----------
    max_position : float
        Largest Euclidean norm of the position (m), > 0.
    max_speed : float
        Largest Euclidean norm of the velocity (m/s), > 0.

    """

    max_position: float
    max_speed: float

    def __post_init__(self) -> None:
        finite_number(self.max_position, 'max_position', low=0.0, strict_low=True)
        finite_number(self.max_speed, 'max_speed', low=0.0, strict_low=True)

    @classmethod
    def of(cls, scenario: Scenario, max_position: float | None = None,
           max_speed: float | None = None) -> 'StateEnvelope':
        """
        Build the envelope of a scenario; a bound not given is derived from it.

        ``max_position`` defaults to ``10 ||p(0)|| + 1000`` m (a multiple of the initial
        distance plus a margin); ``max_speed`` to ``10 (||v(0)|| + reach) + 1`` m/s, where
        ``reach = sum_k ||E[B(k)]_v|| max_{u in U} ||u||`` is the most speed the admissible
        inputs can add over the horizon (``_v`` the velocity rows, ``||.||`` the spectral norm).

        Parameters
        ----------
        scenario : Scenario
            The problem (its initial state, input set and mean control matrices).
        max_position : float, optional
            Position bound, m (default: derived).
        max_speed : float, optional
            Speed bound, m/s (default: derived).

        Returns
        -------
        StateEnvelope

        """
        half = scenario.n // 2
        x0 = scenario.x0
        if max_position is None:
            max_position = POSITION_FACTOR * float(np.linalg.norm(x0[:half])) + POSITION_MARGIN
        if max_speed is None:
            b_mean = scenario.model.mean_matrix()
            reach = _largest_input(scenario) * sum(
                float(np.linalg.norm(b[half:], 2)) for b in b_mean)
            max_speed = SPEED_FACTOR * (float(np.linalg.norm(x0[half:])) + reach) + SPEED_MARGIN
        return cls(float(max_position), float(max_speed))

    def violation(self, x: np.ndarray) -> str:
        """
        Say why ``x`` lies outside the envelope ('' when it lies inside).

        Parameters
        ----------
        x : ndarray, shape (n,)
            A finite state.

        Returns
        -------
        str

        """
        x = np.asarray(x, dtype=float)
        half = x.size // 2
        # hypot does not overflow where the sum of squares would (positions of 1e300).
        position, speed = math.hypot(*x[:half]), math.hypot(*x[half:])
        if not position <= self.max_position:
            return f'|position| {position:.6g} m > max_position {self.max_position:.6g} m'
        if not speed <= self.max_speed:
            return f'|velocity| {speed:.6g} m/s > max_speed {self.max_speed:.6g} m/s'
        return ''


def _largest_input(scenario: Scenario) -> float:
    """Largest Euclidean norm of an admissible input."""
    inputs = scenario.inputs
    if inputs.kind is InputSetKind.BOX:
        lower, upper = inputs.box()
        return float(np.linalg.norm(np.maximum(np.abs(lower), np.abs(upper))))
    if inputs.order == np.inf:
        return float(inputs.bound * math.sqrt(scenario.m))
    return float(inputs.bound)          # l1 and l2 balls: the bound itself
