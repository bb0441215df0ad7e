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

"""closed_loop.model_check: the planner tests its random model (issue 27, items 1 and 2)."""

import math

from ccoc_ros.analysis.stats import clopper_pearson
from ccoc_ros.closed_loop.dispersion import Dispersion
from ccoc_ros.closed_loop.episode import closed_loop, fly_episode
from ccoc_ros.closed_loop.model_check import (
    _Law, COMPONENTS, Detector, ModelCheck, Verdict)
from ccoc_ros.closed_loop.planner import RecedingHorizonPlanner
from ccoc_ros.closed_loop.settings import PlannerConfig
from ccoc_ros.closed_loop.simulator import Simulator
from ccoc_ros.closed_loop.world import WorldFault
from ccoc_ros.errors import ConfigError
from ccoc_ros.model.scenario_file import load_scenario
import numpy as np
import pytest
import scipy.integrate
import scipy.stats

DISPERSED = Dispersion('uniform', [2.0, 2.0, 2.0, 0.01, 0.01, 0.01])


def _reference_density(component, u, before=None):
    """Give the component's density at ``u``, written from its definition with scipy.stats."""
    v = 2.0 * min(u, 1.0 - u)
    if component.kind == 'low':
        return scipy.stats.beta(component.a, 1.0).pdf(u)
    if component.kind == 'high':
        return scipy.stats.beta(component.a, 1.0).pdf(1.0 - u)
    if component.kind == 'two_sided':
        return scipy.stats.beta(component.a, 1.0).pdf(v)
    if component.kind == 'shell':        # w = 1 - v ~ beta(a, b): v ~ beta(b, a)
        return scipy.stats.beta(component.b, component.a).pdf(v)
    return 1.0 + component.a * 3.0 * (2 * u - 1) * (2 * before - 1)


def _one_observation(u, before=None):
    """Every component's log e-value of one PIT ``u`` (``before``: the coordinate's last)."""
    det = Detector(0.1, 10, 1)
    if before is not None:
        det.update(np.array([before]), np.array([1.0 - before]), np.array([0]))
        det.cusum[:] = 0.0
    det.update(np.array([u]), np.array([1.0 - u]), np.array([0]))
    return det.cusum.copy()


@pytest.mark.parametrize('u', [1e-12, 0.003, 0.2, 0.5 + 1e-9, 0.77, 0.999, 1 - 1e-11])
def test_each_bet_is_the_density_it_states(u):
    logs = _one_observation(u, before=0.9)
    for j, c in enumerate(COMPONENTS):
        expected = _reference_density(c, u, 0.9)
        assert logs[j] == pytest.approx(math.log(expected), rel=1e-9, abs=1e-9), c


@pytest.mark.parametrize('j', range(len(COMPONENTS)))
def test_each_bet_has_mean_one_under_the_model(j):
    """E[g(U)] = 1 for U uniform: an e-value (the premise of Ville's inequality)."""
    c = COMPONENTS[j]
    for before in ([0.1, 0.5, 0.97] if c.kind == 'serial' else [None]):
        mass, _ = scipy.integrate.quad(
            lambda u: math.exp(_one_observation(u, before)[j]), 0.0, 1.0,
            points=[0.5], limit=400, epsabs=1e-10)
        assert mass == pytest.approx(1.0, abs=2e-6), (c, before)


def test_the_false_alarm_rate_holds_on_uniform_pits():
    """2000 windows of 300 steps of three uniform PITs at a stated rate of 0.2 per window."""
    rng = np.random.default_rng(7)
    windows, steps, rate = 2000, 300, 0.2
    alarms = 0
    for _ in range(windows):
        det = Detector(rate, steps, 3)
        u = rng.random((steps, 3))
        for t in range(steps):
            det.update(u[t], 1.0 - u[t], np.arange(3))
            if det.statistic >= det.threshold:
                alarms += 1
                break
    low, _ = clopper_pearson(alarms, windows, 0.99)
    assert low < rate, (alarms, windows)


@pytest.mark.parametrize('family,params', [
    ('beta', {'a': 152.0, 'b': 8.0}), ('gamma', {'a': 400.0, 'scale': 0.0025}),
    ('norm', {'loc': 1.0, 'scale': 0.05}), ('uniform', {'loc': 0.9, 'scale': 0.2}),
    ('lognorm', {'s': 0.1}), ('truncnorm', {'a': -2.0, 'b': 3.0, 'loc': 1.0, 'scale': 0.1})])
