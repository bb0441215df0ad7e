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
Simulation of the scenario's dynamics with ``B(k)`` freshly sampled at every step.

``Simulator.make_step(u)`` applies one (saturated) input with a new draw of the random control
matrix (and process noise), advances one period through its plant (:mod:`ccoc_ros.plants`:
the CWH model itself by default, or Basilisk, fed the same draws), and records which
half-spaces held. No ROS
code: the simulator node wraps exactly these calls, and
:func:`~ccoc_ros.closed_loop.episode.closed_loop` runs the planner and the simulator together
for Monte Carlo studies.
"""

from __future__ import annotations

from dataclasses import dataclass

from ccoc_ros.closed_loop.world import WorldFault
from ccoc_ros.errors import ConfigError
from ccoc_ros.model.problem import plan_cost, Scenario
from ccoc_ros.model.random_model import psd_factor
from ccoc_ros.plants import make_plant, Plant, PlantKind
from ccoc_ros.plants.base import InertialTruth
import numpy as np


#: ``spawn_key`` suffix of the stream of a fault's own draws (apart from the model's).
FAULT_STREAM = 0xFA17


def _fault_stream(seed: int | np.random.SeedSequence | None) -> np.random.SeedSequence:
    if isinstance(seed, np.random.SeedSequence):
        return np.random.SeedSequence(seed.entropy, spawn_key=(*seed.spawn_key, FAULT_STREAM))
    return np.random.SeedSequence(seed, spawn_key=(FAULT_STREAM,))


@dataclass(frozen=True)
class StepRecord:
    """
    One simulated step.

    Attributes
    ----------
    step : int
        Index ``k`` of the input applied (the state moves from ``x(k)`` to ``x(k+1)``).
    state : ndarray, shape (n,)
        ``x(k)``.
    requested : ndarray, shape (m,)
        Command received.
    applied : ndarray, shape (m,)
        Command after saturation to the admissible set.
    saturated : bool
    xi : ndarray, shape (p,)
        Sampled random coordinates of ``B(k)`` (column multipliers for the paper's models):
        the world's, after a fault.
    b : ndarray, shape (n, m)
        The sampled control matrix.
    next_state : ndarray, shape (n,)
        ``x(k+1)``.
    held : ndarray of bool, shape (q_{k+1},)
        Which half-spaces of step ``k+1`` hold at ``x(k+1)``.

    """

    step: int
    state: np.ndarray
    requested: np.ndarray
    applied: np.ndarray
    saturated: bool
    xi: np.ndarray
    b: np.ndarray
    next_state: np.ndarray
    held: np.ndarray


@dataclass(frozen=True)
class EpisodeResult:
    """
    Outcome of one episode: the constraints held, the cost and the trajectory flown.

    Attributes
    ----------
    success : bool
        Every half-space of every step held (the joint constraint), which includes reaching
        the docking box at the last step.
    steps : int
    constraints_held : list of bool
        Per step ``1 .. N``: all its half-spaces held.
    docked : bool
        The final step's half-spaces held.
    cost : float
        The scenario's cost of the applied inputs.
    states : ndarray, shape (steps + 1, n)
    inputs : ndarray, shape (steps, m)
        Applied inputs.

    """

    success: bool
    steps: int
    constraints_held: list[bool]
    docked: bool
    cost: float
    states: np.ndarray
    inputs: np.ndarray


class Simulator:
    """
    Propagate the deputy one period at a time with ``B(k)`` (and ``w(k)``) sampled every step.

    Parameters
    ----------
    scenario : Scenario
        The problem.
    seed : int, numpy.random.SeedSequence or None
        Seed of the random draws.
    plant : PlantKind, str or Plant
        What is flown: ``cwh`` (default, ``x(k+1) = A(k) x(k) + B(k) u(k) (+ w(k))``) or
        ``basilisk``; the draws do not depend on it, so two plants of one seed fly the same
        realisation of ``B(k)``.
    fault : WorldFault, optional
        The world's ``B(k)`` departs from the model this way (:mod:`.world`); its own draws
        come from a stream of the seed apart from the model's.

    """

    def __init__(self, scenario: Scenario,
                 seed: int | np.random.SeedSequence | None = 0,
                 plant: PlantKind | str | Plant = PlantKind.CWH,
                 fault: WorldFault | None = None) -> None:
        self.scenario = scenario
        self.fault = fault or WorldFault()
        self.fault.check(scenario)
        self.plant = plant if isinstance(plant, Plant) else make_plant(plant, scenario)
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._fault_rng = np.random.default_rng(_fault_stream(seed))
        self._noise_factors = (None if scenario.noise_cov is None
                               else [psd_factor(c) for c in scenario.noise_cov])
        self.reset()

    def reset(self, x0: np.ndarray | None = None,
              seed: int | np.random.SeedSequence | None = None) -> np.ndarray:
        """
        Start a new episode.

        Parameters
        ----------
        x0 : ndarray, shape (n,), optional
            Initial state (default: the scenario's).
        seed : int or numpy.random.SeedSequence, optional
            Re-seed the random draws.

        Returns
        -------
        ndarray, shape (n,)

        """
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            self._fault_rng = np.random.default_rng(_fault_stream(seed))
        x = self.scenario.x0 if x0 is None else np.asarray(x0, dtype=float)
        if x.shape != (self.scenario.n,) or not np.all(np.isfinite(x)):
            raise ConfigError('x0', f'expected {self.scenario.n} finite numbers')
        self.plant.reset(x)
        self.k = 0
        self.x = x.copy()
        self.records: list[StepRecord] = []
        return self.x.copy()

    def truth(self) -> InertialTruth | None:
        """Return the plant's inertial states now (None for the CWH plant)."""
        return self.plant.truth()

    @property
    def done(self) -> bool:
        """Tell whether the horizon has been flown."""
        return self.k >= self.scenario.horizon

    def make_step(self, u: np.ndarray) -> StepRecord:
        """
        Apply one input and advance one period.

        Parameters
        ----------
        u : ndarray, shape (m,)
            Command; non-finite entries are treated as zero, the rest saturated to the
            admissible set (``StepRecord.saturated`` says so).

        Returns
        -------
        StepRecord

        """
        sc = self.scenario
        if self.done:
            raise ConfigError('step', f'the episode is over ({sc.horizon} steps flown)')
        u = np.asarray(u, dtype=float).reshape(-1)
        if u.shape != (sc.m,):
            raise ConfigError('command', f'expected {sc.m} numbers, got {u.shape[0]}')
        finite = np.where(np.isfinite(u), u, 0.0)
        applied = sc.inputs.project(finite)
        saturated = bool(not np.all(np.isfinite(u)) or np.any(np.abs(applied - finite) > 1e-12))
        k = self.k
        xi = self.fault.apply(sc, k, sc.model.samplers[k](self._rng, 1)[0], self._fault_rng)
        b = sc.model.matrix(k, xi)
        w = (None if self._noise_factors is None
             else self._rng.standard_normal(sc.n) @ self._noise_factors[k])
        x_next = self.plant.advance(k, self.x, b, applied, w)
        held = sc.g[k] @ x_next <= sc.h[k]
        rec = StepRecord(k, self.x.copy(), u.copy(), applied, saturated, xi, b, x_next.copy(),
                         held)
        self.records.append(rec)
        self.x = x_next
        self.k += 1
        return rec

    def result(self) -> EpisodeResult:
        """Summarise the episode so far."""
        held = [bool(np.all(r.held)) for r in self.records]
        inputs = (np.stack([r.applied for r in self.records]) if self.records
                  else np.zeros((0, self.scenario.m)))
        states = np.stack([self.records[0].state] + [r.next_state for r in self.records]) \
            if self.records else self.x[None].copy()
        docked = bool(self.done and held and held[-1])
        return EpisodeResult(bool(self.done and all(held)), len(self.records), held, docked,
                             plan_cost(self.scenario.cost, inputs) if self.records else 0.0,
                             states, inputs)
