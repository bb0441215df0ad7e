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

"""Receding-horizon planner (no ROS): risk accounting, fallbacks, validation."""

from ccoc_ros import ConfigError, load_scenario
from ccoc_ros.closed_loop.planner import (
    Fallback, PlannerConfig, RecedingHorizonPlanner, RiskMode, StateEnvelope)
from ccoc_ros.closed_loop.simulator import Simulator
from ccoc_ros.tools.paper import paper_config
import numpy as np
import pytest


@pytest.fixture(scope='module')
def planner(gamma):
    return RecedingHorizonPlanner(gamma)


def test_first_step_is_the_open_loop_solution(gamma, planner):
    from ccoc_ros import solve
    planner.reset()
    step = planner.make_step(0, gamma.x0)
    assert step.certified and step.fallback is Fallback.NONE
    np.testing.assert_allclose(step.command, solve(gamma).inputs[0], atol=1e-12)
    assert step.risk_budget == pytest.approx(0.15) and step.risk_spent == 0.0
    assert step.predicted.shape == (6, 6) and step.plan.shape == (5, 3)


def test_risk_of_flown_steps_is_carried(gamma, planner):
    planner.reset()
    sim = Simulator(gamma, seed=3)
    x = sim.reset()
    spent = []
    for k in range(gamma.horizon):
        step = planner.make_step(k, x)
        assert step.certified
        assert step.risk_budget == pytest.approx(0.15 - step.risk_spent)
        assert step.risk_spent + step.risk_planned <= 0.15 + 1e-12
        spent.append(step.risk_spent)
        x = sim.make_step(step.command).next_state
    assert np.all(np.diff(spent) >= 0) and spent[-1] <= 0.15
    assert not planner.history_lost


def test_fresh_mode_gives_full_alpha(gamma):
    p = RecedingHorizonPlanner(gamma, PlannerConfig(risk_mode='fresh'), precompile=False)
    p.make_step(0, gamma.x0)
    step = p.make_step(1, gamma.mean_trajectory(p.make_step(0, gamma.x0).plan)[1])
    assert step.risk_budget == 0.15


def test_infeasible_state_falls_back_to_zero_then_to_the_last_plan(gamma, planner):
    planner.reset()
    far = np.array([60.0, 0.0, 25.0, 0.0, 0.0, 0.0])
    step = planner.make_step(0, far)
    assert step.fallback is Fallback.ZERO and not step.certified
    np.testing.assert_array_equal(step.command, np.zeros(3))
    assert 'infeasible' in step.reason
    planner.reset()
    good = planner.make_step(0, gamma.x0)
    bad = planner.make_step(1, far)
    assert bad.fallback is Fallback.PREVIOUS_PLAN
    np.testing.assert_array_equal(bad.command, good.plan[1])
    assert gamma.inputs.contains(bad.command)


def test_joining_mid_episode_marks_the_history_lost(gamma):
    p = RecedingHorizonPlanner(gamma, precompile=False)
    x2 = gamma.mean_trajectory(p.make_step(0, gamma.x0).plan)[2]
    p.reset()
    step = p.make_step(2, x2)
    assert step.certified and p.history_lost and step.plan.shape == (3, 3)


@pytest.mark.parametrize('kwargs,match', [
    ({'method': 'scenario'}, 'not accepted here'), ({'allocation': 'x'}, 'allocation'),
    ({'risk_mode': 'maybe'}, 'risk mode'), ({'max_iterations': 0}, 'max_iterations'),
    ({'time_limit': -1.0}, 'time_limit'), ({'solve_deadline': -1.0}, 'solve_deadline'),
    ({'solve_deadline': 0.0}, 'solve_deadline'), ({'solve_deadline': 'soon'}, 'solve_deadline')])
