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
A world we did not write: chief and deputy propagated by Basilisk (AVS Lab, PyPI ``bsk``).

Both spacecraft orbit the scenario's central body: its ``mu`` (not Basilisk's Earth), point-mass
gravity or, with ``dynamics.j2``, degree-2 zonal harmonics given as coefficients (no file and no
download: nothing of Basilisk's support data is fetched). The chief starts at perigee of the
orbit of :class:`~ccoc_ros.model.dynamics.Orbit` (semi-major axis ``radius``), the deputy at the
scenario's Hill-frame state mapped to inertial with the rotating frame's ``omega x rho``
(``orbitalMotion.hill2rv``). At each step the drawn ``B(k)`` is read as an impulse scaled per
axis (:func:`~ccoc_ros.plants.base.impulse_gains`): the deputy's velocity jumps by
``HN^T (s * u)`` (``HN`` the chief's Hill frame at that instant), then Basilisk integrates one
period; the state returned is the deputy's relative to the chief in the chief's Hill frame
(``orbitalMotion.rv2hill``: ``rho`` and its derivative in the rotating frame), which is what
the CWH model predicts to first order in ``|rho| / R``. Process noise, when the scenario has
it, is added to that relative state at the end of the period.

Integrator: Basilisk's fixed-step RK4 with the task period as its step, the largest that
divides the sampling period and is at most :data:`MAX_STEP` (10 s for the paper's 60 s). Its
error on the relative state is below the round-off of the inertial coordinates at GEO (one ulp
of 4.2e7 m is 7.5e-9 m); ``doc/results.md`` gives the figures measured against the CWH closed
form and against half the step.

Basilisk is imported inside :func:`_basilisk` only (its import loads matplotlib and takes about
1.5 s); the modules used make no network call (``simIncludeGravBody`` would, so it is not
used).
"""

from __future__ import annotations

import os
from types import SimpleNamespace
from typing import Any

from ccoc_ros.errors import ConfigError
from ccoc_ros.model.problem import Scenario
from ccoc_ros.plants.base import impulse_gains, impulse_reading, InertialTruth, Plant, PlantKind
import numpy as np

#: Longest integration step, s (the task period: RK4 takes one step per task call).
MAX_STEP = 10.0


def _basilisk() -> SimpleNamespace:
    """Import the Basilisk modules the plant uses (matplotlib headless, no network)."""
    os.environ.setdefault('MPLBACKEND', 'Agg')
    try:
        from Basilisk.simulation import gravityEffector, spacecraft
        from Basilisk.simulation.sphericalHarmonicsGravityModel import (
            SphericalHarmonicsGravityModel)
        from Basilisk.utilities import orbitalMotion, SimulationBaseClass
    except ImportError as exc:
        raise ConfigError('plant', f'basilisk needs the bsk package ({exc}); make venv '
                          'installs it from requirements.txt') from None
    return SimpleNamespace(gravityEffector=gravityEffector, spacecraft=spacecraft,
                           harmonics=SphericalHarmonicsGravityModel, om=orbitalMotion,
                           base=SimulationBaseClass)


def task_period(period: float) -> tuple[int, int]:
    """
    Choose the integration step: the largest that divides the period and is at most 10 s.

    Parameters
    ----------
    period : float
        Sampling period, s.

    Returns
    -------
    period_ns : int
        The sampling period in nanoseconds.
    step_ns : int
        The task period (the RK4 step), ns.

    """
    period_ns = int(round(period * 1e9))
    count = max(1, int(np.ceil(period / MAX_STEP - 1e-12)))
    while period_ns % count:
        count += 1
    return period_ns, period_ns // count


def chief_state(scenario: Scenario) -> np.ndarray:
    """
    Give the chief's initial inertial state: perigee of the scenario's orbit.

    Parameters
    ----------
    scenario : Scenario
        A ``cwh`` scenario (its ``orbit``).

    Returns
    -------
    ndarray, shape (6,)
        Position (m) along the inertial x axis, velocity (m/s) in the plane inclined by
        ``inclination`` about x.

    """
    orbit = scenario.orbit
    assert orbit is not None
    e, a = orbit.eccentricity, orbit.radius
    r_p = a * (1.0 - e)
    v_p = float(np.sqrt(orbit.mu * (1.0 + e) / r_p))
    inc = np.radians(orbit.inclination)
    return np.array([r_p, 0.0, 0.0, 0.0, v_p * np.cos(inc), v_p * np.sin(inc)])


class BasiliskPlant(Plant):
    """
    Chief and deputy about the central body, integrated by Basilisk; impulsive ``dv``.

    Parameters
    ----------
    scenario : Scenario
        A ``cwh`` scenario with impulsive input whose random model scales whole columns of
        ``B(k)`` (:func:`~ccoc_ros.plants.base.impulse_reading`); other scenarios are refused
        naming the field.

    """

    kind = PlantKind.BASILISK

    def __init__(self, scenario: Scenario) -> None:
        super().__init__(scenario)
        self._nominal = impulse_reading(scenario)
        self._period_ns, self._step_ns = task_period(scenario.period)
        self._bsk = _basilisk()
        self._sim: Any = None
        self._k = 0

    @property
    def integration_step(self) -> float:
        """Return the RK4 step (the task period), s."""
        return self._step_ns * 1e-9

    def _body(self) -> Any:
        bsk, orbit = self._bsk, self.scenario.orbit
        assert orbit is not None
        body = bsk.gravityEffector.GravBodyData()
        body.planetName = 'central_body'
        body.mu = orbit.mu                      # before InitializeSimulation, or it is ignored
        body.isCentralBody = True
        if orbit.j2 != 0.0:
            body.radEquator = orbit.equatorial_radius   # 0 (the default) makes J2 give NaN
            harmonics = bsk.harmonics()
            harmonics.cBar = [[1.0], [0.0, 0.0], [-orbit.j2 / np.sqrt(5.0), 0.0, 0.0]]
            harmonics.sBar = [[0.0], [0.0, 0.0], [0.0, 0.0, 0.0]]
            harmonics.maxDeg = 2
            body.gravityModel = harmonics
        return body

    def reset(self, x0: np.ndarray) -> None:
        """
        Build the simulation anew: the chief at perigee, the deputy at ``x0`` from it.

        Parameters
        ----------
        x0 : ndarray, shape (6,)
            Relative state in the chief's Hill frame (m, m/s).

        """
        bsk = self._bsk
        sim = bsk.base.SimBaseClass()
        sim.CreateNewProcess('plant').addTask(sim.CreateNewTask('dynamics', self._step_ns))
        body = self._body()
        chief = chief_state(self.scenario)
        rd, vd = bsk.om.hill2rv(chief[:3], chief[3:], np.asarray(x0[:3], dtype=float),
                                np.asarray(x0[3:], dtype=float))
        craft = []
        for name, state in (('chief', chief), ('deputy', np.r_[rd, vd])):
            sc = bsk.spacecraft.Spacecraft()
            sc.ModelTag = name
            sc.gravField.setGravBodies(bsk.gravityEffector.GravBodyVector([body]))
            sc.hub.r_CN_NInit = [float(v) for v in state[:3]]
            sc.hub.v_CN_NInit = [float(v) for v in state[3:]]
            sim.AddModelToTask('dynamics', sc)
            craft.append(sc)
        sim.InitializeSimulation()
        # body and spacecraft are SWIG objects the simulation refers to: kept alive with it
        self._sim, self._body_ref, self._craft, self._k = sim, body, craft, 0
        self._states = [(sc.dynManager.getStateObject(sc.hub.nameOfHubPosition),
                         sc.dynManager.getStateObject(sc.hub.nameOfHubVelocity))
                        for sc in craft]

    def _rv(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        pos, vel = self._states[i]
        return (np.asarray(pos.getState(), dtype=float).ravel(),
                np.asarray(vel.getState(), dtype=float).ravel())

    def relative(self) -> np.ndarray:
        """
        Return the deputy's state relative to the chief, in the chief's Hill frame.

        Returns
        -------
        ndarray, shape (6,)
            ``rho`` (m) and its derivative in the rotating frame (m/s).

        """
        rho, rho_dot = self._bsk.om.rv2hill(*self._rv(0), *self._rv(1))
        return np.r_[rho, rho_dot]

    def advance(self, k: int, x: np.ndarray, b: np.ndarray, u: np.ndarray,
                w: np.ndarray | None) -> np.ndarray:
        """
        Apply the impulse ``HN^T (s * u)`` to the deputy, integrate one period, read back.

        Parameters
        ----------
        k : int
            Step; must be the plant's next.
        x : ndarray, shape (6,)
            ``x(k)`` (the plant's own state is the truth; unused).
        b : ndarray, shape (6, 3)
            The drawn ``B(k)``: its per-axis scales set the impulse.
        u : ndarray, shape (3,)
            Applied input, m/s.
        w : ndarray, shape (6,) or None
            Process noise, added to the relative state at the end of the period.

        Returns
        -------
        ndarray, shape (6,)

        """
        if self._sim is None or k != self._k:
            raise ConfigError('step', f'the Basilisk plant is at step {self._k}, not {k} '
                              '(reset it first)')
        om = self._bsk.om
        rc, vc = self._rv(0)
        rd, vd = self._rv(1)
        dv_hill = impulse_gains(self._nominal, b) * np.asarray(u, dtype=float)
        hn = np.asarray(om.hillFrame(rc, vc), dtype=float)
        self._states[1][1].setState((vd + hn.T @ dv_hill).tolist())
        self._sim.ConfigureStopTime((k + 1) * self._period_ns)
        self._sim.ExecuteSimulation()
        self._k = k + 1
        x_next = self.relative()
        if w is not None:
            x_next = x_next + w
            rc, vc = self._rv(0)
            rd, vd = om.hill2rv(rc, vc, x_next[:3], x_next[3:])
            self._states[1][0].setState(np.asarray(rd, dtype=float).tolist())
            self._states[1][1].setState(np.asarray(vd, dtype=float).tolist())
        return x_next

    def truth(self) -> InertialTruth | None:
        """Return the inertial states of chief and deputy now (None before a reset)."""
        if self._sim is None:
            return None
        return InertialTruth(self._k * self.scenario.period, np.r_[self._rv(0)],
                             np.r_[self._rv(1)])
