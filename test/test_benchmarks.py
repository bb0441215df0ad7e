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
Performance figures as pytest-benchmark benchmarks (not timed assertions).

Run them with ``.venv/bin/python -m pytest test/test_benchmarks.py --benchmark-enable``; in the
normal suite each runs once as a smoke test. ``ccoc bench`` prints the same figures.
"""

from ccoc_ros import load_scenario, monte_carlo, solve
from ccoc_ros.solvers.compiled import compile_problem
from ccoc_ros.tools.paper import paper_scenario
import pytest


@pytest.mark.parametrize('name', ['paper_gamma', 'paper_beta'])
@pytest.mark.parametrize('allocation', ['improved', 'paper'])
def test_bench_vp_acs(benchmark, name, allocation):
    sc = load_scenario(name)
    compile_problem(sc)
    sol = benchmark(solve, sc, method='vp', allocation=allocation)
    assert sol.certified


def test_bench_scenario_approach(benchmark, beta):
    compile_problem(beta)
    assert benchmark(solve, beta, method='scenario').certified


def test_bench_monte_carlo(benchmark, gamma):
    plan = solve(gamma).inputs
    mc = benchmark(monte_carlo, gamma, plan, samples=100_000)
    assert mc.samples == 100_000


@pytest.mark.parametrize('horizon', [5, 10, 20, 40])
def test_bench_horizon(benchmark, horizon):
    sc = paper_scenario('gamma', horizon)
    compile_problem(sc)
    assert benchmark(solve, sc).certified


@pytest.mark.parametrize('name', ['paper_gamma', 'paper_beta'])
def test_bench_sampled_per_plan(benchmark, name):
    """One sample-certified plan on a compiled problem (its calibration draws made once)."""
    problem = compile_problem(load_scenario(name))
    problem.solve(method='sampled')
    sol = benchmark(problem.solve, method='sampled')
    assert sol.certificate_name == 'sampled'


@pytest.mark.parametrize('name', ['paper_gamma', 'paper_beta'])
def test_bench_port(benchmark, name):
    """The straightforward port (authors' ACS, cvxpy U-step) the default solve is timed next to."""
    from ccoc_ros.tools.port import compile_port, solve_port
    port = compile_port(load_scenario(name))
    assert benchmark(solve_port, port).certified


@pytest.mark.parametrize('alpha', [None, 0.05])
def test_bench_default_solve_dispersed(benchmark, alpha):
    """The default solve over 4 dispersed beta states (at alpha 0.05 most have no plan)."""
    from ccoc_ros.closed_loop.dispersion import Dispersion
    sc = load_scenario('paper_beta')
    disp = Dispersion('uniform', [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])
    states = [sc.x0 + disp.sample(0, i) for i in range(4)]
    problem = compile_problem(sc)

    def run():
        return [problem.solve(x0=x, alpha=alpha) for x in states]

    sols = benchmark(run)
    assert len(sols) == 4 and (alpha is not None or all(s.certified for s in sols))


def test_bench_warm_started_replan(benchmark, gamma):
    """A re-plan at step 1 from the step-0 plan shifted by one step (the planner's warm start)."""
    sol = solve(gamma)
    problem = compile_problem(gamma.tail(1))
    x1 = gamma.mean_trajectory(sol.inputs)[1]
    warm = benchmark(problem.solve, x0=x1, start=sol.inputs[1:])
    assert warm.certified


def test_bench_sampled_closed_loop(benchmark):
    """The closed-loop figure of ``ccoc bench``: sampled re-plans of dispersed beta episodes."""
    from ccoc_ros.tools.bench import format_bench, sampled_loop
    loop = benchmark.pedantic(sampled_loop, args=(4,), rounds=1, iterations=1)
    assert loop['episodes'] == 4 and loop['sample_certified'] > 0
    assert 0.0 < loop['step_median_ms'] <= loop['step_p90_ms'] and loop['episodes_per_s'] > 0
    assert 0.0 <= loop['satisfaction'] <= 1.0 and loop['mean_cost'] > 0
    text = format_bench({'methods': [], 'monte_carlo': [], 'horizon': [], 'sampled_loop': loop})
    assert 'Sampled method in the closed loop (4 dispersed beta episodes' in text


def test_bench_bound_on_the_paper_states_next_to_a_round_of_range_programs(benchmark):
    """The bench's paper-state bound: the balls within the gap asked, tighter than a round."""
    from ccoc_ros.solvers.proofs.relaxation import GAP
    from ccoc_ros.tools import bench
    rows = benchmark.pedantic(bench.bound_figures, args=(3,), rounds=1, iterations=1)
    assert [r['case'] for r in rows] == ['gamma', 'beta']
    for r in rows:
        assert 0.0 <= r['gap'] <= min(GAP, r['round_gap']) and r['solves'] <= 6
        assert r['round_solves'] > 100 and r['median_ms'] > 0.0
    text = bench.format_bench({'methods': [], 'monte_carlo': [], 'horizon': [],
                               'bound_paper': rows})
    assert 'Lower bound with every plan, paper states' in text


def test_bench_bound_by_horizon_boxes_as_ccoc_solve_does(benchmark):
    """The bench's bound figure: the root relaxation and the boxed bound of ``ccoc solve``."""
    import inspect

    from ccoc_ros.tools import bench, cli
    box = inspect.signature(bench._bound_at).parameters['box'].default
    assert box == cli.LOWER_BOUND_BOX == cli.build_parser().parse_args(
        ['solve', 'paper_gamma']).lower_bound_time
    sc = paper_scenario('gamma', 5)
    cost = solve(sc).cost
    row = benchmark.pedantic(bench._bound_at, args=(sc, cost), rounds=1, iterations=1)
    assert row['N'] == 5 and row['box_s'] == box
    assert 0.0 <= row['boxed_gap'] <= row['root_gap'] < 0.1     # the balls tighten it (7.8%)
    text = bench.format_bench({'methods': [], 'monte_carlo': [], 'horizon': [],
                               'bound_horizon': [row]})
    assert 'Lower bound of the joint plan by horizon' in text
