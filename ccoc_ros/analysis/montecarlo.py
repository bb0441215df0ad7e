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
Validation of a plan by sampling: joint constraint satisfaction.

Sampling is vectorised through the moment maps (:meth:`Moments.realised`): one matrix product
per batch of trajectories. Confidence intervals are Clopper-Pearson
(:func:`ccoc_ros.analysis.stats.clopper_pearson`). The dip test of every ``g_ki`` is in
:mod:`ccoc_ros.analysis.unimodality`; both draw through :func:`check_plan` and :func:`draw`.
"""

from __future__ import annotations

from dataclasses import dataclass

from ccoc_ros.analysis.stats import clopper_pearson
from ccoc_ros.errors import ConfigError
from ccoc_ros.model.moments import Moments
from ccoc_ros.model.problem import Scenario
from ccoc_ros.validation import integer, LIMIT_VARIABLES, Limits
import numpy as np

_BATCH = 20000
_BATCH_FLOATS = 1 << 23         # at most 64 MiB of draws and values per batch


@dataclass(frozen=True)
class MonteCarloResult:
    """
    Empirical joint constraint satisfaction of a plan, by brute-force sampling.

    Attributes
    ----------
    samples : int
        Trajectories drawn.
    satisfaction : float
        Fraction of sampled trajectories meeting every half-space.
    ci_low, ci_high : float
        Clopper-Pearson interval at ``confidence``.
    confidence : float
        Level of the interval.
    violation : ndarray, shape (M,)
        Empirical violation frequency of each half-space.
    seed : int or None
        Seed of the draws (None: fresh entropy).

    """

    samples: int
    satisfaction: float
    ci_low: float
    ci_high: float
    confidence: float
    violation: np.ndarray
    seed: int | None

    def to_dict(self) -> dict[str, float | int]:
        """Return ``{samples, satisfaction, ci_low, ci_high}`` for JSON output."""
        return {'samples': self.samples, 'satisfaction': self.satisfaction,
                'ci_low': self.ci_low, 'ci_high': self.ci_high}


def _per_sample(scenario: Scenario) -> tuple[int, int]:
    """Multiply-adds and floats of one sampled trajectory."""
    horizon, big_m = scenario.horizon, scenario.num_halfspaces
    p = scenario.model.dims[2]
    noise = scenario.n if scenario.noise_cov is not None else 0
    return horizon * (p + noise) * (big_m + 1), horizon * (p + noise) + 2 * big_m


def check_samples(scenario: Scenario, samples: int, *, where: str = 'samples',
                  limits: Limits | None = None) -> int:
    """
    Check a number of Monte Carlo trajectories against the work budget, before any is drawn.

    The work is ``samples * N * p * (M + 1)`` multiply-adds (``p + n`` with process noise),
    refused above :attr:`~ccoc_ros.validation.Limits.mc_work`.

    Parameters
    ----------
    scenario : Scenario
        The problem.
    samples : int
        Number of trajectories (>= 1).
    where : str
        Name of the setting in the message (``--mc`` on the command line).
    limits : Limits, optional
        Default: :meth:`Limits.from_env`.

    Returns
    -------
    int
        ``samples``.

    Raises
    ------
    ConfigError

    """
    samples = integer(samples, where, low=1)
    limits = Limits.from_env() if limits is None else limits
    per, _ = _per_sample(scenario)
    if samples * per > limits.mc_work:
        raise ConfigError(where, f'{samples} trajectories of {scenario.name} are '
                          f'{samples * per:.3g} multiply-adds, over the budget of '
                          f'{limits.mc_work:.3g}: at most {max(limits.mc_work // per, 1)} '
                          f'({LIMIT_VARIABLES["mc_work"]} changes the budget)')
    return samples


def draw(scenario: Scenario, rng: np.random.Generator,
         count: int) -> tuple[np.ndarray, np.ndarray | None]:
    """
    Draw centred multipliers and process noise for ``count`` trajectories.

    Parameters
    ----------
    scenario : Scenario
        The problem.
    rng : numpy.random.Generator
        Source of the draws.
    count : int
        Number of trajectories.

    Returns
    -------
    xi : ndarray, shape (count, N, p)
        Multipliers minus their mean.
    noise : ndarray or None
        Process noise (None without it).

    """
    xi = scenario.model.sample(rng, count) - scenario.model.mean[None]
    return xi, scenario.sample_noise(rng, count)


def check_plan(scenario: Scenario, inputs: np.ndarray, x0: np.ndarray | None,
               moments: Moments | None) -> tuple[np.ndarray, np.ndarray, Moments]:
    """
    Check a plan and fill in the defaults shared by the sampling functions.

    The arguments are those of :func:`monte_carlo` and :func:`~.unimodality.unimodality`, of
    the same names: ``x0`` None is the scenario's, ``moments`` None are computed here.

    Returns
    -------
    inputs : ndarray, shape (N, m)
    x0 : ndarray, shape (n,)
    moments : Moments

    """
    u = np.asarray(inputs, dtype=float)
    if u.shape != (scenario.horizon, scenario.m) or not np.all(np.isfinite(u)):
        raise ConfigError('inputs', f'expected a finite plan of shape ({scenario.horizon}, '
                          f'{scenario.m}), got {u.shape}')
    x0 = scenario.x0 if x0 is None else np.asarray(x0, dtype=float)
    return u, x0, Moments.of(scenario) if moments is None else moments


def monte_carlo(scenario: Scenario, inputs: np.ndarray, *, samples: int = 100_000,
                seed: int | None = 0, x0: np.ndarray | None = None, confidence: float = 0.95,
                moments: Moments | None = None) -> MonteCarloResult:
    """
    Fraction of sampled trajectories that meet the joint constraint.

    Parameters
    ----------
    scenario : Scenario
        The problem.
    inputs : ndarray, shape (N, m)
        The open-loop plan.
    samples : int
        Number of trajectories (>= 1), within the work budget (:func:`check_samples`).
    seed : int or None
        Seed of the random draws (None: fresh entropy).
    x0 : ndarray, shape (n,), optional
        Initial state (default: the scenario's).
    confidence : float
        Level of the Clopper-Pearson interval.
    moments : Moments, optional
        Precomputed moment maps of ``scenario``.

    Returns
    -------
    MonteCarloResult

    """
    samples = check_samples(scenario, samples)
    u, x0, moments = check_plan(scenario, inputs, x0, moments)
    rng = np.random.default_rng(seed)
    ok = 0
    violations = np.zeros(moments.size)
    done = 0
    batch = min(_BATCH, max(1, _BATCH_FLOATS // _per_sample(scenario)[1]))
    while done < samples:
        count = min(batch, samples - done)
        xi, noise = draw(scenario, rng, count)
        g = moments.realised(u, x0, xi, noise)
        bad = g > moments.h
        violations += bad.sum(axis=0)
        ok += int(np.count_nonzero(~bad.any(axis=1)))
        done += count
    low, high = clopper_pearson(ok, samples, confidence)
    return MonteCarloResult(samples, ok / samples, low, high, confidence, violations / samples,
                            seed)
