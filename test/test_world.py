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

"""closed_loop.world: a world whose B(k) is not the model (issue 27, item 3)."""

import subprocess
import sys

from ccoc_ros.campaign.config import parse_campaign
from ccoc_ros.closed_loop.dispersion import Dispersion
from ccoc_ros.closed_loop.episode import closed_loop
from ccoc_ros.closed_loop.simulator import Simulator
from ccoc_ros.closed_loop.world import FaultFamily, WorldFault
from ccoc_ros.errors import ConfigError
import numpy as np
import pytest
from support.command import cli_run


def _draws(sc, fault, steps=5, seed=0):
    sim = Simulator(sc, seed, fault=fault)
    return np.array([sim.make_step(np.full(sc.m, 0.01)).xi for _ in range(steps)])


def test_each_fault_changes_the_law_from_its_step_and_shares_the_draws_before(beta):
    nominal = _draws(beta, None)
    np.testing.assert_array_equal(_draws(beta, WorldFault()), nominal)
    eff = _draws(beta, WorldFault(efficiency=0.9, step=2))
    np.testing.assert_array_equal(eff[:2], nominal[:2])            # common random numbers
    np.testing.assert_allclose(eff[2:], 0.9 * nominal[2:], rtol=1e-15)
    stuck = _draws(beta, WorldFault(stuck_axis=1))
    assert np.all(stuck[:, 1] == 0.0) and np.array_equal(stuck[:, [0, 2]], nominal[:, [0, 2]])
    mu = beta.model.mean[0]
    wide = _draws(beta, WorldFault(variance=4.0))
    np.testing.assert_allclose(wide - mu, 2.0 * (nominal - mu), rtol=1e-12)


@pytest.mark.parametrize('family', ['uniform', 'two_point'])
def test_another_family_keeps_the_mean_and_variance(beta, family):
    """
    5e4 draws: the mean within 5 standard errors, the variance within 2%, two_point bimodal.

    2% is 5 standard errors of a uniform law's sample variance at 5e4 draws (its excess kurtosis
    is -1.2: sd = sqrt(0.8 / n)); the draws go through ``apply``, one step at a time.
    """
    fault = WorldFault(family=family)
    sim = Simulator(beta, 1, fault=fault)
    rng = np.random.default_rng(9)
    draws = np.array([fault.apply(beta, 0, np.zeros(3), rng) for _ in range(50_000)])
    mu, var = beta.model.mean[0], np.diag(beta.model.cov[0])
    assert np.all(np.abs(draws.mean(0) - mu) < 5 * np.sqrt(var / len(draws)))
    assert np.all(np.abs(draws.var(0) / var - 1.0) < 0.02)
    if family == 'two_point':
        assert np.allclose(np.abs(draws - mu), np.sqrt(var))
    assert sim.fault.family is FaultFamily(family)


@pytest.mark.parametrize('kwargs,field', [
    ({'efficiency': 0.0}, 'fault.efficiency'), ({'efficiency': 2.5}, 'fault.efficiency'),
    ({'efficiency': float('nan')}, 'fault.efficiency'), ({'variance': -1.0}, 'fault.variance'),
    ({'stuck_axis': -2}, 'fault.stuck_axis'), ({'family': 'cauchy'}, 'fault.family'),
    ({'step': -1}, 'fault.step'), ({'efficiency': '0.9'}, 'fault.efficiency')])
def test_bad_fault_values_name_the_field(kwargs, field):
    with pytest.raises(ConfigError) as err:
        WorldFault(**kwargs)
    assert err.value.field == field


@pytest.mark.parametrize('kwargs,field', [({'stuck_axis': 3}, 'fault.stuck_axis'),
                                          ({'step': 5, 'efficiency': 0.9}, 'fault.step')])
def test_a_fault_the_scenario_cannot_carry_is_refused(beta, gamma, kwargs, field):
    with pytest.raises(ConfigError) as err:
        Simulator(beta, 0, fault=WorldFault(**kwargs))
    assert err.value.field == field
    with pytest.raises(ConfigError) as err:          # multipliers on the position rows only
        Simulator(gamma, 0, fault=WorldFault(efficiency=0.9))
    assert err.value.field == 'fault'
    Simulator(gamma, 0, fault=WorldFault())          # no fault: any model


def test_a_thruster_delivering_ten_percent_less_breaks_the_certified_promise(beta):
    """The certificate rests on the model: VP's closed loop at 0.9 efficiency docks far less."""
    spread = Dispersion('uniform', [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])
    nominal = closed_loop(beta, episodes=20, dispersion=spread)
    faulty = closed_loop(beta, episodes=20, dispersion=spread,
                         fault=WorldFault(efficiency=0.9, step=1))
    assert nominal.satisfaction >= 0.9 and faulty.ci_high < 1.0 - beta.alpha


def test_the_closed_loop_flags_and_the_campaign_key():
    run = subprocess.run([sys.executable, '-m', 'ccoc_ros.tools.cli', 'closed-loop',
                          'paper_beta', '--episodes', '3', '--thruster-efficiency', '0.9',
                          '--fault-step', '1'], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and 'fault efficiency 0.9 from step 1' in run.stdout
    for flags, name in ((['--thruster-efficiency', '3'], '--thruster-efficiency'),
                        (['--stuck-axis', '7'], '--stuck-axis'),
                        (['--fault-step', '9', '--fault-variance', '2'], '--fault-step')):
        run = cli_run('closed-loop', 'paper_beta', '--episodes', '1', *flags)
        assert run.returncode == 2 and run.stderr.startswith(f'ccoc: error: {name}:'), run.stderr
        assert len(run.stderr.strip().splitlines()) == 1
    base = {'scenario': 'paper_beta', 'episodes': 10}
    campaign = parse_campaign({**base, 'fault': {'efficiency': 0.9, 'step': 1}})
    assert campaign.cells[0].fault == WorldFault(efficiency=0.9, step=1)
    assert campaign.identity()['cells']['0']['fault'] == 'efficiency 0.9 from step 1'
    assert 'fault' not in parse_campaign(base).identity()['cells']['0']
    for fault, field in (({'efficiency': 5}, 'campaign.fault.efficiency'),
                         ({'speed': 1}, 'campaign.fault.speed'),
                         ({'family': 3}, 'campaign.fault.family'),
                         ({'stuck_axis': 4}, 'campaign.fault.stuck_axis')):
        with pytest.raises(ConfigError) as err:
            parse_campaign({**base, 'fault': fault})
        assert err.value.field == field, err.value
