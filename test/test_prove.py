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
The branch-and-bound proofs, checked against independent answers.

The acceptance timings (gamma to 1e-3 in 60 s, beta to 2.5e-3 in 120 s, the wide states in
120 s) are benchmarks (``ccoc bench --only prove``, ``doc/results.md``); the suite proves gamma
to 1e-3 through the command line, short horizons against certified plans of random allocations
and a fine grid, and infeasibility against IPOPT.
"""

import copy
import json
import math

from ccoc_ros import compile_problem, ConfigError, load_scenario
from ccoc_ros.bounds import get_bound
from ccoc_ros.closed_loop.dispersion import Dispersion
from ccoc_ros.solvers.proofs import prove as prove_module
from ccoc_ros.solvers.proofs.prove import ProofStatus, prove
from ccoc_ros.solvers.proofs.relaxation import lower_bound
from ccoc_ros.tools.paper import paper_config, paper_scenario
import numpy as np
import pytest
from support.allocations import allocation_plans, grid_optimum
from support.campaigns import cli
from support.nlp_reference import least_risk_nlp, solve_joint_nlp

WIDE = Dispersion('uniform', [2, 2, 2, 5e-3, 5e-3, 5e-3])


def test_gamma_is_proven_to_the_issue_gap_below_ipopts_plan():
    """``ccoc prove paper_gamma --gap 1e-3`` as a user runs it: optimal, below IPOPT's plan."""
    sc = load_scenario('paper_gamma')
    out = cli('prove', 'paper_gamma', '--gap', '1e-3', '--time-limit', '60', '--json')
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc['status'] == 'optimal' and doc['gap'] <= 1e-3 and doc['nodes'] >= 1
    assert doc['cost'] == pytest.approx(0.8929651e-3, rel=1e-6)
    assert np.asarray(doc['inputs']).shape == (sc.horizon, 3)
    ref = solve_joint_nlp(sc, sc.x0, sc.alpha, 'vp')
    assert ref.certified and doc['lower_bound'] <= min(ref.cost, doc['cost'])
    assert doc['gap'] == pytest.approx(1.0 - doc['lower_bound'] / doc['cost'], rel=1e-9)


def test_gamma_at_twenty_steps_is_proven_at_its_root_below_ipopts_plan():
    """Issue 28: ``prove`` at N = 20 (130 s, then 18.5 s) now closes at the root's balls."""
    sc = paper_scenario('gamma', 20)
    proof = prove(compile_problem(sc), gap=1e-3, time_limit=60.0)
    assert proof.status is ProofStatus.OPTIMAL and proof.nodes == 1 and proof.gap <= 1e-3
    ref = solve_joint_nlp(sc, sc.x0, sc.alpha, 'vp')
    assert ref.certified and proof.lower_bound <= min(ref.cost, proof.solution.cost)


def test_a_wide_state_with_a_plan_is_proven_at_its_root_below_ipopts_plan():
    """
    ``beta_wide_9`` (the bench's wide state 9): optimal to 1e-3 at its root.

    With the root's tangent planes kept in the nodes it ran out of its 120 s after 4063
    nodes (the nodes' points lie far from the root's tangent point): the nodes solve the
    cones. The proven bound is below IPOPT's certified plan.
    """
    sc = load_scenario('paper_beta')
    problem = compile_problem(sc)
    x0 = sc.x0 + WIDE.sample(0, 9)
    proof = prove(problem, x0=x0, gap=1e-3, time_limit=60.0)
    assert proof.status is ProofStatus.OPTIMAL and proof.gap <= 1e-3 and proof.nodes <= 25
    ref = solve_joint_nlp(sc, x0, sc.alpha, 'vp')
    if ref.certified:
        assert proof.lower_bound <= ref.cost


