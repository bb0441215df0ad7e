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
Exact first and second moments of every half-space function ``g_ki = G_ki x(k)``.

With ``x(k) = Phi(k,0) x0 + sum_{j<k} Phi(k,j+1) (B(j) u(j) + w(j))`` and the affine random
model of :mod:`ccoc_ros.model.random_model`,

    g_ki = e_x0[i] x0 + e_u[i] U + sum_{j<k} (xi_j - E xi_j)^T W[i, j] u(j) + noise,

so the mean is affine in ``(x0, U)`` and, steps being independent, the standard deviation is
``|| [F_i U ; c_i] ||_2`` with ``F_i`` stacking ``Cov(xi_j)^{1/2} W[i, j]`` (the paper's eq. for
the std) and ``c_i^2`` the process-noise variance. Everything here is computed once per
scenario and reused by every solve and every Monte Carlo run.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from ccoc_ros.errors import ConfigError
from ccoc_ros.model.dynamics import transition_products
from ccoc_ros.model.problem import Scenario
from ccoc_ros.model.random_model import psd_factor
import numpy as np
import scipy.sparse as sp

# Largest entry the moment maps may have: their squares (variances) stay far from overflow.
MAGNITUDE_LIMIT = 1e100


def estimated_bytes(horizon: int, n: int, m: int, p: int, halfspaces: int) -> int:
    """
    Size of the arrays a scenario of these dimensions needs: moment maps and random model.

    Dominated by the std factor ``f`` (``M x N p x N m``) and the transition products
    (``(N + 1)^2 n^2``); exact Python integers, so absurd sizes do not overflow.

    Parameters
    ----------
    horizon : int
        N.
    n, m, p : int
        State, input and random-coordinate dimensions.
    halfspaces : int
        M, over the whole horizon.

    Returns
    -------
    int
        Bytes (float64).

    """
    big_n, big_m = int(horizon), int(halfspaces)
    floats = ((big_n + 1) ** 2 * n * n                 # transition products
              + big_m * big_n * p * big_n * m          # f
              + big_m * big_n * (p * m + m + n) + big_m * n   # w, e_u, noise_map, e_x0
              + big_n * (p * n * m + p * p + p + 2 * n * m + n * n))   # model, A, B
    return 8 * floats


