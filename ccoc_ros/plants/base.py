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
The plant interface, the plants by name, and the physical reading of a random ``B(k)``.

A plant is stepped by :class:`~ccoc_ros.closed_loop.simulator.Simulator` with the input it
applies and the ``B(k)`` (and process noise) it drew, so that two plants fed the same streams
fly the same realisation: an episode on CWH and one on Basilisk differ only by the plant.

A plant that is not the model needs a physical reading of ``B(k)``. The paper's is an impulsive
velocity change scaled per axis: column ``j`` of every ``B(k)`` the model can draw is a multiple
``s_j`` of column ``j`` of the nominal impulsive CWH matrix ``Phi(T) [0; I]``, and the deputy
receives ``dv_j = s_j u_j`` in the chief's Hill frame. :func:`impulse_reading` checks a scenario
for it and :func:`impulse_gains` reads ``s`` from a drawn ``B(k)``.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
import enum
from typing import ClassVar

from ccoc_ros.errors import ConfigError
from ccoc_ros.model.dynamics import cwh_discrete, InputModel
from ccoc_ros.model.problem import Scenario
import numpy as np

#: Relative size of the part of a column of ``B(k)`` off the nominal column it must scale.
READING_TOLERANCE = 1e-9


class PlantKind(enum.Enum):
    """The plants the simulator can fly."""

    CWH = 'cwh'
    """The planner's model: ``x(k+1) = A(k) x(k) + B(k) u(k) (+ w(k))``."""

    BASILISK = 'basilisk'
    """Chief and deputy propagated by Basilisk about the central body (impulsive ``dv``)."""


@dataclass(frozen=True)
class InertialTruth:
    """
    Inertial states of the chief and the deputy at one instant (a plant that has them).

    Attributes
    ----------
    time : float
        Seconds since the episode began.
    chief : ndarray, shape (6,)
        Position (m) and velocity (m/s) in the central body's inertial frame.
    deputy : ndarray, shape (6,)
        Likewise.

    """

    time: float
    chief: np.ndarray
    deputy: np.ndarray


class Plant(abc.ABC):
    """
    What the simulator steps: one period from the applied input and the drawn ``B(k)``.

    Parameters
    ----------
    scenario : Scenario
        The problem (its dynamics, period and, for a physical plant, its chief orbit).

    """

    kind: ClassVar[PlantKind]

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario

    @abc.abstractmethod
    def reset(self, x0: np.ndarray) -> None:
        """
        Start an episode at the relative state ``x0`` (shape (n,)).

        Parameters
        ----------
        x0 : ndarray, shape (n,)
            Relative state in the chief's Hill frame, m and m/s.

        """

    @abc.abstractmethod
    def advance(self, k: int, x: np.ndarray, b: np.ndarray, u: np.ndarray,
                w: np.ndarray | None) -> np.ndarray:
        """
        Fly step ``k``: apply ``u`` through the drawn ``b`` and advance one period.

        Parameters
        ----------
        k : int
            Step, counted from the episode's start.
        x : ndarray, shape (n,)
            ``x(k)``, the state the last step returned.
        b : ndarray, shape (n, m)
            The drawn ``B(k)``.
        u : ndarray, shape (m,)
            The applied (saturated) input.
        w : ndarray, shape (n,) or None
            The drawn process noise.

        Returns
        -------
        ndarray, shape (n,)
            ``x(k+1)``.

        """

    def truth(self) -> InertialTruth | None:
        """Return the inertial states now (None for a plant without them)."""
        return None


def parse_plant(value: PlantKind | str, where: str = 'plant') -> PlantKind:
    """
    Read a plant kind.

    Parameters
    ----------
    value : PlantKind or str
        ``cwh`` or ``basilisk`` (any case).
    where : str
        Field named in the error.

    Returns
    -------
    PlantKind

    """
    if isinstance(value, PlantKind):
        return value
    try:
        return PlantKind(value.lower() if isinstance(value, str) else value)
    except (ValueError, TypeError):
        raise ConfigError(where, f'unknown plant {value!r}; expected '
                          + ' or '.join(k.value for k in PlantKind)) from None


def impulse_reading(scenario: Scenario) -> np.ndarray:
    """
    Check that every ``B(k)`` the model can draw is the nominal impulse scaled per column.

    Parameters
    ----------
    scenario : Scenario
        The problem a physical plant is to fly.

    Returns
    -------
    ndarray, shape (n, m)
        The nominal impulsive matrix ``Phi(T) [0; I]`` (the same at every step).

    Raises
    ------
    ConfigError
        Not CWH with impulsive input (``dynamics.model``, ``dynamics.input``), or a random
        model with a column that is not a multiple of the nominal one (``random_model``).

    """
    if scenario.orbit is None:
        raise ConfigError('dynamics.model', 'a physical plant flies cwh scenarios (a chief '
                          'orbit); linear dynamics have no orbit')
    if scenario.input_model is not InputModel.IMPULSIVE:
        raise ConfigError('dynamics.input', 'a physical plant reads B(k) as an impulsive '
                          'delta-v; zoh (a held acceleration) has no such reading yet')
    _, nominal = cwh_discrete(scenario.orbit.mean_motion, scenario.period,
                              InputModel.IMPULSIVE)
    model = scenario.model
    parts = np.concatenate([model.offset[:, None], model.basis], axis=1)   # (N, p+1, n, m)
    along = np.einsum('kpnm,nm->kpm', parts, nominal) / np.sum(nominal ** 2, axis=0)
    off = parts - along[:, :, None, :] * nominal[None, None]
    size = np.linalg.norm(nominal, axis=0)
    worst = float(np.max(np.linalg.norm(off, axis=2) / size)) if off.size else 0.0
    if worst > READING_TOLERANCE * max(1.0, float(np.max(np.abs(along), initial=0.0))):
        raise ConfigError('random_model', 'a physical plant reads B(k) as the impulsive '
                          'delta-v scaled per axis: every column must be a multiple of the '
                          f'nominal Phi(T) [0; I] column (off by {worst:.3g} of it here: '
                          'multipliers on some rows only, or a general covariance)')
    return nominal


def impulse_gains(nominal: np.ndarray, b: np.ndarray) -> np.ndarray:
    """
    Read the per-axis scales ``s`` of a drawn ``B(k) = B_nom diag(s)``.

    Parameters
    ----------
    nominal : ndarray, shape (n, m)
        The nominal impulsive matrix of the step.
    b : ndarray, shape (n, m)
        The drawn matrix.

    Returns
    -------
    ndarray, shape (m,)

    """
    return np.einsum('nm,nm->m', b, nominal) / np.sum(nominal ** 2, axis=0)