def test_the_search_closes_what_the_root_leaves():
    """One round without balls at the root leaves gamma above 1e-3: the search takes it there."""
    sc = load_scenario('paper_gamma')
    problem = compile_problem(sc)
    proof = prove(problem, gap=1e-3, rounds=1, steps=0, time_limit=60.0)
    root = lower_bound(problem, sc.x0, get_bound('vp'), sc.alpha, proof.solution.cost,
                       rounds=1, steps=0, gap=0.0)
    assert root.gap > 1e-3
    assert proof.status is ProofStatus.OPTIMAL and proof.nodes > 1 and proof.gap <= 1e-3
    assert root.value <= proof.lower_bound <= proof.solution.cost


def test_a_short_horizon_is_proven_below_every_random_allocation():
    """Beta, N = 3, to 5e-3: the bound below 30 certified allocations, the plan within 5e-3."""
    sc = paper_scenario('beta', 3)
    problem = compile_problem(sc)
    proof = prove(problem, gap=5e-3, time_limit=60.0)
    assert proof.status is ProofStatus.OPTIMAL
    costs = allocation_plans(problem, sc.x0, get_bound('vp'), sc.alpha, proof.solution.risk,
                             30)
    assert len(costs) >= 5
    assert proof.lower_bound <= min(costs)
    assert proof.solution.cost <= min(costs) * (1.0 + 1e-6) / (1.0 - 5e-3)


def three_row_scenario(case, horizon):
    """
    Build a short manoeuvre of the paper's dynamics, random model and inputs, three random rows.

    From ``(11, 4, 0)`` m at rest: ``x <= 10`` m at step 1, ``x <= 2`` and ``y <= 0.5`` m at
    the last step; every row random, so the allocation is a point of a triangle.
    """
    cfg = copy.deepcopy(paper_config(case))
    cfg.update(name=f'three_rows_{case}_N{horizon}', horizon=horizon,
               initial_state=[11.0, 4.0, 0.0, 0.0, 0.0, 0.0])
    cfg['targets'] = [{'steps': [1], 'G': [[1, 0, 0, 0, 0, 0]], 'h': [10]},
                      {'steps': [horizon], 'G': [[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0]],
                       'h': [2, 0.5]}]
    return load_scenario(cfg)


@pytest.mark.parametrize('case, horizon, method',
                         [('gamma', 2, 'vp'), ('beta', 3, 'vp'), ('gamma', 3, 'cantelli')])
def test_a_fine_grid_over_the_allocation_finds_the_proven_optimum(case, horizon, method):
    """
    Three random rows: a grid over the whole triangle of allocations, refined twice.

    Each grid cost is a plan certified by its own multipliers, solved by cvxpy: the proven
    bound is below the grid's least cost, and the proven plan is within 1e-4 of it.
    """
    sc = three_row_scenario(case, horizon)
    problem = compile_problem(sc)
    proof = prove(problem, method=method, gap=1e-4, time_limit=60.0)
    assert proof.status is ProofStatus.OPTIMAL and proof.gap <= 1e-4
    grid, solves = grid_optimum(problem, sc.x0, get_bound(method), sc.alpha)
    assert solves > 1000 and math.isfinite(grid)
    assert proof.lower_bound <= grid
    assert grid * (1.0 - 1e-4) <= proof.solution.cost <= grid * (1.0 + 1e-9)


def test_cantelli_beta_is_proven_infeasible_below_ipopts_least_risk():
    """No plan certifies nominal beta under Cantelli: proven, and IPOPT's least risk is 0.185."""
    sc = load_scenario('paper_beta')
    proof = prove(compile_problem(sc), method='cantelli', time_limit=120.0)
    assert proof.status is ProofStatus.INFEASIBLE
    assert not proof.solution.ok and math.isinf(proof.lower_bound)
    assert proof.least_risk > sc.alpha and 'no plan has a total risk bound' in proof.reason
    assert least_risk_nlp(sc, sc.x0, 'cantelli').least_risk > sc.alpha
    assert proof.to_dict()['least_risk'] == (proof.least_risk
                                             if math.isfinite(proof.least_risk) else None)


