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
The chance-constrained problem: dynamics, random model, input set, target sets, risk and cost.

A :class:`Scenario` is the validated, immutable statement of the paper's problem (eq. for the
joint chance constraint over time-varying polytopes). :meth:`Scenario.tail` gives the problem
over the remaining horizon from a later step, which the receding-horizon planner re-solves.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import enum
import hashlib

from ccoc_ros.bounds import get_bound, TailBound
from ccoc_ros.errors import ConfigError, DimensionError
from ccoc_ros.model.dynamics import InputModel, Orbit
from ccoc_ros.model.random_model import psd_factor, RandomControlMatrix
import numpy as np


class Cost(enum.Enum):
    """Objective over the stacked inputs ``U``."""

    QUADRATIC = 'quadratic'
    """``U^T U`` (the paper's)."""

    FUEL_L1 = 'fuel_l1'
    """``sum_k ||u(k)||_1``."""

    FUEL_L2 = 'fuel_l2'
    """``sum_k ||u(k)||_2``."""


class InputSetKind(enum.Enum):
    """Shape of the admissible input set of one step."""

    BOX = 'box'
    """Per-axis bounds ``lower <= u(k) <= upper``."""

    NORM = 'norm'
    """``||u(k)||_order <= bound``."""


def plan_cost(cost: Cost, u: np.ndarray) -> float:
    """
    Value of a cost for a plan.

    Parameters
    ----------
    cost : Cost
        Objective kind.
    u : ndarray, shape (N, m)
        Plan, one row per step (input units, m/s for impulses).

    """
    if cost is Cost.QUADRATIC:
        return float(np.sum(u * u))
    if cost is Cost.FUEL_L1:
        return float(np.sum(np.abs(u)))
    return float(np.sum(np.linalg.norm(u, axis=1)))


@dataclass(frozen=True)
class InputSet:
    """
    Admissible input set ``U`` of every step.

    Parameters
    ----------
    kind : InputSetKind
    lower, upper : ndarray, shape (m,)
        Box bounds (``kind == BOX``), in input units (m/s for impulses).
    bound : float
        Norm bound (``kind == NORM``).
    order : float
        Norm order for ``NORM``: 1, 2 or ``inf``.

    """

    kind: InputSetKind
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    bound: float = 0.0
    order: float = 2.0

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """
        Return the bounds ``(lower, upper)`` of a box set.

        Returns
        -------
        lower, upper : ndarray, shape (m,)

        Raises
        ------
        ConfigError
            When the set is not a box with both bounds.

        """
        if self.kind is not InputSetKind.BOX or self.lower is None or self.upper is None:
            raise ConfigError('inputs', f'a {self.kind.value} input set has no box bounds')
        return self.lower, self.upper

    def project(self, u: np.ndarray) -> np.ndarray:
        """
        Nearest admissible input (saturation).

        Parameters
        ----------
        u : ndarray, shape (m,)
            Plan, one row per step (input units, m/s for impulses).

        Returns
        -------
        ndarray, shape (m,)

        """
        u = np.asarray(u, dtype=float)
        if self.kind is InputSetKind.BOX:
            return np.clip(u, self.lower, self.upper)
        norm = np.linalg.norm(u, self.order)
        if norm <= self.bound:
            return u.copy()
        if self.order == 2:
            return u * (self.bound / norm)
        if self.order == np.inf:
            return np.clip(u, -self.bound, self.bound)
        return _project_l1(u, self.bound)

    def contains(self, u: np.ndarray, tol: float = 1e-9) -> bool:
        """Tell whether ``u`` (shape (m,)) is admissible up to ``tol``."""
        u = np.asarray(u, dtype=float)
        if not np.all(np.isfinite(u)):
            return False
        if self.kind is InputSetKind.BOX:
            lower, upper = self.box()
            return bool(np.all(u >= lower - tol) and np.all(u <= upper + tol))
        return bool(np.linalg.norm(u, self.order) <= self.bound + tol)


def _project_l1(u: np.ndarray, radius: float) -> np.ndarray:
    """Euclidean projection onto the l1 ball (Duchi et al. 2008)."""
    a = np.sort(np.abs(u))[::-1]
    cums = np.cumsum(a)
    idx = np.nonzero(a * np.arange(1, a.size + 1) > cums - radius)[0][-1]
    theta = (cums[idx] - radius) / (idx + 1.0)
    return np.sign(u) * np.maximum(np.abs(u) - theta, 0.0)


