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
Independent references for the plants: nonlinear relative motion and two-body (+ J2) orbits.

Written from the equations, sharing no code with ``ccoc_ros.plants`` or Basilisk:

- :func:`hill_nonlinear`: the exact relative equations of motion of a deputy about a chief on
  a circular orbit, in the chief's rotating Hill frame, with the gravity difference written
  so that nothing cancels (``1 - (R/r)^3`` through ``expm1``/``log1p``): accurate to about
  1e-12 m at GEO, where inertial coordinates round to 7.5e-9 m.
- :func:`inertial_pair`: chief and deputy as two point masses (with J2 about the inertial z
  axis) integrated in inertial coordinates, read in the chief's Hill frame by
  :func:`to_hill`, for eccentric and J2 orbits.

Both integrate with SciPy's DOP853 at tight tolerances and apply each step's impulse in the
chief's Hill frame at the start of the period.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp


def hill_nonlinear(mu: float, radius: float, x0: np.ndarray, dvs: np.ndarray,
                   period: float) -> np.ndarray:
    """
    Fly impulses ``dvs`` (K, 3) every ``period`` s from ``x0``; return the K + 1 states.

    Circular chief of radius ``radius``; states in the rotating Hill frame (m, m/s).
    """
    n2 = mu / radius ** 3
    n = np.sqrt(n2)

    def rhs(_t: float, s: np.ndarray) -> np.ndarray:
        x, y, z, vx, vy, vz = s
        q = (2.0 * x * radius + x * x + y * y + z * z) / radius ** 2     # r^2 / R^2 - 1
        cube = np.exp(-1.5 * np.log1p(q))                                # (R / r)^3
        gap = -np.expm1(-1.5 * np.log1p(q))                              # 1 - (R / r)^3
        # n^2 (R + x) - mu (R + x) / r^3 = n^2 (R + x) (1 - (R/r)^3)
        ax = 2 * n * vy + n2 * (radius + x) * gap
        ay = -2 * n * vx + n2 * y * gap
        az = -n2 * z * cube
        return np.array([vx, vy, vz, ax, ay, az])

    states = [np.asarray(x0, dtype=float).copy()]
    s = states[0].copy()
    for dv in dvs:
        s = s.copy()
        s[3:] += dv
        sol = solve_ivp(rhs, (0.0, period), s, method='DOP853', rtol=1e-13, atol=1e-16)
        s = sol.y[:, -1]
        states.append(s.copy())
    return np.array(states)


def to_hill(chief: np.ndarray, deputy: np.ndarray) -> np.ndarray:
    """Deputy relative to chief in the chief's Hill frame: rho and its rotating-frame rate."""
    r, v = chief[:3], chief[3:]
    h = np.cross(r, v)
    x_hat = r / np.linalg.norm(r)
    z_hat = h / np.linalg.norm(h)
    y_hat = np.cross(z_hat, x_hat)
    dcm = np.array([x_hat, y_hat, z_hat])
    omega = np.array([0.0, 0.0, np.linalg.norm(h) / np.dot(r, r)])
    rho = dcm @ (deputy[:3] - r)
    rho_dot = dcm @ (deputy[3:] - v) - np.cross(omega, rho)
    return np.r_[rho, rho_dot]


def from_hill(chief: np.ndarray, rel: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_hill`: the deputy's inertial state."""
    r, v = chief[:3], chief[3:]
    h = np.cross(r, v)
    x_hat = r / np.linalg.norm(r)
    z_hat = h / np.linalg.norm(h)
    dcm = np.array([x_hat, np.cross(z_hat, x_hat), z_hat])
    omega = np.array([0.0, 0.0, np.linalg.norm(h) / np.dot(r, r)])
    rho, rho_dot = rel[:3], rel[3:]
    return np.r_[r + dcm.T @ rho, v + dcm.T @ (rho_dot + np.cross(omega, rho))]


def _accel(mu: float, j2: float, re: float, r: np.ndarray) -> np.ndarray:
    d = np.linalg.norm(r)
    a = -mu * r / d ** 3
    if j2:
        z2 = (r[2] / d) ** 2
        k = -1.5 * j2 * mu * re ** 2 / d ** 5
        a = a + k * np.array([r[0] * (1 - 5 * z2), r[1] * (1 - 5 * z2), r[2] * (3 - 5 * z2)])
    return a


def inertial_pair(mu: float, j2: float, re: float, chief0: np.ndarray, rel0: np.ndarray,
                  dvs: np.ndarray, period: float) -> np.ndarray:
    """Fly chief and deputy in inertial coordinates; return the K + 1 Hill-frame states."""
    def rhs(_t: float, s: np.ndarray) -> np.ndarray:
        return np.r_[s[3:6], _accel(mu, j2, re, s[:3]), s[9:12], _accel(mu, j2, re, s[6:9])]

    chief, deputy = np.asarray(chief0, float), from_hill(np.asarray(chief0, float), rel0)
    out = [to_hill(chief, deputy)]
    for dv in dvs:
        c = chief[:3], chief[3:]
        dcm = np.array([c[0] / np.linalg.norm(c[0]),
                        np.cross(np.cross(*c) / np.linalg.norm(np.cross(*c)),
                                 c[0] / np.linalg.norm(c[0])),
                        np.cross(*c) / np.linalg.norm(np.cross(*c))])
        deputy = deputy.copy()
        deputy[3:] += dcm.T @ dv
        sol = solve_ivp(rhs, (0.0, period), np.r_[chief, deputy], method='DOP853', rtol=1e-13,
                        atol=1e-9)
        chief, deputy = sol.y[:6, -1], sol.y[6:, -1]
        out.append(to_hill(chief, deputy))
    return np.array(out)


def energy_and_momentum(mu: float, j2: float, re: float, state: np.ndarray) -> tuple[float, float]:
    """Specific energy (with the J2 potential) and the z component of angular momentum."""
    r, v = state[:3], state[3:]
    d = np.linalg.norm(r)
    potential = -mu / d
    if j2:
        potential += mu * j2 * re ** 2 * (3 * (r[2] / d) ** 2 - 1) / (2 * d ** 3)
    return 0.5 * float(v @ v) + potential, float(np.cross(r, v)[2])
