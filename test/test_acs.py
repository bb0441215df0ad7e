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

"""VP-ACS reproduces the paper's tables and the improved allocation beats them."""

from ccoc_ros import load_scenario, monte_carlo, solve, Status
from ccoc_ros.bounds import get_bound
from ccoc_ros.model.published import ACS_COST_RTOL, PUBLISHED
from ccoc_ros.solvers.certificate import certify
from ccoc_ros.solvers.compiled import compile_problem, CompiledProblem, ProblemCache
from ccoc_ros.solvers.result import Allocation
from ccoc_ros.tools.paper import paper_config
import numpy as np
import pytest

MC = 20_000   # fewer than the paper's 10^5: satisfaction is far above 0.85 either way


@pytest.mark.parametrize('case,method', [('gamma', 'vp'), ('gamma', 'cantelli'), ('beta', 'vp')])
def test_paper_allocation_reproduces_the_tables(case, method):
    sc = load_scenario(f'paper_{case}')
    published = PUBLISHED[case, method]
    sol = solve(sc, method=method, allocation='paper')
    assert sol.status is Status.SOLVED and sol.certified
    assert sol.cost == pytest.approx(published.cost, rel=ACS_COST_RTOL)
    assert sol.iterations == published.iterations == 2     # as printed in both tables
    assert sol.risk_bound <= sc.alpha
    assert monte_carlo(sc, sol.inputs, samples=MC, seed=1).satisfaction >= 0.85


@pytest.mark.parametrize('name,method,limit', [
    ('paper_gamma', 'vp', 0.93e-3),
    ('paper_gamma', 'cantelli', 1.10e-3),
    ('paper_beta', 'vp', 1.01e-3),
])
def test_improved_allocation_beats_the_paper(name, method, limit):
    sc = load_scenario(name)
    sol = solve(sc, method=method, allocation='improved')
    assert sol.allocation is Allocation.IMPROVED
    assert sol.status is Status.SOLVED and sol.certified
    assert sol.cost <= limit
    assert monte_carlo(sc, sol.inputs, samples=MC, seed=2).satisfaction >= 0.85
    # Cost never rises once the first certified plan is reached (skip the uncertified start).
    hist = np.array(sol.history[1:])
    assert np.all(np.diff(hist) <= 1e-9 * hist[0])


@pytest.mark.parametrize('name,method', [('paper_gamma', 'vp'), ('paper_gamma', 'cantelli'),
                                         ('paper_beta', 'vp')])
def test_refined_allocation_is_never_worse_and_stays_certified(name, method):
    sc = load_scenario(name)
    improved = solve(sc, method=method, allocation='improved')
    refined = solve(sc, method=method, allocation='refined')
    assert refined.status is Status.SOLVED and refined.certified
    assert refined.cost <= improved.cost * (1 + 1e-9)
    hist = np.array(refined.history[1:])
    assert np.all(np.diff(hist) <= 1e-9 * hist[0])
    assert monte_carlo(sc, refined.inputs, samples=MC, seed=4).satisfaction >= 0.85
    if name == 'paper_gamma':   # risk exchanged between binding half-spaces pays off here
        assert refined.cost <= improved.cost * 0.98


@pytest.mark.parametrize('allocation', list(Allocation))
@pytest.mark.parametrize('name', ['vp', 'cantelli'])
def test_every_returned_plan_is_certified_in_floating_point(gamma, allocation, name):
    bound = get_bound(name)
    solver = CompiledProblem(gamma)
    sol = solver.solve_acs(bound=bound, allocation=allocation)
    cert = certify(solver.moments, gamma.x0, sol.inputs, sol.lambdas, bound, gamma.alpha)
    assert cert.certified, cert.reason
    assert np.all(cert.mean + sol.lambdas * cert.std <= solver.moments.h)
    assert float(np.sum(bound.risk(sol.lambdas[cert.std > 0]))) <= gamma.alpha
    assert np.all(np.abs(sol.inputs) <= 0.1)


def test_certificate_rejects_a_perturbed_plan(gamma):
    solver = compile_problem(gamma)
    vp = get_bound('vp')
    sol = solver.solve_acs(bound=vp, allocation='improved')
    bad = sol.inputs * 0.97
    cert = certify(solver.moments, gamma.x0, bad, sol.lambdas, vp, gamma.alpha)
    assert not cert.certified and 'exceeds h' in cert.reason
    cert = certify(solver.moments, gamma.x0, sol.inputs, sol.lambdas * 0.9, vp, gamma.alpha)
    assert not cert.certified and 'exceeds alpha' in cert.reason