@dataclass(frozen=True)
class AcsOptions:
    """
    Alternate convex search settings.

    Parameters
    ----------
    tolerance : float
        Stop when ``||U - U_prev||_2 <= tolerance`` (the paper: 1e-5 gamma, 1e-6 beta).
    max_iterations : int
        Iteration limit; reaching it is reported as a failure status.
    cost_tolerance : float
        The improved allocation stops when a round lowers the cost, or promises to lower it,
        by less than this fraction.

    """

    tolerance: float = 1e-6
    max_iterations: int = 100
    cost_tolerance: float = 1e-3


@dataclass(frozen=True)
class Scenario:
    """
    A fully specified chance-constrained control problem.

    Parameters
    ----------
    name : str
    a : ndarray, shape (N, n, n)
        State matrices ``A(k)``.
    model : RandomControlMatrix
        Random ``B(k)`` for the same N steps.
    x0 : ndarray, shape (n,)
        Initial state.
    inputs : InputSet
        The open-loop plan.
    g : tuple of ndarray
        ``g[k-1]`` has shape (q_k, n): half-space normals of the target set at step ``k``.
    h : tuple of ndarray
        ``h[k-1]`` has shape (q_k,).
    alpha : float
        Joint violation probability allowed.
    bound : TailBound
        Tail bound turning a std into a risk.
    cost : Cost
        Objective kind.
    noise_cov : ndarray, shape (N, n, n), optional
        Covariance of additive Gaussian process noise ``w(k)``; None for none.
    acs : AcsOptions
    delta : float
        Confidence parameter of the scenario approach.
    period : float
        Sampling period, s (for the nodes and reports).
    step_offset : int
        Index of the first step in the original scenario (non-zero after :meth:`tail`).
    orbit : Orbit, optional
        The chief's orbit of a ``cwh`` scenario (None for ``linear`` dynamics): what a plant
        other than the model flies (the planner uses ``a`` and ``model`` only).
    input_model : InputModel, optional
        How the input enters a ``cwh`` scenario (impulsive or zero-order hold).

    """

    name: str
    a: np.ndarray
    model: RandomControlMatrix
    x0: np.ndarray
    inputs: InputSet
    g: tuple[np.ndarray, ...]
    h: tuple[np.ndarray, ...]
    alpha: float = 0.15
    bound: TailBound = field(default_factory=lambda: get_bound('vp'))
    cost: Cost = Cost.QUADRATIC
    noise_cov: np.ndarray | None = None
    acs: AcsOptions = field(default_factory=AcsOptions)
    delta: float = 1e-8
    period: float = 60.0
    step_offset: int = 0
    orbit: Orbit | None = None
    input_model: InputModel | None = None

    def __post_init__(self) -> None:
        a = np.asarray(self.a, dtype=float)
        horizon = a.shape[0] if a.ndim == 3 else 0
        if a.ndim != 3 or a.shape[1] != a.shape[2] or horizon < 1:
            raise DimensionError('dynamics.A',
                                 f'expected shape (N, n, n) with N >= 1, got {a.shape}')
        n = a.shape[1]
        mn, mm, _ = self.model.dims
        if self.model.horizon != horizon or mn != n:
            raise DimensionError('random_model', f'model is for N={self.model.horizon}, n={mn}; '
                                 f'dynamics have N={horizon}, n={n}')
        x0 = np.asarray(self.x0, dtype=float)
        if x0.shape != (n,) or not np.all(np.isfinite(x0)):
            raise DimensionError('initial_state', f'expected {n} finite numbers, got {self.x0!r}')
        if len(self.g) != horizon or len(self.h) != horizon:
            raise DimensionError('targets', f'expected target sets for steps 1..{horizon}')
        for k, (gk, hk) in enumerate(zip(self.g, self.h), start=1):
            if gk.ndim != 2 or gk.shape[1] != n or hk.shape != (gk.shape[0],):
                raise DimensionError(f'targets[step {k}]', f'G must be (q, {n}) and h (q,); '
                                     f'got {gk.shape} and {hk.shape}')
        if self.inputs.kind is InputSetKind.BOX and any(
                b.shape != (mm,) for b in self.inputs.box()):
            raise DimensionError('inputs', f'box bounds must have {mm} entries')
        if self.noise_cov is not None and self.noise_cov.shape != (horizon, n, n):
            raise DimensionError(
                'process_noise.covariance',
                f'expected ({horizon}, {n}, {n}) or ({n}, {n})')
        self.bound.check_alpha(self.alpha)
        object.__setattr__(self, 'a', a)
        object.__setattr__(self, 'x0', x0)

    @property
    def horizon(self) -> int:
        """Count the steps (N)."""
        return int(self.a.shape[0])

    @property
    def n(self) -> int:
        """State dimension."""
        return int(self.a.shape[1])

    @property
    def m(self) -> int:
        """Input dimension."""
        return self.model.dims[1]

    @property
    def num_halfspaces(self) -> int:
        """Total number of half-spaces over the horizon (32 in the paper)."""
        return int(sum(gk.shape[0] for gk in self.g))

    def mean_trajectory(self, u: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        """
        Compute the expected states under a plan, ``E[x(k)]`` for ``k = 0 .. N``.

        Parameters
        ----------
        u : ndarray, shape (N, m)
            Plan, one row per step (input units, m/s for impulses).
        x0 : ndarray, shape (n,), optional
            Initial state (default: the scenario's).

        Returns
        -------
        ndarray, shape (N + 1, n)

        """
        b_mean = self.model.mean_matrix()
        x = np.empty((self.horizon + 1, self.n))
        x[0] = self.x0 if x0 is None else x0
        for k in range(self.horizon):
            x[k + 1] = self.a[k] @ x[k] + b_mean[k] @ u[k]
        return x

    def sample_noise(self, rng: np.random.Generator, count: int) -> np.ndarray | None:
        """
        Draw the additive process noise of every step (None without noise).

        Parameters
        ----------
        rng : numpy Generator
            Source of the draws.
        count : int
            Number of draws.

        Returns
        -------
        ndarray, shape (count, N, n) or None

        """
        if self.noise_cov is None:
            return None
        out = np.empty((count, self.horizon, self.n))
        for k, cov in enumerate(self.noise_cov):
            out[:, k] = rng.standard_normal((count, self.n)) @ psd_factor(cov)
        return out

    def inputs_project(self, u: np.ndarray) -> np.ndarray:
        """
        Project every step of a plan onto the admissible set (removes solver round-off).

        Parameters
        ----------
        u : ndarray, shape (N, m)
            Plan, one row per step (input units, m/s for impulses).

        """
        return np.stack([self.inputs.project(uk) for uk in np.asarray(u, dtype=float)])

    def tail(self, start: int, alpha: float | None = None) -> 'Scenario':
        """
        Restrict the problem to steps ``start .. N-1`` (targets ``start+1 .. N``).

        Parameters
        ----------
        start : int
            Number of steps already flown, ``0 <= start < N``.
        alpha : float, optional
            Risk budget for the remaining steps (default: unchanged).

        """
        if not 0 <= start < self.horizon:
            raise ConfigError('start', f'expected 0 <= start < {self.horizon}, got {start}')
        if start == 0 and alpha is None:
            return self
        return replace(
            self, a=self.a[start:], model=self.model.tail(start), g=self.g[start:],
            h=self.h[start:], alpha=self.alpha if alpha is None else alpha,
            noise_cov=None if self.noise_cov is None else self.noise_cov[start:],
            step_offset=self.step_offset + start)

    def fingerprint(self) -> str:
        """Content hash of everything the compiled problem depends on (not x0 or alpha)."""
        digest = hashlib.sha256()
        empty = np.zeros(0)
        arrays = [self.a, self.model.offset, self.model.basis, self.model.mean, self.model.cov,
                  *self.g, *self.h,
                  self.noise_cov if self.noise_cov is not None else empty,
                  self.inputs.lower if self.inputs.lower is not None else empty,
                  self.inputs.upper if self.inputs.upper is not None else empty]
        for arr in arrays:
            digest.update(np.ascontiguousarray(arr, dtype=float).tobytes())
            digest.update(str(np.shape(arr)).encode())
        digest.update(repr((self.inputs.kind, self.inputs.bound, self.inputs.order, self.cost,
                            [len(x) for x in self.h])).encode())
        return digest.hexdigest()
