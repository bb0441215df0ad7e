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

"""closed_loop.widen: re-certify from the multipliers observed (issue 27, item 4)."""

from dataclasses import replace

from ccoc_ros.closed_loop.dispersion import Dispersion
from ccoc_ros.closed_loop.planner import Fallback, RecedingHorizonPlanner
from ccoc_ros.closed_loop.settings import PlannerConfig
from ccoc_ros.closed_loop.simulator import Simulator
from ccoc_ros.closed_loop.widen import (_variance_bound, Estimate, estimate, margins,
                                        MIN_OBSERVATIONS, observed_draws, trimmed_mean, widened)
from ccoc_ros.closed_loop.world import WorldFault
from ccoc_ros.errors import ConfigError
from ccoc_ros.solvers.compiled import compile_problem
import numpy as np
import pytest
import scipy.stats

DISPERSED = Dispersion('uniform', [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])


@pytest.mark.parametrize('law', [scipy.stats.norm(0.855, 0.016),
                                 scipy.stats.beta(152.0, 8.0, scale=0.9)])
def test_the_bounds_cover_the_law_at_their_confidence(law):
    """2000 samples of 40: every mean interval and variance bound holds together >= 1 - delta."""
    rng = np.random.default_rng(1)
    delta, misses = 0.2, 0
    for _ in range(2000):
        est = estimate([law.rvs(40, random_state=rng) for _ in range(3)], 1, delta)
        covered = (np.all(np.abs(est.mean - law.mean()) <= est.radius)
                   and np.all(est.variance >= law.var()))
        misses += not covered
    assert misses / 2000 <= delta + 3 * np.sqrt(delta * (1 - delta) / 2000), misses


def test_the_quantiles_and_the_trimmed_mean_are_scipy_stats_to_the_bit():
    """The estimate calls scipy.special (what scipy.stats calls) and its own trimmed mean."""
    import scipy.special
    rng = np.random.default_rng(11)
    for _ in range(2000):
        x = rng.standard_normal(int(rng.integers(1, 400))) * rng.uniform(1e-3, 10.0)
        cut = float(rng.uniform(0.0, 0.4999))
        assert trimmed_mean(x, cut) == float(scipy.stats.trim_mean(x, cut))
        each, df = float(10 ** rng.uniform(-9, -0.5)), int(rng.integers(1, 2000))
        assert scipy.special.stdtrit(df, 1 - each / 2) == scipy.stats.t.ppf(1 - each / 2, df)
        assert 2 * scipy.special.gammaincinv(df / 2, each) == scipy.stats.chi2.ppf(each, df)
        assert scipy.special.ndtri(1 - each) == scipy.stats.norm.ppf(1 - each)


def test_heavy_tails_widen_the_variance_bound():
    """A Laplace law (excess kurtosis 3): the chi-square bound alone misses far too often."""
    rng = np.random.default_rng(5)
    law, each, trials = scipy.stats.laplace(0.855, 0.011), 1e-2, 2000
    chi_miss = bound_miss = 0
    for _ in range(trials):
        x = law.rvs(300, random_state=rng)
        s2 = float(np.var(x, ddof=1))
        chi_miss += (299 * s2 / scipy.stats.chi2.ppf(each, 299)) < law.var()
        bound_miss += _variance_bound(x, s2, each) < law.var()
    assert chi_miss / trials > 3 * each                 # the normal-theory bound alone
    assert bound_miss / trials < 0.5 * chi_miss / trials and bound_miss / trials < 2.5 * each
    assert _variance_bound(np.full(50, 0.9), 0.0, each) == 0.0        # a stuck axis


def test_too_few_observations_or_a_mixture_say_so():
    rng = np.random.default_rng(2)
    few = estimate([rng.normal(size=MIN_OBSERVATIONS - 1)] * 3, 7, 1e-3)
    assert isinstance(few, str) and 'axis 0' in few and 'transition 7' in few
    two = np.where(rng.random(400) < 0.5, 0.8, 0.95) + rng.normal(0, 0.005, 400)
    mixed = estimate([two, two, two], 1, 1e-3)
    assert isinstance(mixed, Estimate) and not mixed.unimodal
    assert 'Cantelli' in mixed.describe()