def test_infeasible_scenario_is_a_status_not_an_exception():
    cfg = paper_config('gamma')
    # too far to dock with 0.1 m/s impulses
    cfg['initial_state'] = [60.0, 0.0, 25.0, 0.0, 0.0, 0.0]
    sol = solve(load_scenario(cfg))
    assert sol.status is Status.INFEASIBLE and not sol.certified and sol.inputs is None
    assert 'infeasible' in sol.reason.lower()


def test_iteration_limit_is_reported(gamma):
    sol = solve(gamma, allocation='paper', max_iterations=1)
    assert sol.status is Status.ITERATION_LIMIT and not sol.certified


def test_x0_and_alpha_overrides_reuse_the_compiled_problem(gamma):
    before = compile_problem(gamma).parts
    a = solve(gamma)
    b = solve(gamma, x0=gamma.x0 + np.array([0.5, 0.5, 0.0, 0.0, 0.0, 0.0]))
    c = solve(gamma, alpha=0.05)
    # same content, same compiled problem
    assert compile_problem(load_scenario('paper_gamma')).parts is before
    assert a.ok and b.ok and c.ok
    assert not np.allclose(a.inputs, b.inputs)                 # answers are not cached
    assert c.cost > a.cost and c.risk_bound <= 0.05
    assert solve(gamma).cost == pytest.approx(a.cost, rel=1e-12)


def test_shorter_remaining_horizon(gamma):
    full = solve(gamma)
    x1 = gamma.mean_trajectory(full.inputs)[1]
    tail = solve(gamma.tail(1, alpha=0.1), x0=x1)
    assert tail.ok and tail.inputs.shape == (4, 3)


def test_gaussian_bound_needs_a_gaussian_model(gamma):
    from ccoc_ros import ConfigError
    with pytest.raises(ConfigError, match='Gaussian model'):
        solve(gamma, method='gaussian')
    cfg = paper_config('gamma')
    cfg['random_model']['distribution'] = {'family': 'normal', 'loc': 1.0, 'scale': 0.0316}
    sc = load_scenario(cfg)
    g, v = solve(sc, method='gaussian'), solve(sc, method='vp')
    assert g.ok and v.ok and g.cost < v.cost     # the exact quantile is the least conservative
    assert monte_carlo(sc, g.inputs, samples=MC).satisfaction >= 0.85


@pytest.mark.parametrize('cost', ['fuel_l1', 'fuel_l2'])
def test_fuel_costs_and_norm_inputs(cost):
    cfg = paper_config('gamma')
    cfg['cost'] = cost
    cfg['inputs'] = {'norm': {'bound': 0.1, 'order': 2}}
    sc = load_scenario(cfg)
    sol = solve(sc)
    assert sol.ok
    assert np.all(np.linalg.norm(sol.inputs, axis=1) <= 0.1 + 1e-9)
    if cost == 'fuel_l1':
        expected = np.abs(sol.inputs).sum()
    else:
        expected = np.linalg.norm(sol.inputs, axis=1).sum()
    assert sol.cost == pytest.approx(expected)


def test_compiled_problem_solves_like_solve_and_the_cache_is_explicit(gamma):
    cache = ProblemCache(size=1)
    problem = compile_problem(gamma, cache=cache)
    assert len(cache) == 1 and compile_problem(gamma, cache=cache).parts is problem.parts
    x0 = gamma.x0 + np.array([0.2, -0.1, 0.0, 0.0, 0.0, 0.0])
    mine = problem.solve(x0=x0, alpha=0.1)
    theirs = solve(gamma, x0=x0, alpha=0.1)
    assert mine.ok and np.array_equal(mine.inputs, theirs.inputs)
    assert compile_problem(gamma, cache=None).parts is not problem.parts
    compile_problem(gamma.tail(1), cache=cache)          # another structure evicts the first
    assert len(cache) == 1 and compile_problem(gamma, cache=cache).parts is not problem.parts
    cache.clear()
    assert len(cache) == 0


def test_results_are_keyword_only(gamma):
    from ccoc_ros.solvers.result import Method, Solution
    with pytest.raises(TypeError):
        Solution(Status.SOLVED, True, Method.VP, None, 1.0, None, None, 0.0, None, 0, 0.0)


def test_the_bench_port_is_the_paper_allocation_with_the_cvxpy_ustep(gamma):
    """The port the speed figures stand next to: the same plan as the paper allocation."""
    from ccoc_ros.solvers.ustep import CvxpyUStep
    from ccoc_ros.tools.port import compile_port, solve_port
    port = compile_port(gamma)
    assert isinstance(port.ustep, CvxpyUStep)
    sol, ref = solve_port(port), solve(gamma, allocation='paper')
    assert sol.certified and sol.iterations == ref.iterations
    assert sol.cost == pytest.approx(ref.cost, rel=1e-6)