@pytest.mark.parametrize('index', [5, 10])
def test_a_wide_state_without_a_plan_is_proven_infeasible_and_ipopt_finds_none(index):
    # 10: infeasible by 1.3% (IPOPT's least risk 0.152), open after 300 s before the
    # fraction's envelope
    sc = load_scenario('paper_beta')
    x0 = sc.x0 + WIDE.sample(0, index)
    proof = prove(compile_problem(sc), x0=x0, time_limit=60.0)
    assert proof.status is ProofStatus.INFEASIBLE
    # IPOPT: no plan within the budget either (its least risk, from 6 starts, is above alpha)
    assert least_risk_nlp(sc, x0, 'vp', random_starts=4).least_risk > sc.alpha
    # the bench table of proofs (ccoc bench --only prove) shows it as it is
    from ccoc_ros.tools.bench import format_proofs
    row = {'scenario': 'paper_beta', 'method': 'vp', 'gap_asked': 1e-3, 'target_s': None,
           **proof.to_dict()}
    line = format_proofs([row]).splitlines()[-1].split()
    risk = '-' if math.isinf(proof.least_risk) else f'{proof.least_risk:.5f}'
    assert line[:4] == ['paper_beta', 'vp', '1.0e-03', 'infeasible']
    assert line[4:8] == ['-'] * 3 + [risk]
    assert int(line[8]) == proof.nodes


@pytest.mark.parametrize('index', [None, 2])
def test_the_search_for_a_plan_never_calls_a_feasible_state_infeasible(index):
    """States the package certifies, searched as if it had not: a plan, never a proof."""
    sc = load_scenario('paper_beta')
    problem = compile_problem(sc)
    x0 = sc.x0 if index is None else sc.x0 + WIDE.sample(0, index)
    known = problem.solve(x0=x0)
    assert known.ok
    found = prove_module._no_plan(problem, 'vp', get_bound('vp'), x0, sc.alpha, known,
                                  deadline=math.inf, rounds=2, rows=16)
    assert not isinstance(found, prove_module.Proof) and found.ok


def test_bad_arguments_name_the_field():
    problem = compile_problem(load_scenario('paper_gamma'))
    for kwargs, field in (({'gap': 0.0}, 'gap'), ({'gap': 1.5}, 'gap'),
                          ({'time_limit': -1.0}, 'time_limit'),
                          ({'method': 'gaussian'}, 'method'), ({'method': 'scenario'}, 'method')):
        with pytest.raises(ConfigError) as info:
            prove(problem, **kwargs)
        assert info.value.field == field


def test_the_command_line_refuses_a_bad_gap_at_once():
    bad = cli('prove', 'paper_gamma', '--gap', '2')
    assert bad.returncode == 2 and '--gap' in bad.stderr and 'in (0, 1)' in bad.stderr


def _faulty(monkeypatch, fault, every=1):
    """
    Break the relaxation's solves for real: every ``every``-th program's answer replaced.

    ``failed``: no bound and no point (a solver error); ``unverified``: a primal-infeasible
    answer whose Farkas ray does not verify (no bound instead of ``inf``); ``nan``: NaN data
    back (bound and point).
    """
    from ccoc_ros.solvers.proofs import relaxation
    real, real_ball = relaxation.bound_of, relaxation.ball_of
    calls = iter(range(10**9))

    def broken(*args):
        value, x = real(*args)
        if next(calls) % every:
            return value, x
        if fault == 'failed':
            return -math.inf, None
        if fault == 'unverified':
            return (-math.inf, None) if value == math.inf else (value, x)
        return math.nan, None if x is None else np.full_like(x, math.nan)

    def broken_ball(*args):          # the cost's programs (a bound and a ball of plans)
        value, centre, radius = real_ball(*args)
        if next(calls) % every:
            return value, centre, radius
        if fault == 'failed':
            return -math.inf, None, math.inf
        if fault == 'unverified':
            return (-math.inf, None, math.inf) if value == math.inf else (value, centre, radius)
        return (math.nan, None if centre is None else np.full_like(centre, math.nan),
                math.nan)

    monkeypatch.setattr(relaxation, 'bound_of', broken)
    monkeypatch.setattr(relaxation, 'ball_of', broken_ball)