def test_bad_config(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        PlannerConfig(**kwargs)


def test_bad_calls(planner):
    with pytest.raises(ConfigError, match='step'):
        planner.make_step(5, np.zeros(6))
    with pytest.raises(ConfigError, match='state'):
        planner.make_step(0, np.array([np.nan] * 6))
    with pytest.raises(ConfigError, match='alpha'):
        RecedingHorizonPlanner(load_scenario('paper_gamma'), PlannerConfig(alpha=1.0),
                               precompile=False)
    # any alpha in (0, 1), VP's lam >= lam_min kept explicit (issue 25)
    RecedingHorizonPlanner(load_scenario('paper_gamma'), PlannerConfig(alpha=0.3),
                           precompile=False)


def test_time_limit():
    sc = load_scenario(paper_config('gamma'))
    # Out of time before any certified plan: a reported fallback, never an unchecked command.
    p = RecedingHorizonPlanner(sc, PlannerConfig(time_limit=1e-6), precompile=False)
    step = p.make_step(0, sc.x0)
    assert step.fallback is Fallback.ZERO and 'time limit' in step.reason
    # A budget that covers the first certified plan keeps the best one found.
    p = RecedingHorizonPlanner(sc, PlannerConfig(allocation='refined', time_limit=0.05),
                               precompile=False)
    assert p.make_step(0, sc.x0).certified
    assert RiskMode('carry') is RiskMode.CARRY


def _fly(planner, scenario, seed=3):
    """Fly one episode; return each re-plan's wall time, s."""
    sim = Simulator(scenario, seed=seed)
    x, times = sim.reset(), []
    for k in range(scenario.horizon):
        step = planner.make_step(k, x)
        times.append(step.solve_time_s)
        x = sim.make_step(step.command).next_state
    return times


def test_a_tiny_deadline_is_missed_by_every_plan_and_a_huge_one_by_none(gamma):
    tiny = RecedingHorizonPlanner(gamma, PlannerConfig(solve_deadline=1e-6), precompile=False)
    times = _fly(tiny, gamma)
    book = tiny.deadline
    assert (book.solves, book.misses) == (gamma.horizon, gamma.horizon)
    assert book.last_overrun == pytest.approx(times[-1] - 1e-6)
    assert book.worst_overrun == pytest.approx(max(times) - 1e-6)
    # A miss changes nothing: the plans were used, certified, as without a deadline.
    assert not tiny.history_lost
    tiny.reset()                                 # a new episode: the counts are kept
    assert tiny.deadline.misses == gamma.horizon
    huge = RecedingHorizonPlanner(gamma, PlannerConfig(solve_deadline=3600.0),
                                  precompile=False)
    _fly(huge, gamma)
    assert (huge.deadline.solves, huge.deadline.misses) == (gamma.horizon, 0)
    assert huge.deadline.last_overrun is None and huge.deadline.worst_overrun is None
    # No deadline (the default): nothing is a miss.
    none = RecedingHorizonPlanner(gamma, precompile=False)
    _fly(none, gamma)
    assert none.deadline.deadline is None and none.deadline.misses == 0


def test_a_deadline_miss_leaves_the_plans_as_they_were(gamma):
    tiny = RecedingHorizonPlanner(gamma, PlannerConfig(solve_deadline=1e-6), precompile=False)
    free = RecedingHorizonPlanner(gamma, precompile=False)
    for planner in (tiny, free):
        planner.reset()
    a, b = tiny.make_step(0, gamma.x0), free.make_step(0, gamma.x0)
    assert a.certified and b.certified and tiny.deadline.misses == 1
    np.testing.assert_array_equal(a.command, b.command)


def test_a_new_deadline_applies_to_the_next_plans_and_keeps_the_counts(gamma):
    p = RecedingHorizonPlanner(gamma, PlannerConfig(solve_deadline=1e-6), precompile=False)
    first = p.make_step(0, gamma.x0)
    p.reconfigure(PlannerConfig(solve_deadline=3600.0))
    p.make_step(1, gamma.mean_trajectory(first.plan)[1])
    assert (p.deadline.deadline, p.deadline.solves, p.deadline.misses) == (3600.0, 2, 1)


def test_a_skipped_step_marks_the_history_lost(gamma):
    p = RecedingHorizonPlanner(gamma, precompile=False)
    first = p.make_step(0, gamma.x0)
    assert not p.history_lost
    p.make_step(2, gamma.mean_trajectory(first.plan)[2])     # the state of step 1 never came
    assert p.history_lost


def test_the_state_envelope(gamma):
    env = StateEnvelope.of(gamma)
    assert env.max_position == pytest.approx(10 * np.linalg.norm(gamma.x0[:3]) + 1000.0)
    # Impulsive inputs: the velocity rows of B are the identity, so the reach is N |u|max.
    assert env.max_speed == pytest.approx(10 * (5 * np.sqrt(3) * 0.1) + 1.0, rel=1e-3)
    assert env.violation(gamma.x0) == ''
    assert 'max_position' in env.violation(np.array([1e300, 0, 0, 0, 0, 0]))
    assert 'max_speed' in env.violation(np.array([0, 0, 0, 0, -1e300, 1e300]))
    assert StateEnvelope.of(gamma, max_position=5.0).violation(gamma.x0).startswith('|position|')
    assert StateEnvelope.of(gamma, max_speed=2.0).max_position == env.max_position
    for bad in (0.0, -1.0, float('nan'), float('inf')):
        with pytest.raises(ConfigError):
            StateEnvelope(bad, 1.0)


def test_a_warm_started_replan_certifies_at_the_cold_cost(gamma):
    from ccoc_ros.solvers.compiled import compile_problem
    planner = RecedingHorizonPlanner(gamma, precompile=False)
    first = planner.make_step(0, gamma.x0)
    sim = Simulator(gamma, seed=3)
    sim.reset(seed=3)
    x = sim.make_step(first.command).next_state
    shifted = first.plan[1:]
    assert np.array_equal(planner._shifted(1), shifted)
    step = planner.make_step(1, x)
    sol = step.solution
    assert step.certified and sol.certified and 'warm start' in sol.extra['note']
    cold = compile_problem(gamma.tail(1)).solve(x0=x, alpha=step.risk_budget)
    assert cold.certified and 'note' not in cold.extra
    # The same KKT point: both stop at the relative KKT residual 1e-6 of the optimality phase,
    # from other starts, so the costs agree to that order and not to the last digit.
    assert sol.cost == pytest.approx(cold.cost, rel=1e-6)
    assert sol.risk_bound <= step.risk_budget
    # A start that is not certifiable falls back to the cold solve: the same answer.
    coast = compile_problem(gamma.tail(1)).solve(x0=x, alpha=step.risk_budget,
                                                 start=np.zeros_like(shifted))
    assert coast.cost == pytest.approx(cold.cost, rel=1e-12)
    assert 'warm start' not in str(coast.extra.get('note', ''))
    off = RecedingHorizonPlanner(gamma, precompile=False, warm_start=False)
    off.make_step(0, gamma.x0)
    assert off._shifted(1) is None


def test_the_first_plan_is_bounded_from_below_when_asked(gamma):
    """``lower_bound: first``: the plan from x(0) carries a sound bound, the re-plans none."""
    import math
    from ccoc_ros.closed_loop.episode import fly_episode
    p = RecedingHorizonPlanner(gamma, PlannerConfig(lower_bound='first'), precompile=False)
    sim = Simulator(gamma, seed=3)
    rec = fly_episode(p, sim, seed=3, episode=0)
    assert rec.certified_steps == gamma.horizon
    assert 0.0 < rec.open_loop_lower_bound <= rec.open_loop_cost
    assert rec.open_loop_gap == pytest.approx(
        (rec.open_loop_cost - rec.open_loop_lower_bound) / rec.open_loop_cost)
    step = p.make_step(1, sim.scenario.mean_trajectory(p.make_step(0, gamma.x0).plan)[1])
    assert step.certified and math.isnan(step.solution.lower_bound)
    off = fly_episode(RecedingHorizonPlanner(gamma, precompile=False), sim, seed=3, episode=0)
    assert math.isnan(off.open_loop_lower_bound) and off.cost == pytest.approx(rec.cost)
    with pytest.raises(ConfigError, match='lower_bound'):
        PlannerConfig(lower_bound='sometimes')
