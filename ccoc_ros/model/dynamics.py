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
Discrete-time linear dynamics and the Clohessy-Wiltshire (CWH) relative-motion model.

State ordering for CWH is ``(x, y, z, xdot, ydot, zdot)`` in the chief's Hill frame: x radial,
y along-track, z cross-track; metres and metres per second. The input is a velocity change
(impulsive, m/s) or a constant acceleration over the period (zero-order hold, m/s^2).
"""

from __future__ import annotations

from dataclasses import dataclass
import enum

from ccoc_ros.errors import ConfigError, DimensionError
import numpy as np
from scipy.linalg import expm


class InputModel(enum.Enum):
    """How the CWH input enters the dynamics over one sampling period."""

    IMPULSIVE = 'impulsive'
    """Velocity impulse at the start of the period: ``B = Phi(T) [0; I]``; units m/s."""

    ZOH = 'zoh'
    """Constant acceleration held over the period: ``B = int_0^T Phi(s) ds [0; I]``; m/s^2."""


@dataclass(frozen=True)
class Orbit:
    """
    The chief's orbit: the circular one the CWH model linearises about, and what the world adds.

    The planner's CWH matrices use the mean motion of a circular orbit of radius ``radius``
    alone. ``eccentricity``, ``inclination`` and ``j2`` describe the orbit a plant that is not
    the model flies (:mod:`ccoc_ros.closed_loop.plant_basilisk`): ``radius`` is then its
    semi-major axis, the chief starts at perigee, and the orbit is inclined about the
    inertial x axis (the line of nodes); J2's pole is the inertial z axis.

    Parameters
    ----------
    mu : float
        Gravitational parameter, m^3/s^2.
    radius : float
        Orbital radius R0 (semi-major axis of an eccentric orbit), m.
    eccentricity : float
        In [0, 0.9); the perigee ``radius (1 - e)`` must clear ``equatorial_radius``.
    inclination : float
        Degrees, in [0, 180].
    j2 : float
        Second zonal harmonic of the central body, ``|J2| < 0.1`` (0: point mass).
    equatorial_radius : float
        Reference radius of ``j2``, m (needed, positive, when ``j2`` is not 0).

    """

    mu: float
    radius: float
    eccentricity: float = 0.0
    inclination: float = 0.0
    j2: float = 0.0
    equatorial_radius: float = 0.0

    def __post_init__(self) -> None:
        for name in ('mu', 'radius'):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ConfigError(f'dynamics.{name}',
                                  f'expected a positive finite number, got {value!r}')
        omega = self.mean_motion
        if not (np.isfinite(omega) and omega > 0):
            raise ConfigError('dynamics.radius', f'mu = {self.mu:g} and R0 = {self.radius:g} '
                              f'give a mean motion sqrt(mu / R0^3) of {omega:g} rad/s: the CWH '
                              'dynamics need a positive finite rate')
        checks = (('eccentricity', 0.0 <= self.eccentricity < 0.9, 'a number in [0, 0.9)'),
                  ('inclination', 0.0 <= self.inclination <= 180.0, 'degrees in [0, 180]'),
                  ('j2', abs(self.j2) < 0.1, 'a number with |J2| < 0.1'),
                  ('equatorial_radius', self.equatorial_radius >= 0.0, 'a length >= 0 m'))
        for name, ok, expected in checks:
            if not (np.isfinite(getattr(self, name)) and ok):
                raise ConfigError(f'dynamics.{name}',
                                  f'expected {expected}, got {getattr(self, name)!r}')
        if self.j2 != 0.0 and self.equatorial_radius <= 0.0:
            raise ConfigError('dynamics.equatorial_radius', 'missing; j2 needs the central '
                              "body's equatorial radius (m, positive)")
        if self.radius * (1.0 - self.eccentricity) <= self.equatorial_radius:
            raise ConfigError('dynamics.eccentricity', f'the perigee radius '
                              f'{self.radius * (1.0 - self.eccentricity):g} m is inside the '
                              f'central body (equatorial radius {self.equatorial_radius:g} m)')

    @property
    def circular(self) -> bool:
        """Tell whether the orbit is the model's: circular, point-mass gravity."""
        return self.eccentricity == 0.0 and self.j2 == 0.0

    @property
    def mean_motion(self) -> float:
        """Orbital rate ``omega = sqrt(mu / R0^3)``, rad/s (0 or inf outside float range)."""
        try:
            return float(np.sqrt(self.mu / self.radius ** 3))
        except ZeroDivisionError:       # R0^3 underflows to 0
            return float('inf')
        except OverflowError:           # R0^3 overflows
            return 0.0


def cwh_continuous(omega: float) -> tuple[np.ndarray, np.ndarray]:
    """
    Continuous-time CWH matrices.

    Parameters
    ----------
    omega : float
        Mean motion, rad/s.

    Returns
    -------
    A : ndarray, shape (6, 6)
        State matrix of ``xdot = A x + B a``.
    B : ndarray, shape (6, 3)
        Input matrix for an acceleration ``a`` in m/s^2.

    """
    a = np.zeros((6, 6))
    a[0:3, 3:6] = np.eye(3)
    a[3, 0] = 3.0 * omega ** 2
    a[3, 4] = 2.0 * omega
    a[4, 3] = -2.0 * omega
    a[5, 2] = -omega ** 2
    b = np.zeros((6, 3))
    b[3:6, :] = np.eye(3)
    return a, b