def test_the_pit_kernel_is_scipys_cdf_and_sf(family, params):
    frozen = getattr(scipy.stats, family)(**params)
    law = _Law(frozen)
    rng = np.random.default_rng(3)
    xs = np.concatenate([frozen.ppf([1e-14, 1e-6, 0.3, 0.999999, 1 - 1e-13]),
                         frozen.rvs(50, random_state=rng)])
    cdf, sf = law.cdf_sf((xs - law.loc) / law.scale, inside=bool(
        np.all((law.low < (xs - law.loc) / law.scale) & ((xs - law.loc) / law.scale < law.high))))
    np.testing.assert_allclose(cdf, frozen.cdf(xs), rtol=1e-9, atol=1e-300)
    np.testing.assert_allclose(sf, frozen.sf(xs), rtol=1e-6, atol=1e-300)
    outside = np.array([law.loc + law.scale * law.low - 1.0, law.loc + law.scale * law.high + 1.0])
    if np.all(np.isfinite(outside)):
        c, s = law.cdf_sf((outside - law.loc) / law.scale, inside=False)
        assert c.tolist() == [0.0, 1.0] and s.tolist() == [1.0, 0.0]
    assert law.mean == pytest.approx(frozen.mean()) and law.sigma == pytest.approx(frozen.std())


@pytest.mark.parametrize('name', ['paper_beta', 'paper_gamma'])
def test_it_reads_the_worlds_multipliers_off_the_innovations(name):
    """The observed multipliers are the simulator's draws (its record), to 1e-9 of a sigma."""
    sc = load_scenario(name)
    check = ModelCheck(sc)
    sim = Simulator(sc, 5)
    rng = np.random.default_rng(5)
    seen = 0
    for _ in range(20):
        sim.reset()
        while not sim.done:
            k = sim.k
            u = rng.uniform(-0.05, 0.05, sc.m) * (rng.random(sc.m) < 0.8)
            rec = sim.make_step(u)
            status = check.observe(k, rec.state, rec.applied, rec.next_state)
            assert status.verdict is Verdict.OK and status.residual < 1e-3
            laws = [_Law(f) for f in sc.model.laws[k]]
            q = int(np.count_nonzero(u))
            idx = check._index[:q]
            assert idx.tolist() == np.flatnonzero(u).tolist()
            for i, col in enumerate(idx):
                law = laws[col]
                world = (rec.xi[col] - law.loc) / law.scale
                assert abs(check._std[i] - world) * law.scale < 1e-9 * law.sigma
            seen += q
    assert check.status().observations == seen > 200


def test_a_command_of_zero_observes_nothing_and_the_dynamics_are_still_checked(beta):
    check = ModelCheck(beta)
    x = beta.x0
    nxt = beta.a[0] @ x
    status = check.observe(0, x, np.zeros(3), nxt)
    assert status.observations == 0 and status.verdict is Verdict.OK and status.steps == 1
    off_span = nxt + np.array([0.0, 0.0, 0.0, 1e-3, 0.0, 0.0])
    status = check.observe(1, x, np.zeros(3), off_span)
    assert status.verdict is Verdict.REJECTED and status.cause.startswith('dynamics')
    assert status.rejected_after == 2


@pytest.mark.parametrize('fault,within,cause', [
    (WorldFault(efficiency=0.9), 2, 'mean low'), (WorldFault(stuck_axis=2), 1, 'mean low'),
    (WorldFault(efficiency=1.08), 3, 'mean high'), (WorldFault(variance=9.0), 25, None),
    (WorldFault(family='two_point'), 60, 'shape')])
def test_faults_are_rejected_in_the_closed_loop(beta, fault, within, cause):
    """
    VP over dispersed states, the check carried from episode to episode as a node's is.

    ``within``: transitions from the first that observed a multiplier (a state the planner
    cannot certify from is flown with zero input, which shows no multiplier).
    """
    planner = RecedingHorizonPlanner(beta, precompile=False)
    sim = Simulator(beta, 0, fault=fault)
    status, first = None, 0
    for e in range(40):
        x = sim.reset(seed=e, x0=beta.x0 + DISPERSED.sample(1, e))
        planner.reset()
        while not sim.done:
            step = planner.make_step(sim.k, x)
            x = sim.make_step(step.command).next_state
            status = planner.observe(sim.k, x)
            first = first or (status.steps if status.observations else 0)
        if status.verdict is Verdict.REJECTED:
            break
    assert status.verdict is Verdict.REJECTED, status
    assert status.rejected_after - first + 1 <= within, (status, first)
    assert cause is None or status.cause == cause
    planner.reset_model_check()
    assert planner.model_check.status().steps == 0


