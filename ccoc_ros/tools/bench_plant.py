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
``ccoc bench --only plant``: what the Basilisk plant costs and how far it is from the model.

Prints the wall time of a simulator step on each plant (the draw of ``B(k)`` and the plant:
median and 99th percentile over seeded episodes, and Basilisk's build per episode), the largest
Basilisk-CWH difference of one episode's positions from three GEO states and on orbits CWH does
not model (with the linearisation bound ``4.5 n^2 rho^2 t^2 / R`` at GEO), the integration
error (RK4 at 10 s against 5 s) and the drift of the chief's energy and angular momentum over
24 hours. The test suite checks the same figures against independent references
(``test/test_plants.py``).
"""

from __future__ import annotations

import time
from typing import Any

from ccoc_ros.closed_loop.simulator import Simulator
from ccoc_ros.model.problem import Scenario
from ccoc_ros.model.scenario_file import config_dir, load_scenario
from ccoc_ros.plants import basilisk, make_plant
from ccoc_ros.plants.base import impulse_reading
from ccoc_ros.yaml_reader import load_yaml_file
import numpy as np

#: Initial states of the GEO agreement figures (m, m/s).
GEO_STATES = {'paper, 11 m': [11.0, -4.0, 6.0, 0.0, 0.0, 0.0],
              '100 m': [60.0, -80.0, 30.0, 0.01, -0.005, 0.0],
              'kilometres': [1000.0, -4000.0, 2000.0, 0.0, 0.0, 0.0]}
#: Orbits CWH does not model (dynamics keys added to paper_beta's).
ORBITS = {'GEO, e = 0.01': {'eccentricity': 0.01},
          'GEO, J2, 30 deg': {'j2': 1.08262668e-3, 'equatorial_radius': 6378136.3,
                              'inclination': 30.0}}


def _with(**dynamics: Any) -> Scenario:
    cfg = dict(load_yaml_file(config_dir() / 'scenarios' / 'paper_beta.yaml'))
    cfg['dynamics'] = {**cfg['dynamics'], **dynamics}
    return load_scenario(cfg)


def _episode(sc: Scenario, x0: np.ndarray, plant: str, seed: int) -> np.ndarray:
    sim = Simulator(sc, seed, plant=plant)
    sim.reset(x0)
    rng = np.random.default_rng(seed + 1000)
    while not sim.done:
        sim.make_step(rng.uniform(-0.02, 0.02, sc.m))
    return sim.result().states


def _apart(sc: Scenario, x0: np.ndarray) -> float:
    return float(np.max(np.abs(_episode(sc, x0, 'basilisk', 0)[:, :3]
                               - _episode(sc, x0, 'cwh', 0)[:, :3])))


def step_times(sc: Scenario, episodes: int = 40) -> dict[str, Any]:
    """Median and p99 of the simulator's step on each plant, ms; Basilisk's build per episode."""
    out: dict[str, Any] = {}
    for kind in ('cwh', 'basilisk'):
        sim = Simulator(sc, 0, plant=kind)
        steps, resets = [], []
        rng = np.random.default_rng(0)
        for e in range(episodes):
            began = time.perf_counter()
            sim.reset()
            resets.append(time.perf_counter() - began)
            while not sim.done:
                u = rng.uniform(-0.02, 0.02, sc.m)
                began = time.perf_counter()
                sim.make_step(u)
                steps.append(time.perf_counter() - began)
        out[kind] = {'step_median_ms': float(np.median(steps)) * 1e3,
                     'step_p99_ms': float(np.percentile(steps, 99)) * 1e3,
                     'reset_median_ms': float(np.median(resets)) * 1e3}
    return out


def chief_drift(sc: Scenario, hours: float = 24.0) -> dict[str, float]:
    """Relative drift of the chief's energy (with J2's potential) and ``h_z`` over ``hours``."""
    plant = make_plant('basilisk', sc)
    plant.reset(sc.x0)
    o = sc.orbit
    assert o is not None

    def invariants(state: np.ndarray) -> tuple[float, float]:
        r, v = state[:3], state[3:]
        d = float(np.linalg.norm(r))
        potential = -o.mu / d + (o.mu * o.j2 * o.equatorial_radius ** 2
                                 * (3 * (r[2] / d) ** 2 - 1) / (2 * d ** 3))
        return 0.5 * float(v @ v) + potential, float(np.cross(r, v)[2])

    e0, h0 = invariants(basilisk.chief_state(sc))
    b, u = impulse_reading(sc), np.zeros(sc.m)
    for k in range(int(round(hours * 3600.0 / sc.period))):
        plant.advance(k, sc.x0, b, u, None)
    truth = plant.truth()
    assert truth is not None
    e1, h1 = invariants(truth.chief)
    return {'hours': hours, 'energy': abs(e1 / e0 - 1.0), 'angular_momentum': abs(h1 / h0 - 1.0)}


def plant_figures() -> dict[str, Any]:
    """Measure the Basilisk plant (about 20 s)."""
    beta = load_scenario('paper_beta')
    o = beta.orbit
    assert o is not None
    n2, t = o.mu / o.radius ** 3, beta.horizon * beta.period
    geo = {}
    for name, x in GEO_STATES.items():
        x0 = np.array(x)
        rho = float(np.max(np.linalg.norm(_episode(beta, x0, 'basilisk', 0)[:, :3], axis=1)))
        geo[name] = {'apart_m': _apart(beta, x0),
                     'linearisation_bound_m': 4.5 * n2 * rho ** 2 * t ** 2 / o.radius,
                     'round_off_m': 10 * float(np.spacing(o.radius))}
    orbits = {name: _apart(_with(**keys), beta.x0) for name, keys in ORBITS.items()}
    leo = load_scenario('leo_beta_eccentric')
    orbits['LEO, e = 0.05, J2 (leo_beta_eccentric)'] = _apart(leo, leo.x0)
    ten = _episode(beta, beta.x0, 'basilisk', 5)
    saved = basilisk.MAX_STEP
    basilisk.MAX_STEP = 5.0
    try:
        five = _episode(beta, beta.x0, 'basilisk', 5)
    finally:
        basilisk.MAX_STEP = saved
    return {'step_times': step_times(beta), 'geo': geo, 'orbits': orbits,
            'half_step_m': float(np.max(np.abs(ten[:, :3] - five[:, :3]))),
            'drift': {'GEO': chief_drift(beta),
                      'GEO, J2': chief_drift(_with(**ORBITS['GEO, J2, 30 deg'])),
                      'LEO, e = 0.05, J2': chief_drift(leo)}}


def format_plant(result: dict[str, Any]) -> str:
    """Format :func:`plant_figures` as the bench prints it."""
    lines = ['Basilisk plant (paper_beta; RK4, step 10 s, 60 s period)']
    for kind, t in result['step_times'].items():
        lines.append(f'  step {kind:9} median {t["step_median_ms"]:.3f} ms, p99 '
                     f'{t["step_p99_ms"]:.3f} ms; reset median {t["reset_median_ms"]:.2f} ms')
    lines.append('  Basilisk - CWH, largest position difference over one episode (random inputs):')
    for name, g in result['geo'].items():
        lines.append(f'    GEO {name:12} {g["apart_m"]:.3g} m (linearisation bound '
                     f'{g["linearisation_bound_m"]:.3g} m + round-off 10 ulp(R) '
                     f'{g["round_off_m"]:.2g} m)')
    for name, apart in result['orbits'].items():
        lines.append(f'    {name:36} {apart:.3g} m')
    lines.append(f'  RK4 10 s against 5 s: {result["half_step_m"]:.3g} m')
    for name, d in result['drift'].items():
        lines.append(f'  chief over {d["hours"]:g} h, {name:18} energy {d["energy"]:.2g}, '
                     f'h_z {d["angular_momentum"]:.2g} (relative)')
    return '\n'.join(lines)