@pytest.mark.parametrize('fault', ['failed', 'unverified', 'nan'])
def test_a_search_whose_programs_fail_never_proves_infeasible(monkeypatch, fault):
    """
    Issue 25: a failed or unverified node was dropped as empty, and an empty heap was a proof.

    Nominal beta under Cantelli has no plan (proven in a few seconds with sound programs).
    With every program failing the search can prove nothing: it runs out of time and says
    so. With every ray unverified, what is left is a proof by bounds only: every box's sound
    bound above alpha (finite), never a box dropped for a ray.
    """
    problem = compile_problem(load_scenario('paper_beta'))
    _faulty(monkeypatch, fault)
    proof = prove(problem, method='cantelli', time_limit=3.0)
    assert not proof.solution.ok
    if fault == 'unverified' and proof.status is ProofStatus.INFEASIBLE:
        assert 0.15 < proof.least_risk < math.inf
        assert 'every box that could hold one bounds its risk above alpha' in proof.reason
    else:
        assert proof.status is ProofStatus.TIME_LIMIT and proof.least_risk <= 0.15


@pytest.mark.parametrize('fault', ['failed', 'unverified', 'nan'])
def test_a_feasible_state_searched_with_failing_programs_is_never_infeasible(monkeypatch, fault):
    sc = load_scenario('paper_beta')
    problem = compile_problem(sc)
    known = problem.solve()
    _faulty(monkeypatch, fault, every=2)
    found = prove_module._no_plan(problem, 'vp', get_bound('vp'), sc.x0, sc.alpha, known,
                                  deadline=time_after(4.0), rounds=1, rows=8)
    assert isinstance(found, prove_module.Solution) and found.ok or (
        found.status is ProofStatus.TIME_LIMIT)


@pytest.mark.parametrize('fault', ['failed', 'nan'])
def test_failing_programs_never_bound_above_a_known_plan(monkeypatch, fault):
    """Faults in every third program: the bound stays below IPOPT's certified plan."""
    sc = load_scenario('paper_gamma')
    problem = compile_problem(sc)
    ipopt = solve_joint_nlp(sc, sc.x0, sc.alpha, 'vp')
    assert ipopt.certified
    _faulty(monkeypatch, fault, every=3)
    proof = prove(problem, gap=1e-3, time_limit=4.0)
    assert proof.solution.ok
    assert proof.lower_bound <= min(ipopt.cost, proof.solution.cost)
    assert proof.status is ProofStatus.TIME_LIMIT or proof.gap <= 1e-3


def time_after(seconds):
    import time
    return time.perf_counter() + seconds


def test_an_infeasibility_the_solver_claims_is_checked_on_the_true_program(monkeypatch):
    """
    Take no proof from the lam_min program's status alone (issue 25).

    A U-step that says infeasible where a plan exists gets no proof; a state out of reach
    gets a verified one.
    """
    from ccoc_ros.solvers.joint import default
    from ccoc_ros.solvers.ustep import StepResult, StepStatus
    sc = load_scenario('paper_gamma')
    problem = compile_problem(sc)
    lam = get_bound('vp').least_lam(sc.alpha)
    real = type(problem.ustep).solve

    def lying(self, *args, **kwargs):
        return StepResult(StepStatus.INFEASIBLE, None, None, math.inf, 0.0, 'PrimalInfeasible')

    monkeypatch.setattr(type(problem.ustep), 'solve', lying)
    u, status, detail = default.lam_min_program(problem, sc.x0, lam)
    assert u is None and status is StepStatus.ERROR and 'not verified' in detail
    cfg = paper_config('gamma')
    cfg['initial_state'] = [60.0, 0.0, 25.0, 0.0, 0.0, 0.0]   # out of reach of 0.1 m/s impulses
    far = compile_problem(load_scenario(cfg))
    assert default.lam_min_program(far, far.scenario.x0, lam)[1] is StepStatus.INFEASIBLE
    monkeypatch.setattr(type(problem.ustep), 'solve', real)
    assert default.lam_min_program(far, far.scenario.x0, lam)[1] is StepStatus.INFEASIBLE
