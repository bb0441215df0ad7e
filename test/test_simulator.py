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

"""Simulator (no ROS) and the closed-loop Monte Carlo of the planner."""

from ccoc_ros import ConfigError
from ccoc_ros.closed_loop.episode import closed_loop
from ccoc_ros.closed_loop.simulator import Simulator
import numpy as np
import pytest


def test_seeded_and_saturating(gamma):
    a, b = Simulator(gamma, seed=5), Simulator(gamma, seed=5)
    ra = a.make_step(np.array([0.5, -0.02, np.nan]))
    rb = b.make_step(np.array([0.5, -0.02, np.nan]))
    np.testing.assert_array_equal(ra.next_state, rb.next_state)
    assert ra.saturated
    np.testing.assert_allclose(ra.applied, [0.1, -0.02, 0.0])
    # B(k) is the gamma model: positions rows scaled by the sampled multipliers.
    np.testing.assert_allclose(ra.b[3:], gamma.model.offset[0][3:])
    np.testing.assert_allclose(ra.b[:3], gamma.model.basis[0].sum(axis=0)[:3] * ra.xi, rtol=1e-12)
    assert ra.held.shape == (5,)


def test_episode_result_and_end(gamma):
    sim = Simulator(gamma, seed=0)
    for _ in range(gamma.horizon):
        sim.make_step(np.zeros(3))
    res = sim.result()
    assert sim.done and res.steps == 5 and res.cost == 0.0 and not res.success
    with pytest.raises(ConfigError, match='episode is over'):
        sim.make_step(np.zeros(3))
    with pytest.raises(ConfigError, match='command'):
        Simulator(gamma).make_step(np.zeros(2))


@pytest.mark.parametrize('name', ['paper_gamma', 'paper_beta'])
def test_closed_loop_meets_the_joint_constraint(name):
    from ccoc_ros import load_scenario
    res = closed_loop(load_scenario(name), episodes=40, seed=11)
    assert res.satisfaction >= 0.85
    assert res.certified_steps + res.fallback_steps == 40 * 5
    assert res.fallback_steps == 0 or res.fallbacks
    assert res.mean_cost < 1.2 * res.open_loop_cost


def test_closed_loop_from_dispersed_starts_never_falls_back_without_a_proof():
    # The dispersion (+-0.5 m, +-1 mm/s): before the joint allocation 63 of 100
    # episodes had no certified plan at step 0.
    from ccoc_ros import load_scenario
    from ccoc_ros.closed_loop.dispersion import Dispersion
    disp = Dispersion('uniform', [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])
    res = closed_loop(load_scenario('paper_beta'), episodes=30, seed=3, dispersion=disp)
    assert res.satisfaction >= 0.85
    assert res.fallback_steps == res.fallback_proven == 0
    assert res.certified_steps == 30 * 5