def cwh_transition(omega: float, t: float) -> np.ndarray:
    """
    Closed-form CWH state-transition matrix ``Phi(t) = expm(A t)``.

    Parameters
    ----------
    omega : float
        Mean motion, rad/s.
    t : float
        Elapsed time, s.

    Returns
    -------
    ndarray, shape (6, 6)

    """
    nt = omega * t
    s, c = np.sin(nt), np.cos(nt)
    n = omega
    return np.array([
        [4 - 3 * c, 0, 0, s / n, 2 * (1 - c) / n, 0],
        [6 * (s - nt), 1, 0, -2 * (1 - c) / n, (4 * s - 3 * nt) / n, 0],
        [0, 0, c, 0, 0, s / n],
        [3 * n * s, 0, 0, c, 2 * s, 0],
        [-6 * n * (1 - c), 0, 0, -2 * s, 4 * c - 3, 0],
        [0, 0, -n * s, 0, 0, c],
    ])


def cwh_discrete(omega: float, period: float,
                 input_model: InputModel = InputModel.IMPULSIVE) -> tuple[np.ndarray, np.ndarray]:
    """
    Discretise CWH over one sampling period.

    Parameters
    ----------
    omega : float
        Mean motion, rad/s.
    period : float
        Sampling period T, s.
    input_model : InputModel
        Impulsive velocity change (the paper's) or zero-order-hold acceleration.

    Returns
    -------
    A : ndarray, shape (6, 6)
        ``Phi(T)``.
    B : ndarray, shape (6, 3)
        Nominal control matrix.

    """
    if not np.isfinite(period) or period <= 0:
        raise ConfigError(
            'dynamics.period',
            f'expected a positive finite number of seconds, got {period!r}')
    if not (np.isfinite(omega) and omega > 0 and np.isfinite(omega * period)):
        raise ConfigError('dynamics', f'mean motion {omega:g} rad/s over a period of {period:g} s '
                          'is not a finite positive angle')
    phi = cwh_transition(omega, period)
    if input_model is InputModel.IMPULSIVE:
        return phi, phi[:, 3:6].copy()
    ac, bc = cwh_continuous(omega)
    aug = np.zeros((9, 9))
    aug[:6, :6] = ac
    aug[:6, 6:] = bc
    big = expm(aug * period)
    return phi, big[:6, 6:].copy()


def transition_products(a_seq: np.ndarray) -> np.ndarray:
    """
    All products ``Phi(k, j) = A(k-1) ... A(j)`` of a time-varying sequence.

    Parameters
    ----------
    a_seq : ndarray, shape (N, n, n)
        ``A(0), ..., A(N-1)``.

    Returns
    -------
    ndarray, shape (N + 1, N + 1, n, n)
        ``phi[k, j]`` for ``0 <= j <= k <= N`` (identity for ``j == k``); zero for ``j > k``.

    """
    a_seq = np.asarray(a_seq, dtype=float)
    if a_seq.ndim != 3 or a_seq.shape[1] != a_seq.shape[2]:
        raise DimensionError('dynamics.A', f'expected shape (N, n, n), got {a_seq.shape}')
    horizon, n, _ = a_seq.shape
    phi = np.zeros((horizon + 1, horizon + 1, n, n))
    with np.errstate(over='ignore', invalid='ignore'):   # overflow is checked by the callers
        for j in range(horizon + 1):
            phi[j, j] = np.eye(n)
            for k in range(j + 1, horizon + 1):
                phi[k, j] = a_seq[k - 1] @ phi[k - 1, j]
    return phi


def growth(a_seq: np.ndarray, limit: float) -> float:
    """
    Largest entry of the state-transition products ``Phi(k, j)`` over the horizon.

    Exact for time-invariant dynamics (the powers of ``A``, one product per step); for
    time-varying ones, the products from step 0 only. Stops as soon as ``limit`` is passed.

    Parameters
    ----------
    a_seq : ndarray, shape (N, n, n)
        ``A(0), ..., A(N-1)``.
    limit : float
        Value beyond which the exact maximum is not needed.

    Returns
    -------
    float
        ``max |Phi(k, j)|`` (``inf`` on overflow, or the first value above ``limit``).

    """
    a_seq = np.asarray(a_seq, dtype=float)
    prod = np.eye(a_seq.shape[1])
    largest = 1.0
    with np.errstate(over='ignore', invalid='ignore'):
        for k in range(a_seq.shape[0]):
            prod = a_seq[k] @ prod
            value = float(np.max(np.abs(prod))) if prod.size else 0.0
            if not value <= limit:      # also nan
                return float('inf') if not np.isfinite(value) else value
            largest = max(largest, value)
    return largest