def test_the_margin_bounds_every_mean_the_intervals_allow(beta):
    """Brute force: the mean of every half-space under means at the box's vertices."""
    tail = beta.tail(1)
    radius, ubar = np.array([0.01, 0.02, 0.005]), np.array([0.03, 0.01, 0.02])
    bound = margins(tail, radius, ubar)
    rng = np.random.default_rng(3)
    base = tail.model.mean[0]
    worst = [np.zeros_like(b) for b in bound]
    for _ in range(300):
        u = rng.uniform(-1, 1, (tail.horizon, 3)) * ubar
        shift = rng.choice([-1.0, 1.0], 3) * radius
        moved = replace(tail, model=replace(tail.model, mean=np.tile(base + shift,
                                                                     (tail.horizon, 1))))
        a, b = tail.mean_trajectory(u, beta.x0), moved.mean_trajectory(u, beta.x0)
        for t, g in enumerate(tail.g, start=1):
            worst[t - 1] = np.maximum(worst[t - 1], np.abs(g @ (b[t] - a[t])))
    for w, m in zip(worst, bound):
        assert np.all(w <= m + 1e-12) and np.all(w >= 0.5 * m - 1e-12)


def test_a_widened_plan_holds_for_laws_within_its_bounds(beta):
    """Brute-force sampling of worlds at the corners of the estimate: risk <= its bound."""
    tail = beta.tail(0)
    est = Estimate(np.full(3, 0.8552), np.full(3, 0.0023), np.full(3, 0.017 ** 2),
                   np.full(3, 0.016 ** 2), np.full(3, 700), 2, 1e-3, True)
    ubar = np.full(3, 0.025)
    sol = compile_problem(widened(tail, est, ubar)).solve(method='vp', x0=beta.x0,
                                                          alpha=0.149)
    assert sol.ok and np.all(np.abs(sol.inputs) <= ubar + 1e-12)
    rng = np.random.default_rng(4)
    nominal = compile_problem(tail).solve(method='vp', x0=beta.x0, alpha=0.149)
    for mean in (0.8529, 0.8575):
        for sd in (0.017, 0.012):
            # a beta law of that mean and standard deviation (unimodal, log-concave)
            common = mean * (1 - mean) / sd ** 2 - 1
            law = scipy.stats.beta(mean * common, (1 - mean) * common)
            xi = law.rvs((40_000, tail.horizon, 3), random_state=rng)
            miss = _miss_rate(tail, sol.inputs, xi)
            assert miss <= sol.risk_bound + 4 * np.sqrt(sol.risk_bound / 40_000), (mean, sd)
            # without widening, the scenario's plan breaks its promise in that world
            assert _miss_rate(tail, nominal.inputs, xi) > nominal.risk_bound


def _miss_rate(tail, inputs, xi):
    """Give the share of draws ``xi`` (S, N, p) under which some half-space is missed."""
    ok = np.ones(xi.shape[0], dtype=bool)
    states = np.repeat(tail.x0[None], xi.shape[0], axis=0)
    for k in range(tail.horizon):
        bk = np.einsum('sl,lnm->snm', xi[:, k], tail.model.basis[k])
        states = states @ tail.a[k].T + np.einsum('snm,m->sn', bk, inputs[k])
        ok &= np.all(states @ tail.g[k].T <= tail.h[k], axis=1)
    return 1.0 - ok.mean()


def test_the_planner_widens_once_it_has_seen_enough(beta):
    """A degraded thruster over a node's life: widened plans appear, booked with delta."""
    planner = RecedingHorizonPlanner(beta, PlannerConfig(on_model_rejected='widen'),
                                     precompile=False)
    sim = Simulator(beta, 0, fault=WorldFault(efficiency=0.9))
    seen, met = [], []
    for e in range(30):
        x = sim.reset(seed=e, x0=beta.x0 + DISPERSED.sample(0, e))
        planner.reset()
        while not sim.done:
            step = planner.make_step(sim.k, x)
            seen.append(step)
            x = sim.make_step(step.command).next_state
            planner.observe(sim.k, x)
        met.append(sim.result().success)
    # the README's figure, small: the targets met again once the loop has seen enough
    # (`ccoc bench --only widen`: 0.990 over episodes 50-99 of 10 lives; report: 0)
    assert np.mean(met[15:]) >= 0.85 and not any(met[:1])
    widened_steps = [s for s in seen if s.certificate.endswith('-widened')]
    assert len(widened_steps) > 20
    first = widened_steps[0]
    assert first.certified and first.model_rejected and 'multipliers since' in first.widened
    assert first.risk_booked >= 1e-3                          # delta is booked with it
    assert any(s.fallback is Fallback.ESTIMATE or 'not widened' in s.widened for s in seen)
    est = planner.model_check.estimate(1e-3)
    assert isinstance(est, Estimate) and np.all(np.abs(est.mean - 0.855) < 0.01)
    report = RecedingHorizonPlanner(beta, precompile=False)
    assert report.model_check.estimate(1e-3) == 'the model is not rejected'


