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
Seeded dispersion sets of initial states for the envelope comparison (a test helper).

A set is a scenario, a bound, a risk level and a few initial states drawn around a nominal
one: uniform ``+-0.5 m`` in position and ``+-1 mm/s`` in velocity (the issue's dispersion),
or normal with half those as standard deviations. The draws depend only on the set's name
(its CRC32 is the seed), and a set of ``count`` states is the prefix of the same sequence
for any larger count, so the small sets of the tests are the first states of the report's.
Nothing is cached on disk.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any, Callable
import zlib

from ccoc_ros import load_scenario
from ccoc_ros.model.problem import Scenario
from ccoc_ros.tools.paper import paper_config, paper_scenario
import numpy as np

#: Nominal initial state of the paper's scenarios.
PAPER_X0 = (11.0, -4.0, 6.0, 0.0, 0.0, 0.0)
#: Nominal initial state of the Gaussian variant (the issue's).
NORMAL_X0 = (11.75, 3.78, 1.49, 0.0, 0.0, 0.0)
#: Half-widths of the uniform dispersion: position (m), velocity (m/s).
UNIFORM_HALF_WIDTH = (0.5, 1e-3)
#: Standard deviations of the normal dispersion: half the uniform half-widths.
NORMAL_STD = (0.25, 0.5e-3)


def normal_gamma_config(sigma: float = 0.02) -> dict[str, Any]:
    """
    Return ``paper_gamma`` with normal multipliers (mean 1, std ``sigma``) on whole columns.

    The Gaussian model the ``gaussian`` bound needs; initial state :data:`NORMAL_X0`.
    """
    cfg = copy.deepcopy(paper_config('gamma'))
    cfg['name'] = f'normal_gamma_s{sigma:g}'
    cfg['random_model'] = {'type': 'column_multipliers', 'rows': [0, 1, 2, 3, 4, 5],
                           'distribution': {'family': 'norm', 'loc': 1.0, 'scale': sigma}}
    cfg['initial_state'] = list(NORMAL_X0)
    cfg['bound'] = 'gaussian'
    return cfg


def normal_gamma_scenario(sigma: float = 0.02) -> Scenario:
    """Load :func:`normal_gamma_config`."""
    return load_scenario(normal_gamma_config(sigma))


def moved_box_config(case: str, y_lower: float, width: float = 1.0) -> dict[str, Any]:
    """
    Return a paper scenario with the docking box's along-track range moved to ``[y, y + w]``.

    With ``paper_gamma`` and VP: ``y = 8 .. 9.5`` still has certified plans (least VP risk
    0.08 to 0.30); ``y = 9.8`` has mean plans but none with ``rho >= sqrt(5/3)`` (the most
    that ``min rho`` reaches is about 0.8); ``y = 20`` is out of reach even for the mean.
    """
    cfg = copy.deepcopy(paper_config(case))
    box = cfg['targets'][1]['box']
    box['lower'][1], box['upper'][1] = float(y_lower), float(y_lower + width)
    cfg['name'] = f'paper_{case}_box_y{y_lower:g}'
    return cfg


@dataclass(frozen=True)
class SetSpec:
    """
    How to build one dispersion set.

    Attributes
    ----------
    name : str
        Unique label (also the seed, through its CRC32).
    scenario : callable
        Builds the scenario (called once per :func:`build`).
    bound : str
        Tail bound name.
    alpha : float
        Joint risk level.
    count : int
        States in the report's set.
    dispersion : str
        ``uniform`` or ``normal``.
    center : tuple of float, optional
        Nominal state (default: the scenario's).

    """

    name: str
    scenario: Callable[[], Scenario]
    bound: str
    alpha: float
    count: int = 12
    dispersion: str = 'uniform'
    center: tuple[float, ...] | None = None


@dataclass(frozen=True)
class EnvelopeSet:
    """
    A built set: scenario, bound, alpha and the dispersed initial states.

    Attributes
    ----------
    name : str
        Label.
    scenario : Scenario
        The problem.
    bound : str
        Tail bound name.
    alpha : float
        Joint risk level.
    states : ndarray, shape (count, n)
        Initial states.

    """

    name: str
    scenario: Scenario
    bound: str
    alpha: float
    states: np.ndarray


def dispersed_states(center: np.ndarray, count: int, dispersion: str, seed: int) -> np.ndarray:
    """
    Draw initial states around ``center`` (positions first, then velocities, 3 + 3).

    Parameters
    ----------
    center : ndarray, shape (6,)
        Nominal state.
    count : int
        Number of states.
    dispersion : str
        ``uniform`` (half-widths :data:`UNIFORM_HALF_WIDTH`) or ``normal`` (standard
        deviations :data:`NORMAL_STD`).
    seed : int
        Seed of the draws.

    Returns
    -------
    ndarray, shape (count, 6)

    """
    rng = np.random.default_rng(seed)
    center = np.asarray(center, float)
    if dispersion == 'uniform':
        scale = np.repeat(UNIFORM_HALF_WIDTH, 3)
        draws = rng.uniform(-1.0, 1.0, size=(count, 6))
    elif dispersion == 'normal':
        scale = np.repeat(NORMAL_STD, 3)
        draws = rng.standard_normal((count, 6))
    else:
        raise ValueError(f'unknown dispersion {dispersion!r}')
    return center + draws * scale


def _paper(case: str, horizon: int | None = None) -> Callable[[], Scenario]:
    return lambda: paper_scenario(case, horizon=horizon)


#: The report's sets (the tests take prefixes of some of them).
SPECS: tuple[SetSpec, ...] = (
    SetSpec('beta/vp/a0.15', _paper('beta'), 'vp', 0.15, 20),
    SetSpec('beta/vp/a0.10', _paper('beta'), 'vp', 0.10),
    SetSpec('beta/vp/a0.05', _paper('beta'), 'vp', 0.05),
    SetSpec('beta/cantelli/a0.15', _paper('beta'), 'cantelli', 0.15),
    SetSpec('beta/vp/a0.15/normal', _paper('beta'), 'vp', 0.15, dispersion='normal'),
    SetSpec('gamma/vp/a0.05', _paper('gamma'), 'vp', 0.05, 20),
    SetSpec('gamma/vp/a0.10', _paper('gamma'), 'vp', 0.10),
    SetSpec('gamma/vp/a0.15', _paper('gamma'), 'vp', 0.15),
    SetSpec('gamma/cantelli/a0.05', _paper('gamma'), 'cantelli', 0.05),
    SetSpec('gamma/cantelli/a0.10', _paper('gamma'), 'cantelli', 0.10),
    SetSpec('gamma/cantelli/a0.15', _paper('gamma'), 'cantelli', 0.15),
    SetSpec('gamma/vp/a0.10/normal', _paper('gamma'), 'vp', 0.10, dispersion='normal'),
    SetSpec('normal-gamma/gaussian/a0.15', normal_gamma_scenario, 'gaussian', 0.15),
    SetSpec('normal-gamma/gaussian/a0.05', normal_gamma_scenario, 'gaussian', 0.05),
    SetSpec('normal-gamma/vp/a0.15', normal_gamma_scenario, 'vp', 0.15, 8),
    SetSpec('gamma-N10/vp/a0.15', _paper('gamma', 10), 'vp', 0.15, 8),
    SetSpec('beta-N10/vp/a0.15', _paper('beta', 10), 'vp', 0.15, 8),
    SetSpec('gamma-N10/cantelli/a0.10', _paper('gamma', 10), 'cantelli', 0.10, 8),
    SetSpec('gamma-N20/vp/a0.15', _paper('gamma', 20), 'vp', 0.15, 8),
    SetSpec('beta-N20/vp/a0.15', _paper('beta', 20), 'vp', 0.15, 8),
    SetSpec('gamma-box-y8/vp/a0.15', lambda: load_scenario(moved_box_config('gamma', 8.0)),
            'vp', 0.15, 8),
)


def seed_of(name: str) -> int:
    """Seed of a set: the CRC32 of its name."""
    return zlib.crc32(name.encode())


def build(spec: SetSpec, count: int | None = None) -> EnvelopeSet:
    """
    Build a set, with its first ``count`` states (default: the spec's count).

    Parameters
    ----------
    spec : SetSpec
        What to build.
    count : int, optional
        Number of states (a prefix of the spec's sequence).

    Returns
    -------
    EnvelopeSet

    """
    sc = spec.scenario()
    center = np.asarray(sc.x0 if spec.center is None else spec.center, float)
    count = spec.count if count is None else int(count)
    states = dispersed_states(center, count, spec.dispersion, seed_of(spec.name))
    return EnvelopeSet(spec.name, sc, spec.bound, spec.alpha, states)


def spec(name: str) -> SetSpec:
    """Return the spec of a set name."""
    for s in SPECS:
        if s.name == name:
            return s
    raise KeyError(name)
