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
How much cheaper any plan could be at a joint violation level: the sample-average optimum.

An independent yardstick for the ``sampled`` method, which shapes its plans with one surrogate
family: a general NLP solver (scipy's SLSQP) minimises the quadratic cost over the input box
subject to the *empirical* joint violation probability on draws of the model's own sampler
(scipy.stats, not the bins the sampled method draws with), smoothed so that it has a gradient.
Nothing of the surrogate, the Newton phases or the search is used: only the moment maps that
propagate a plan (:meth:`~ccoc_ros.model.moments.Moments.realised`, which the Monte Carlo
checks use too).

A draw's worst half-space, in units of its std at the start plan, is
``g(U) = max_i (G_i x(U) - h_i) / s_i`` (linear in ``U`` for each draw); the draw violates when
``g > 0``, and the smoothed probability is the mean of ``Phi(g / width)``. The plan SLSQP
returns is judged by the exact count (:attr:`SampleOptimum.violation`), and a fresh Monte Carlo
should judge it again: the optimum of a sample average is optimistic on the draws it saw.

This is a local optimum from the start given (the problem is not convex), not a bound: it says
how far the cost moves with the level and how close a plan is to the best the draws admit
near it, not that no cheaper plan exists.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from ccoc_ros.errors import ConfigError
from ccoc_ros.model.moments import Moments
from ccoc_ros.model.problem import Cost, InputSetKind, Scenario
from ccoc_ros.validation import integer
import numpy as np
from scipy.optimize import Bounds, minimize
from scipy.special import ndtr

#: Smoothing width of the violation indicator, in stds of each half-space.
WIDTH = 0.05
#: Floats of the linear maps at most (one (N m, M, S) array: 1.2 GB).
MAX_FLOATS = 150_000_000
#: Half-width of the trust box around the start, as a share of its largest impulse.
TRUST = 0.25
#: Relative first-order residual below which a plan counts as a local optimum (the gradient of
#: a sample average is rough: 0.002-0.04 at the optima of 3000-20 000 draws).
STATIONARY = 5e-2
#: Relative excess of the smoothed share over the level still counted as feasible.
FEASIBLE = 1e-4
#: SLSQP runs again from its own plan at most this many times.
RESTARTS = 2
#: SLSQP iterations a run (the optima of the bench take 20-60; a run stuck on the flat share
#: would spend minutes).
MAX_ITERATIONS = 120


@dataclass(frozen=True)
class SampleOptimum:
    """
    A local optimum of the cost under the empirical joint violation level.

    Attributes
    ----------
    inputs : ndarray, shape (N, m)
        The plan, m/s.
    cost : float
        Its quadratic cost, (m/s)^2.
    violation : float
        Share of the draws under which it leaves some half-space (the exact count).
    smoothed : float
        The smoothed share the solver held at most ``level``.
    level : float
        Level asked.
    samples : int
        Draws.
    converged : bool
        Judged here, not by SLSQP's status: the smoothed share within :data:`FEASIBLE` of
        ``level``, the
        first-order residual at most :data:`STATIONARY` and the plan off the trust box.
    residual : float
        ``||grad cost + mu grad share|| / ||grad cost||`` at the best ``mu >= 0``, on the
        coordinates no input bound holds.
    message : str
        SLSQP's message.

    """

    inputs: np.ndarray
    cost: float
    violation: float
    smoothed: float
    level: float
    samples: int
    converged: bool
    residual: float
    message: str


class EmpiricalViolation:
    """
    The empirical joint violation of plans on one set of draws, exact and smoothed.

    Parameters
    ----------
    scenario : Scenario
        The problem (quadratic cost, box inputs, no process noise).
    start : ndarray, shape (N, m)
        Plan whose stds scale the half-spaces.
    samples : int
        Draws of the model's own sampler.
    seed : int
        Seed of the draws.
    x0 : ndarray, shape (n,), optional
        Initial state (default: the scenario's).
    width : float
        Smoothing width, in stds.
    moments : Moments, optional
        Precomputed moment maps.

    Raises
    ------
    ConfigError
        A problem this yardstick does not handle, or too many draws for its memory.

    """

    def __init__(self, scenario: Scenario, start: np.ndarray, *, samples: int, seed: int,
                 x0: np.ndarray | None = None, width: float = WIDTH,
                 moments: Moments | None = None) -> None:
        if scenario.cost is not Cost.QUADRATIC or scenario.inputs.kind is not InputSetKind.BOX:
            raise ConfigError('scenario', 'the sample-average optimum needs the quadratic cost '
                              f'and box inputs, got {scenario.cost.value} cost and '
                              f'{scenario.inputs.kind.value} inputs')
        if scenario.noise_cov is not None:
            raise ConfigError('scenario', 'the sample-average optimum takes no process noise')
        if not width > 0.0:
            raise ConfigError('width', f'expected a positive smoothing width, got {width!r}')
        samples = integer(samples, 'samples', low=1)
        mo = Moments.of(scenario) if moments is None else moments
        u0 = np.asarray(start, dtype=float)
        if u0.shape != (scenario.horizon, scenario.m) or not np.all(np.isfinite(u0)):
            raise ConfigError('start', f'expected a finite plan of shape ({scenario.horizon}, '
                              f'{scenario.m}), got {u0.shape}')
        n = u0.size
        if n * mo.size * samples > MAX_FLOATS:
            raise ConfigError('samples', f'{samples} draws need {n * mo.size * samples:.3g} '
                              f'floats of linear maps, over {MAX_FLOATS:.3g}')
        x0 = scenario.x0 if x0 is None else np.asarray(x0, dtype=float)
        rng = np.random.default_rng(seed)
        xi = scenario.model.sample(rng, samples) - scenario.model.mean[None]
        zero = np.zeros_like(u0)
        base = mo.realised(zero, x0, xi) - mo.h            # (S, M) at the zero plan
        scale = mo.std(u0)
        self.random = scale > 0.0
        # deterministic half-spaces (no std at the start) are constraints of their own
        self.fixed_rows = np.flatnonzero(~self.random)
        scale = np.where(self.random, scale, 1.0)
        self.maps = np.empty((n, mo.size, samples))        # d g_i / d U_j of every draw
        for j in range(n):
            e = zero.copy().ravel()
            e[j] = 1.0
            self.maps[j] = ((mo.realised(e.reshape(u0.shape), x0, xi) - mo.h) - base).T
        self.maps /= scale[None, :, None]
        self.base = np.ascontiguousarray(base.T / scale[:, None])
        self.samples, self.width, self.shape = samples, float(width), u0.shape
        self._rows = np.arange(samples)

    def worst(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        Give each draw's worst random half-space and its scaled excess.

        Parameters
        ----------
        u : ndarray, shape (N m,)
            Stacked plan.

        Returns
        -------
        g : ndarray, shape (S,)
            ``max_i (G_i x - h_i) / s_i`` over the random half-spaces.
        row : ndarray of int, shape (S,)
            The half-space attaining it.

        """
        values = np.tensordot(u, self.maps, 1) + self.base
        values[~self.random] = -np.inf
        row = values.argmax(axis=0)
        return values[row, self._rows], row

    def exact(self, u: np.ndarray) -> float:
        """Share of the draws under which plan ``u`` (stacked) leaves some half-space."""
        g, _ = self.worst(np.ravel(u))
        fixed = np.tensordot(np.ravel(u), self.maps[:, self.fixed_rows], 1) + \
            self.base[self.fixed_rows]
        bad = (g > 0.0) | (fixed > 0.0).any(axis=0)
        return float(np.count_nonzero(bad)) / self.samples

    def smoothed(self, u: np.ndarray) -> tuple[float, np.ndarray]:
        """
        Give the smoothed violation share of a stacked plan and its gradient.

        Returns
        -------
        share : float
            Mean of ``Phi(g / width)`` over the draws.
        grad : ndarray, shape (N m,)

        """
        g, row = self.worst(u)
        t = g / self.width
        share = float(np.mean(ndtr(t)))
        weight = np.exp(-0.5 * t * t) / (np.sqrt(2.0 * np.pi) * self.width * self.samples)
        grad = np.einsum('js,s->j', self.maps[:, row, self._rows], weight)
        return share, grad


def sample_optimum(scenario: Scenario, level: float, start: np.ndarray, *,
                   samples: int = 20_000, seed: int = 0, x0: np.ndarray | None = None,
                   width: float = WIDTH, moments: Moments | None = None,
                   violation: EmpiricalViolation | None = None,
                   trust: float = TRUST) -> SampleOptimum:
    """
    Minimise the cost subject to the smoothed empirical joint violation at most ``level``.

    Parameters
    ----------
    scenario : Scenario
        The problem (quadratic cost, box inputs, no process noise).
    level : float
        Joint violation share allowed, in (0, 1).
    start : ndarray, shape (N, m)
        Start plan of SLSQP (its stds scale the half-spaces).
    samples, seed, x0, width, moments
        The draws, as :class:`EmpiricalViolation` takes them (unused with ``violation``).
    violation : EmpiricalViolation, optional
        Draws already laid out.
    trust : float
        Half-width of the trust box around the start, as a share of its largest impulse.

    Returns
    -------
    SampleOptimum

    Raises
    ------
    ConfigError
        A level outside (0, 1), or what :class:`EmpiricalViolation` refuses.

    """
    if not 0.0 < level < 1.0:
        raise ConfigError('level', f'expected a violation share in (0, 1), got {level!r}')
    if not trust > 0.0:
        raise ConfigError('trust', f'expected a positive trust box, got {trust!r}')
    emp = violation if violation is not None else EmpiricalViolation(
        scenario, start, samples=samples, seed=seed, x0=x0, width=width, moments=moments)
    low, high = scenario.inputs.box()
    lower, upper = np.tile(low, scenario.horizon), np.tile(high, scenario.horizon)
    u0 = np.clip(np.ravel(start), lower, upper)
    # a trust box around the start (by default a quarter of its largest impulse): SLSQP's
    # line search otherwise lands now and then where every draw violates and the smoothed
    # share is flat at 1 (the zero plan); an optimum on the box's edge is not reported as one
    reach = trust * max(float(np.max(np.abs(u0), initial=0.0)), 1e-12)
    lo, hi = np.maximum(lower, u0 - reach), np.minimum(upper, u0 + reach)
    fixed = emp.fixed_rows
    memo: dict[bytes, tuple[float, np.ndarray]] = {}

    def share(v: np.ndarray) -> tuple[float, np.ndarray]:
        key = v.tobytes()
        if key not in memo:
            memo.clear()
            memo[key] = emp.smoothed(v)
        return memo[key]

    constraints: list[Any] = [
        {'type': 'ineq', 'fun': lambda v: level - share(v)[0], 'jac': lambda v: -share(v)[1]}]
    if fixed.size:
        maps = emp.maps[:, fixed, 0].T                   # the same for every draw
        offset = emp.base[fixed, 0]
        constraints.append({'type': 'ineq', 'fun': lambda v: -(maps @ v + offset),
                            'jac': lambda v: -maps})
    # the cost scaled to about 1 at the start (a cost of 1e-3 against a share of 0.1 left
    # SLSQP at the zero plan on some states); SLSQP again from its own plan while that is
    # not judged a local optimum (it stops a hair outside the level now and then)
    scale = 1.0 / max(float(u0 @ u0), 1e-300)

    def cost(v: np.ndarray) -> float:
        return scale * float(v @ v)

    def cost_grad(v: np.ndarray) -> np.ndarray:
        return 2.0 * scale * v

    u = u0
    for _ in range(RESTARTS + 1):
        out = minimize(cost, u, jac=cost_grad,
                       bounds=Bounds(lo, hi), constraints=constraints, method='SLSQP',
                       options={'ftol': 1e-12, 'maxiter': MAX_ITERATIONS})
        u = np.asarray(out.x, dtype=float)
        smoothed, residual, edge = _judge(share, u, lower, upper, lo, hi, reach)
        converged = smoothed <= level * (1.0 + FEASIBLE) and residual <= STATIONARY and not edge
        if converged:
            break
    message = str(out.message) if not edge else f'{out.message} (on the trust box)'
    return SampleOptimum(u.reshape(emp.shape), float(u @ u), emp.exact(u), smoothed,
                         float(level), emp.samples, converged, residual, message)


def _judge(share: Callable[[np.ndarray], tuple[float, np.ndarray]], u: np.ndarray,
           lower: np.ndarray, upper: np.ndarray, lo: np.ndarray, hi: np.ndarray,
           reach: float) -> tuple[float, float, bool]:
    """
    Judge a plan here, not by SLSQP's status: its smoothed share, first-order residual, edge.

    The residual compares the cost's gradient with the share's on the coordinates no input
    bound holds, the multiplier fitted by least squares (and kept >= 0); ``edge`` is True when
    a coordinate sits on the trust box and not on an input bound.
    """
    smoothed, grad = share(u)        # SLSQP's last evaluation, where it was at u
    tol = 1e-12 * reach
    edge = bool(np.any(((u <= lo + tol) & (lo > lower)) | ((u >= hi - tol) & (hi < upper))))
    free = ~(((u <= lower + tol) & (grad < 0.0)) | ((u >= upper - tol) & (grad > 0.0)))
    g_cost, g_share = 2.0 * u[free], grad[free]
    mult = max(-float(g_cost @ g_share) / max(float(g_share @ g_share), 1e-300), 0.0)
    residual = float(np.linalg.norm(g_cost + mult * g_share)) / max(
        float(np.linalg.norm(g_cost)), 1e-300)
    return smoothed, residual, edge