def test_a_dynamics_rejection_is_not_widened(beta):
    planner = RecedingHorizonPlanner(beta, PlannerConfig(on_model_rejected='widen'),
                                     precompile=False)
    x = beta.x0
    step = planner.make_step(0, x)
    off = beta.a[0] @ x + beta.model.mean_matrix()[0] @ step.command + np.r_[0, 0, 0, 1e-3, 0, 0]
    step = planner.make_step(1, off)
    assert step.model_check.cause.startswith('dynamics')
    assert 'cannot widen: the dynamics' in step.widened and step.certified


def test_widen_settings_are_checked():
    with pytest.raises(ConfigError, match='widen_delta'):
        PlannerConfig(widen_delta=0.5)
    with pytest.raises(ConfigError, match='on_model_rejected'):
        PlannerConfig(on_model_rejected='ignore')


def test_observed_rows_are_each_used_once():
    """Every re-plan of an episode reads a block of its own, every value in one row at most."""
    odd = np.arange(1, 601, 2)                                # 300 odd transitions
    values = [np.column_stack([odd, odd + 1000.0 * axis]) for axis in range(3)]
    seen = []
    for k in range(5):
        rows = observed_draws(values, 5, k)
        assert rows.shape == (20, 5 - k, 3)
        assert np.all(rows[:, :, 1] - rows[:, :, 0] == 1000)     # one transition per row-step
        seen.append(rows[:, :, 0].ravel())
    everything = np.concatenate(seen)
    assert everything.size == np.unique(everything).size == 300
    # a block is the same transitions however many came after: membership by number alone
    longer = [np.column_stack([np.arange(1, 1201, 2), np.arange(1, 1201, 2.0)])] * 3
    assert np.array_equal(observed_draws(longer, 5, 2)[:20],
                          observed_draws([v[:300] for v in longer], 5, 2))
    assert observed_draws([values[0][:4]] * 3, 5, 0).shape == (0, 5, 3)       # 4 values


def test_sampled_widen_certifies_on_observed_multipliers_alone(beta):
    """
    Sampled with widen: a plan certified on multipliers observed after the rejection.

    A degraded thruster (efficiency 0.9) flown for 2000 dispersed episodes of random commands
    feeds the check; the next episode's first plan is certified (at 1 - 1e-4: the default
    1 - 1e-6 needs about twice the data) on the odd transitions' rows
    (the even ones only estimate and calibrate), without the estimate's delta; an independent
    Monte Carlo of the world (2e5 draws of the true law) misses less than its bound.
    """
    cfg = PlannerConfig(method='sampled', on_model_rejected='widen', confidence=1 - 1e-4)
    planner = RecedingHorizonPlanner(beta, cfg, precompile=False)
    sim = Simulator(beta, 7, fault=WorldFault(efficiency=0.9))
    rng, check = np.random.default_rng(8), planner.model_check
    few = None
    for e in range(2000):
        x = sim.reset(seed=e, x0=beta.x0 + DISPERSED.sample(0, e))
        while not sim.done:
            k, u = sim.k, rng.uniform(-0.02, 0.02, 3)
            after = sim.make_step(u).next_state
            check.observe(k, x, u, after)
            x = after
        if e == 50:                                   # too few rows yet: another plan
            planner.reset()
            few = planner.make_step(0, beta.x0)
    assert few.certificate != 'sampled-widened' and few.widened, few.widened   # too few rows
    assert check.rejected_after <= 2
    planner.reset()
    step = planner.make_step(0, beta.x0)
    assert step.certificate == 'sampled-widened', step.widened
    assert 'validation rows of multipliers observed after the rejection' in step.widened
    sol = step.solution
    assert sol.extra['draws_from'] == 'data' and sol.extra['samples'] >= 300
    assert step.risk_planned == sol.risk_bound <= 0.15           # no delta: not the estimate's
    world = 0.9 * beta.model.sample(np.random.default_rng(9), 200_000)
    assert _miss_rate(beta.tail(0), step.plan, world) <= sol.risk_bound
    assert planner.model_check.observed(1, parity=1, when=True)[0].shape[1] == 2


def test_the_calibration_bench_runs_small():
    """``ccoc bench --only widen --warm``, seeded and small: both cells, their figures."""
    from ccoc_ros.tools.bench_model_check import format_warm, widen_warm
    rows = widen_warm(warm=60, episodes=3)
    assert [r['method'] for r in rows] == ['vp', 'sampled']
    for r in rows:
        assert r['episodes'] == 3 and 0.0 <= r['satisfaction'] <= 1.0
        assert r['widened_steps'] > 0.5 and r['on_rows'] == 0.0     # too few rows yet
    assert 'calibration of 60 episodes' in format_warm(rows)