@dataclass(frozen=True)
class Moments:
    """
    Moment maps of all ``M`` half-spaces of a scenario.

    Attributes
    ----------
    step : ndarray, shape (M,)
        Time step ``k`` (1-based, relative to the scenario) of each half-space.
    row : ndarray, shape (M,)
        Index ``i`` of the half-space within its step's polytope.
    h : ndarray, shape (M,)
        Right-hand sides.
    e_x0 : ndarray, shape (M, n)
        ``G_ki Phi(k, 0)``.
    e_u : ndarray, shape (M, N m)
        Mean sensitivity to the stacked input ``U = (u(0), ..., u(N-1))``.
    w : ndarray, shape (M, N, p, m)
        Random sensitivity ``W[i, j]`` (zero for ``j >= k``).
    f : ndarray, shape (M, N p, N m)
        Std factor: ``Std[g_i]^2 = ||f[i] U||^2 + c[i]^2``.
    c : ndarray, shape (M,)
        Standard deviation due to process noise alone (input independent).
    noise_map : ndarray, shape (M, N, n)
        ``G_ki Phi(k, j+1)`` for the process noise ``w(j)`` (zero for ``j >= k``).

    """

    step: np.ndarray
    row: np.ndarray
    h: np.ndarray
    e_x0: np.ndarray
    e_u: np.ndarray
    w: np.ndarray
    f: np.ndarray
    c: np.ndarray
    noise_map: np.ndarray

    @classmethod
    def of(cls, scenario: Scenario) -> 'Moments':
        """Compute the moment maps of a scenario."""
        horizon, n, m = scenario.horizon, scenario.n, scenario.m
        p = scenario.model.dims[2]
        phi = transition_products(scenario.a)
        b_mean = scenario.model.mean_matrix()
        basis = scenario.model.basis
        factors = np.stack([psd_factor(c) for c in scenario.model.cov])  # (N, p, p)
        steps, rows, hs, gs = [], [], [], []
        for k in range(1, horizon + 1):
            q = scenario.g[k - 1].shape[0]
            steps += [k] * q
            rows += list(range(q))
            hs.append(scenario.h[k - 1])
            gs.append(scenario.g[k - 1])
        big_m = len(steps)
        step = np.array(steps, dtype=int)
        g_all = np.concatenate(gs, axis=0) if gs else np.zeros((0, n))
        e_x0 = np.zeros((big_m, n))
        e_u = np.zeros((big_m, horizon, m))
        w = np.zeros((big_m, horizon, p, m))
        f = np.zeros((big_m, horizon, p, horizon, m))
        noise_map = np.zeros((big_m, horizon, n))
        with np.errstate(over='ignore', invalid='ignore'):   # overflow is refused below
            for i in range(big_m):
                k = step[i]
                gi = g_all[i]
                e_x0[i] = gi @ phi[k, 0]
                for j in range(k):
                    gphi = gi @ phi[k, j + 1]  # (n,)
                    noise_map[i, j] = gphi
                    e_u[i, j] = gphi @ b_mean[j]
                    w[i, j] = np.einsum('n,lnm->lm', gphi, basis[j])
                    f[i, j, :, j, :] = factors[j] @ w[i, j]
        with np.errstate(over='ignore', invalid='ignore'):
            if scenario.noise_cov is None:
                c = np.zeros(big_m)
            else:
                c = np.sqrt(np.maximum(np.einsum('ijn,jnq,ijq->i', noise_map, scenario.noise_cov,
                                                 noise_map), 0.0))
            largest = max((float(np.max(np.abs(x))) for x in (e_x0, e_u, f, c, noise_map)
                           if x.size), default=0.0)
        if not largest <= MAGNITUDE_LIMIT:
            raise ConfigError('scenario', f'the moment maps reach {largest:g} (G Phi(k, j) B(j) '
                              f'and its spread; the limit is {MAGNITUDE_LIMIT:g}): the dynamics '
                              'blow up over the horizon, or the units are extreme')
        return cls(step, np.array(rows, dtype=int),
                   np.concatenate(hs) if hs else np.zeros(0), e_x0,
                   e_u.reshape(big_m, horizon * m), w, f.reshape(big_m, horizon * p, horizon * m),
                   c, noise_map)

    @property
    def size(self) -> int:
        """Count the half-spaces (M)."""
        return int(self.h.shape[0])

    def mean(self, u: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """
        ``E[g_i]`` for every half-space.

        Parameters
        ----------
        u : ndarray, shape (N, m) or (N m,)
            Plan, one row per step (input units, m/s for impulses).
        x0 : ndarray, shape (n,)
            Initial state (default: the scenario's).

        Returns
        -------
        ndarray, shape (M,)

        """
        return self.e_x0 @ np.asarray(x0, float) + self.e_u @ np.ravel(u)

    def std(self, u: np.ndarray) -> np.ndarray:
        """
        ``Std[g_i]`` for every half-space (exact, from the moments).

        Parameters
        ----------
        u : ndarray, shape (N, m) or (N m,)
            Plan, one row per step (input units, m/s for impulses).

        Returns
        -------
        ndarray, shape (M,)

        """
        fu = (self._f_rows @ np.ravel(u)).reshape(self.f.shape[:2])
        return np.sqrt(np.einsum('ij,ij->i', fu, fu) + self.c ** 2)

    @cached_property
    def _f_rows(self) -> sp.csr_matrix:
        """``f`` stacked (M N p, N m) and stored sparse: a half-space reads only its own steps."""
        return sp.csr_matrix(self.f.reshape(-1, self.f.shape[2]))

    def sample_map(self, u: np.ndarray) -> np.ndarray:
        """
        Coefficients of the centred multipliers in every ``g_i`` under a plan.

        Parameters
        ----------
        u : ndarray, shape (N, m) or (N m,)
            Plan, as in :meth:`std`.

        Returns
        -------
        ndarray, shape (N p, M)
            ``g_i = E[g_i] + sum_c xi_c q[c, i]`` (plus the process noise's part).

        """
        u = np.asarray(u, float).reshape(self.w.shape[1], self.w.shape[3])
        return np.einsum('ijlm,jm->jli', self.w, u).reshape(-1, self.size)

    def realised(self, u: np.ndarray, x0: np.ndarray, xi_centered: np.ndarray,
                 noise: np.ndarray | None = None) -> np.ndarray:
        """
        Values of every ``g_i`` for sampled randomness (vectorised).

        Parameters
        ----------
        u : ndarray, shape (N, m)
            Plan, one row per step (input units, m/s for impulses).
        x0 : ndarray, shape (n,)
            Initial state (default: the scenario's).
        xi_centered : ndarray, shape (S, N, p)
            Draws of ``xi_j - E xi_j``.
        noise : ndarray, shape (S, N, n), optional
            Draws of the process noise.

        Returns
        -------
        ndarray, shape (S, M)

        """
        s = xi_centered.shape[0]
        out = xi_centered.reshape(s, -1) @ self.sample_map(u)
        out += self.mean(u, x0)
        if noise is not None:
            out += noise.reshape(s, -1) @ self.noise_map.reshape(self.size, -1).T
        return out

    def scenario_rows(self, xi_centered: np.ndarray) -> np.ndarray:
        """
        Coefficients of ``U`` in every sampled ``g_i`` (for the scenario approach).

        Parameters
        ----------
        xi_centered : ndarray, shape (S, N, p)
            Draws of ``xi_j - E xi_j``.

        Returns
        -------
        ndarray, shape (S, M, N m)
            ``g_i^{(s)} = e_x0[i] x0 + rows[s, i] @ U (+ noise)``.

        """
        s = xi_centered.shape[0]
        rows = np.einsum('sjl,ijlm->sijm', xi_centered, self.w).reshape(s, self.size, -1)
        return rows + self.e_u[None]
