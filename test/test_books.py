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
The closed-loop risk books (:mod:`ccoc_ros.closed_loop.books`) against brute-force sampling.

A fallback step used to book the earlier plan's share, a bound given an earlier state; from a
state off that plan's path the step's real risk is far higher. Checked here: the booking of
every step is at least the step's violation probability from its own state, measured by
sampling ``B(k)`` directly from the scenario's model (not the package's moment maps), and a
closed loop whose re-plans fail flies within what its books bound.
"""

import math

from ccoc_ros import load_scenario
from ccoc_ros.analysis.stats import clopper_pearson
from ccoc_ros.bounds import get_bound
from ccoc_ros.closed_loop.books import sampled_step_risk, step_risk, tail_step_risk
from ccoc_ros.closed_loop.dispersion import Dispersion
from ccoc_ros.closed_loop.episode import fly_episode
from ccoc_ros.closed_loop.planner import Fallback, PlannerConfig, RecedingHorizonPlanner
from ccoc_ros.closed_loop.simulator import Simulator
from ccoc_ros.errors import ConfigError
from ccoc_ros.solvers.compiled import compile_problem
import numpy as np
import pytest


def _miss_rate(sc, k, x, u, draws, seed):
    """Count by brute force the draws of B(k) (the model's own sampler) missing step k+1's box."""
    rng = np.random.default_rng(seed)
    xi = sc.model.sample(rng, draws)[:, k]                     # (S, p)
    b = sc.model.offset[k][None] + np.einsum('sl,lnm->snm', xi, sc.model.basis[k])
    x1 = sc.a[k] @ x + b @ u                                   # (S, n)
    if sc.noise_cov is not None:
        x1 = x1 + rng.multivariate_normal(np.zeros(sc.n), sc.noise_cov[k], draws)
    miss = np.any(x1 @ sc.g[k].T > sc.h[k][None], axis=1)
    return int(np.count_nonzero(miss))


def _vp_by_hand(sc, k, x, u):
    """Write out the VP bound of step k+1 from the model's mean and covariance."""
    mean = sc.a[k] @ x + sc.model.mean_matrix()[k] @ u
    cols = np.einsum('lnm,m->ln', sc.model.basis[k], u)        # B_l u, (p, n)
    cov = cols.T @ sc.model.cov[k] @ cols
    total = 0.0
    for g, h in zip(sc.g[k], sc.h[k]):
        std = math.sqrt(max(float(g @ cov @ g), 0.0))
        if std == 0.0:
            total += float(g @ mean > h)
            continue
        lam = (h - float(g @ mean)) / std
        total += 4.0 / 9.0 / (1.0 + lam * lam) if lam >= math.sqrt(5.0 / 3.0) else 1.0
    return min(total, 1.0)


def test_a_tail_bound_is_the_formula_of_the_model():
    sc = load_scenario('paper_beta')
    rng = np.random.default_rng(5)
    for k in (0, 2, 4):
        problem = compile_problem(sc.tail(k))
        for _ in range(5):
            spread = np.array([1, 1, 1, 2e-3, 2e-3, 2e-3])
            x = sc.x0 * (1.0 - k / 5.0) + rng.uniform(-0.5, 0.5, sc.n) * spread
            u = rng.uniform(-0.02, 0.02, sc.m)
            got = tail_step_risk(problem, x, u, get_bound('vp'))
            assert got.certificate == 'vp' and not got.sampled
            assert got.risk == pytest.approx(_vp_by_hand(sc, k, x, u), rel=1e-9, abs=1e-15)


def test_the_sampled_bound_covers_the_brute_force_rate():
    sc = load_scenario('paper_beta')
    problem = compile_problem(sc.tail(4))
    plan = compile_problem(sc).solve().inputs
    x = sc.mean_trajectory(plan)[4] + np.array([0.3, -0.2, 0.1, 0, 0, 0])
    u = plan[4]
    got = sampled_step_risk(problem, x, u, samples=4000, confidence=1 - 1e-6, seed=3)
    assert got.sampled and got.samples == 4000
    again = sampled_step_risk(problem, x, u, samples=4000, confidence=1 - 1e-6, seed=3)
    assert again == got                                          # seeded
    misses = _miss_rate(sc, 4, x, u, 200_000, 11)
    assert clopper_pearson(misses, 200_000, 0.999)[0] <= got.risk
    with pytest.raises(ConfigError):
        step_risk(problem, x, u, 'no_such_bound', samples=10, confidence=0.9, seed=0)


@pytest.mark.parametrize('method', ['vp', 'sampled'])
def test_a_fallback_books_the_risk_of_its_input_at_the_state_it_is_flown_from(method):
    """
    Issue 25: off the plan's path the old share was far below the step's real risk.

    Steps 0 .. 3 are certified along the mean path; step 4 arrives 2.5 cm past it towards the
    docking box's far face and its re-plan fails (injected): the previous plan's last input is
    flown. Its booking is at least the brute-force miss rate from that state (about 0.96 for
    VP's input, 0.34 for the sampled one's), where the old books booked the earlier plan's
    share (0.088, 0.028).
    """
    sc = load_scenario('paper_beta')
    planner = RecedingHorizonPlanner(sc, PlannerConfig(method=method, samples=2000),
                                     precompile=False)
    x, booked = sc.x0, []
    for k in range(4):
        step = planner.make_step(k, x)
        assert step.certified and step.books_exceeded == 0.0
        rows = planner._problem(k).moments.step == 1
        assert step.risk_booked == pytest.approx(float(np.sum(step.solution.risk[rows])))
        booked.append(step)
        x = sc.a[k] @ x + sc.model.mean_matrix()[k] @ step.command
    old_share = float(np.sum(step.solution.risk[planner._problem(3).moments.step == 2]))
    x4 = x + np.array([0.025, 0.0, 0.0, 0.0, 0.0, 0.0])
    real = planner._problem(4).solve

    def failing(**kwargs):
        raise ConfigError('samples', 'injected: no certified re-plan')

    planner._problem(4).solve = failing
    try:
        step = planner.make_step(4, x4)
    finally:
        planner._problem(4).solve = real
    assert step.fallback is Fallback.PREVIOUS_PLAN and 'injected' in step.reason
    assert step.certificate == method and step.risk_booked == step.risk_planned
    rate_low = clopper_pearson(_miss_rate(sc, 4, x4, step.command, 100_000, 12),
                               100_000, 0.999)[0]
    assert old_share < 0.1 < rate_low <= step.risk_booked
    planner.close_books(5)
    spent = sum(s.risk_booked for s in booked) + step.risk_booked
    assert planner.risk_spent == pytest.approx(spent)
    assert planner.books_exceeded_step == 5 and step.books_exceeded == pytest.approx(
        spent - 0.15)
    assert planner.sampled_steps == sum(s.certificate == 'sampled' for s in (*booked, step))


#: Where the injected re-plan failure starts: the mean landing's x past this (the face: 2 m).
LANDING = 1.985


def test_re_plans_that_fail_on_drifted_states_stay_within_what_the_books_bound():
    """
    Re-plans that fail where the loop has drifted (injected at step 4, past the mean path).

    Exactly the selection that voided the old books: a fallback only on the bad paths. Over
    200 dispersed episodes the violation rate is below the books' ``E[B]`` (VP: no sampled
    bound), every episode's books say whether they passed alpha, and no book is void.
    """
    sc = load_scenario('paper_beta')
    planner = RecedingHorizonPlanner(sc, PlannerConfig())
    problem = planner._problem(4)
    real = problem.solve
    b_mean = sc.model.mean_matrix()[4]

    def drifted(**kwargs):
        # the re-plan fails where the last plan's input would land near the box's far face
        active = planner._state.active
        old = active.inputs[4 - active.start]
        if (sc.a[4] @ kwargs['x0'] + b_mean @ old)[0] > LANDING:
            raise ConfigError('samples', 'injected: no certified re-plan from here')
        return real(**kwargs)

    problem.solve = drifted
    disp = Dispersion('uniform', [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])
    recs = [fly_episode(planner, Simulator(sc), seed=4, episode=e, dispersion=disp)
            for e in range(200)]
    fallbacks = sum(r.fallback_steps for r in recs)
    assert 20 < fallbacks < 200
    assert not any(r.books_void for r in recs) and all(r.sampled_steps == 0 for r in recs)
    books = float(np.mean([r.risk_spent for r in recs]))
    misses = sum(not r.success for r in recs)
    assert clopper_pearson(misses, len(recs), 0.99)[0] <= books
    for r in recs:
        assert (r.books_exceeded_step > 0) == (r.risk_spent > 0.15)
        counts = dict(item.split('=') for item in r.certificates.split(',') if item)
        assert sum(int(v) for v in counts.values()) == r.certified_steps


def test_a_sampled_loop_with_few_draws_books_its_fallbacks_by_draws():
    """
    The scenario of ``ccoc campaign paper_beta_books``, small: 300 draws per sampled plan.

    Too few to certify the budget left after the first steps, so re-plans fail; each fallback
    books a bound on fresh draws (``T`` counts them) and the books add up. (The campaign's 400
    fail in a tenth of its episodes, too few of 12 for a test; with 300, 24-32 fallback steps
    on three seeds.)
    """
    sc = load_scenario('paper_beta')
    cfg = PlannerConfig(method='sampled', samples=300)
    planner = RecedingHorizonPlanner(sc, cfg)
    disp = Dispersion('uniform', [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])
    recs = [fly_episode(planner, Simulator(sc), seed=1, episode=e, dispersion=disp)
            for e in range(12)]
    assert sum(r.fallback_steps for r in recs) >= 8
    for r in recs:
        assert not r.books_void and r.sampled_steps >= r.fallback_steps
        assert (r.books_exceeded_step > 0) == (r.risk_spent > 0.15)


def test_the_ledger_books_what_was_commanded_and_loses_the_history_it_cannot_cover():
    from ccoc_ros.closed_loop.books import Ledger, StepRisk
    books = Ledger()
    books.joined(-1, 0)                          # the episode's first state: nothing lost
    books.book(0, StepRisk(0.04, 'vp'))
    books.account(1, alpha=0.1)
    assert books.spent == 0.04 and books.accounted == 1 and not books.history_lost
    books.book(1, StepRisk(0.07, 'sampled', samples=1000, violations=3))
    assert books.exceeded(StepRisk(0.07, 'vp'), 0.1) == pytest.approx(0.01)
    books.account(3, alpha=0.1)                  # step 3 flown without a command from here
    assert books.spent == pytest.approx(0.11) and books.sampled_steps == 1
    assert books.exceeded_step == 2 and books.history_lost
    late = Ledger()
    late.joined(-1, 3)                           # joined mid-episode: steps 1..3 not on the books
    assert late.accounted == 3 and late.history_lost
    skipped = Ledger()
    skipped.joined(1, 3)                         # a state of step 2 never planned from
    assert skipped.history_lost and skipped.accounted == 0