def test_the_nominal_closed_loop_is_not_rejected_and_plans_say_the_check(beta):
    res = closed_loop(beta, episodes=60, seed=4, dispersion=DISPERSED)
    assert res.model_check['checked'] == 60 and res.model_check['rejected'] == 0
    planner = RecedingHorizonPlanner(beta, precompile=False)
    sim = Simulator(beta, 0, fault=WorldFault(efficiency=0.9))
    rec = fly_episode(planner, sim, seed=0, episode=0)
    assert rec.model_check == 'rejected' and rec.model_cause == 'mean low'
    x = sim.reset(seed=1)
    planner.reset()                          # a new episode: the evidence stays
    step = planner.make_step(0, x)
    assert step.model_rejected and step.certified
    assert 'rejected' in step.model_check.describe()


def test_switched_off_or_untestable_models_say_why(beta):
    off = RecedingHorizonPlanner(beta, PlannerConfig(model_check='off'), precompile=False)
    assert off.model_check.status().verdict is Verdict.OFF
    assert 'switched off' in off.model_check.status().describe()
    noisy = load_scenario({**_paper_beta_dict(), 'process_noise': {
        'covariance': np.diag([1e-6] * 6).tolist()}})
    status = ModelCheck(noisy).status()
    assert status.verdict is Verdict.OFF and 'process noise' in status.cause
    planner = RecedingHorizonPlanner(beta, precompile=False)
    before = planner.model_check
    planner.reconfigure(PlannerConfig(alpha=0.1))
    assert planner.model_check is before                  # not a check setting: kept
    planner.reconfigure(PlannerConfig(model_check_rate=1e-2))
    assert planner.model_check is not before              # a check setting: anew
    with pytest.raises(ConfigError, match='model_check_rate'):
        PlannerConfig(model_check_rate=0.0)
    with pytest.raises(ConfigError, match='model_check'):
        PlannerConfig(model_check='maybe')


def _paper_beta_dict():
    from ccoc_ros.model.scenario_file import resolve_scenario_path
    from ccoc_ros.yaml_reader import parse_yaml
    return parse_yaml(resolve_scenario_path('paper_beta').read_text())


def test_basilisk_in_geo_is_the_model_and_in_an_eccentric_leo_it_is_not(beta):
    """The paper's GEO case flown by Basilisk: no alarm, residuals far inside the band."""
    planner = RecedingHorizonPlanner(beta, precompile=False)
    sim = Simulator(beta, 2, plant='basilisk')
    worst = 0.0
    for e in range(8):
        x = sim.reset(seed=e, x0=beta.x0 + DISPERSED.sample(3, e))
        planner.reset()
        while not sim.done:
            x = sim.make_step(planner.make_step(sim.k, x).command).next_state
            worst = max(worst, planner.observe(sim.k, x).residual)
    status = planner.model_check.status()
    assert status.verdict is Verdict.OK and status.observations > 20, status
    assert worst < 0.1, worst
    leo = load_scenario('leo_beta_eccentric')
    rec = fly_episode(RecedingHorizonPlanner(leo, precompile=False),
                      Simulator(leo, 0, plant='basilisk'), seed=0, episode=0)
    assert rec.model_check == 'rejected' and rec.model_rejected_after == 1
    assert rec.model_cause.startswith('dynamics')


def test_a_campaign_reports_the_check_per_cell(tmp_path):
    """A small dispersed paper_beta campaign, 0.9 efficiency: VP and the check off."""
    from ccoc_ros.campaign.config import parse_campaign
    from ccoc_ros.campaign.runner import run_campaign
    from support.campaigns import SMALL
    campaign = parse_campaign({**SMALL, 'episodes': 9, 'fault': {'efficiency': 0.9},
                               'sweep': {'model_check': ['on', 'off']}})
    summary = run_campaign(campaign, tmp_path / 'out', workers=1, quiet=True).summary
    on, off = summary['cells']
    assert on['episodes_model_checked'] == 9 and off['episodes_model_checked'] == 0
    rejected = on['episodes_model_rejected']
    assert rejected >= 7 and on['model_causes'] == {'mean low': rejected}
    assert on['model_rejected_after']['median'] <= 2
    assert off['episodes_model_rejected'] == 0 and off['model_rejected_after'] is None
    assert on['satisfaction'] == off['satisfaction']           # report only: the same flight
    md = (tmp_path / 'out' / 'summary.md').read_text()
    assert f'{rejected} of 9' in md and f'mean low {rejected}' in md
