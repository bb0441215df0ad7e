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
The lower bound on the joint problem's global optimum, checked against independent answers.

Independent of the relaxation's code: IPOPT's certified plans (``support.nlp_reference``),
certified plans of random risk allocations (each a convex program written here in cvxpy and
checked by recomputing its risk), the global lower bounds SCIP proved for the issue, and a
conic program whose optimum is known in closed form for the dual bound itself.
"""

import math

from ccoc_ros import compile_problem, load_scenario, solve
from ccoc_ros.bounds import get_bound
from ccoc_ros.solvers import relaxation
from ccoc_ros.tools.paper import paper_scenario
import numpy as np
import pytest
import scipy.sparse as sp
from support.allocations import allocation_plans
from support.envelope_sets import build, spec
from support.nlp_reference import solve_joint_nlp

# The package's plans and the global lower bounds a spatial branch-and-bound (SCIP, 300 s)
# proved for them (issue 15): no sound bound may exceed the global optimum, which lies between.
SCIP = {('paper_gamma', 'vp'): (0.892965e-3, 0.891964e-3),
        ('paper_beta', 'vp'): (0.990923e-3, 0.988617e-3),
        ('paper_gamma', 'cantelli'): (1.005419e-3, 0.998278e-3)}


@pytest.mark.parametrize('name,method,gap', [('paper_gamma', 'vp', 0.04),
                                             ('paper_beta', 'vp', 0.07),
                                             ('paper_gamma', 'cantelli', 0.08)])
def test_the_paper_plans_come_with_a_bound_within_the_issue_gap(name, method, gap):
    sol = solve(name, method=method, lower_bound=True)
    cost, proven = SCIP[(name, method)]
    assert sol.cost == pytest.approx(cost, rel=2e-6)
    assert sol.lower_bound <= proven * (1.0 + 1e-6)      # below what SCIP proved the optimum is
    assert sol.gap == pytest.approx((sol.cost - sol.lower_bound) / sol.cost, rel=1e-12)
    assert sol.gap <= gap
    assert sol.extra['lower_bound_solves'] > 1
    doc = sol.to_dict()
    assert doc['lower_bound'] == sol.lower_bound and doc['gap'] == sol.gap


def test_tightening_only_raises_the_bound():
    sc = load_scenario('paper_beta')
    problem = compile_problem(sc)
    sol = problem.solve()
    values = [relaxation.lower_bound(problem, sc.x0, get_bound('vp'), sc.alpha, sol.cost,
                                     rounds=r).value for r in (0, 1, 3)]
    assert values[0] <= values[1] <= values[2] <= sol.cost
    # rounds 0 is every lam_i at its least value: the lam_min program's cost, from below
    assert (sol.cost - values[0]) / sol.cost == pytest.approx(0.096, abs=0.003)


@pytest.mark.parametrize('name,count', [('gamma/vp/a0.15', 2), ('beta/vp/a0.15', 2),
                                        ('gamma/cantelli/a0.10', 1), ('gamma/vp/a0.05', 1)])
def test_the_bound_is_below_every_certified_plan_of_ipopt_and_the_package(name, count):
    """Seeded dispersed states, other alpha and bounds: never above a certified cost."""
    es = build(spec(name), count)
    bounded = 0
    for x0 in es.states:
        sol = solve(es.scenario, x0=x0, alpha=es.alpha, method=es.bound, lower_bound=True)
        ref = solve_joint_nlp(es.scenario, x0, es.alpha, es.bound)
        if not sol.ok:
            assert math.isnan(sol.lower_bound)
            continue
        bounded += 1
        assert sol.lower_bound <= sol.cost
        if ref.certified:
            assert sol.lower_bound <= ref.cost
        assert 0.0 <= sol.gap < 0.2
    assert bounded


def test_no_random_allocation_beats_the_bound_at_a_short_horizon():
    """
    Beta, N = 3: 60 seeded allocations near the package's, each plan certified on its own.

    (Feasible allocations are a thin set here: shares moved by more than ~15% rarely have a
    plan, so the draws stay near the package's.)
    """
    sc = paper_scenario('beta', 3)
    problem = compile_problem(sc)
    sol = problem.solve(lower_bound=True)
    assert sol.ok and sol.lower_bound <= sol.cost
    costs = allocation_plans(problem, sc.x0, get_bound('vp'), sc.alpha, sol.risk, 60)
    assert len(costs) >= 10
    assert sol.lower_bound <= min(costs)


def _small_program():
    """``min x1^2 + x2^2  s.t.  x1 + x2 >= 1, ||x|| <= 2``: optimum 1/2 at (1/2, 1/2)."""
    a = sp.csc_matrix(np.array([[-1.0, -1.0], [0.0, 0.0], [-1.0, 0.0], [0.0, -1.0]]))
    b = np.array([-1.0, 2.0, 0.0, 0.0])
    return np.array([2.0, 2.0]), np.zeros(2), a, b


def test_the_dual_bound_is_sound_for_any_dual_point():
    """Exact dual point: the optimum; any other, even outside the cone: never above it."""
    p, q, a, b = _small_program()
    low, high = np.full(2, -2.0), np.full(2, 2.0)
    exact = np.array([1.0, 0.0, 0.0, 0.0])      # the multiplier of x1 + x2 >= 1
    value = relaxation.dual_bound(p, q, a, b, exact, 1, [3], low, high)
    assert value == pytest.approx(0.5, rel=1e-14) and value <= 0.5
    rng = np.random.default_rng(3)
    for _ in range(2000):
        z = exact + rng.normal(0.0, rng.choice([1e-12, 1e-6, 1e-2, 1.0]), 4)
        assert relaxation.dual_bound(p, q, a, b, z, 1, [3], low, high) <= 0.5


def test_the_risk_cuts_are_below_the_risk_on_their_interval():
    relax = relaxation.Relaxation(*_gamma_problem())
    t = np.linspace(0.0, relax.t_max, 20001)
    risk = relax.scale * t * t / (1.0 + t * t)
    for t_high in (0.3, 1.0 / math.sqrt(3.0), 0.65, relax.t_max):
        for slope, intercept in relax.cuts(0.0, t_high):
            inside = t <= t_high
            assert np.all(slope * t[inside] + intercept <= risk[inside])


def _gamma_problem():
    sc = load_scenario('paper_gamma')
    problem = compile_problem(sc)
    return problem, sc.x0, get_bound('vp'), sc.alpha, problem.solve().cost


def test_a_failed_solve_and_other_methods_carry_no_bound():
    beta_cantelli = solve('paper_beta', method='cantelli', lower_bound=True)
    assert not beta_cantelli.ok and math.isnan(beta_cantelli.lower_bound)
    paper = solve('paper_gamma', allocation='paper', lower_bound=True)
    assert paper.ok and math.isnan(paper.lower_bound) and paper.to_dict()['gap'] is None
    assert math.isnan(solve('paper_gamma').lower_bound)          # off unless asked


@pytest.mark.parametrize('name', ['gamma/vp/a0.15', 'beta/vp/a0.15', 'gamma/cantelli/a0.10'])
def test_the_chord_cones_keep_every_certified_plan(name):
    """
    The chord cones (risk against s and w) hold at each certified plan's own point.

    Checked twice: at the plan's ``(U, t = sigma / w, s = sigma, r = f(t))`` directly (each
    cone ``(r - d) (w wU / m) >= s^2``), and through the solver: the least-risk relaxation
    with them, its bounds tightened within the budget, bounds the plan's own risk from below.
    """
    es = build(spec(name), 2)
    bound = get_bound(es.bound)
    problem = compile_problem(es.scenario)
    for x0 in es.states:
        sol = problem.solve(x0=x0, alpha=es.alpha, method=es.bound)
        assert sol.ok
        tight = relaxation.Relaxation(problem, x0, bound, es.alpha, math.inf, chord=True)
        tight.tighten(1, 16)
        u = sol.inputs.ravel()
        w = tight.base[tight.random] - tight.e_u[tight.random] @ u
        sigma = np.array([math.hypot(np.linalg.norm(f @ u), tight.c[i])
                          for f, i in zip(tight.factors, tight.random)])
        t = sigma / w
        assert np.all(t <= tight.t_high) and np.all(tight.w_low <= w) and np.all(w <= tight.w_high)
        m, d = tight._chords(tight.t_low, tight.t_high)
        r = tight.scale * t * t / (1.0 + t * t)
        assert np.all((r - d) * w * tight.w_high / m >= sigma * sigma * (1.0 - 1e-12))
        least = relaxation.Relaxation(problem, x0, bound, es.alpha, math.inf, budget=False,
                                      chord=True)
        least.t_low, least.t_high = tight.t_low, tight.t_high
        least.w_low, least.w_high = tight.w_low, tight.w_high
        objective = np.zeros(least.n + 3 * least.random.size)
        objective[least.n + 2 * least.random.size:] = 1.0
        value, _ = least.solve_point(objective)
        assert 0.0 < value <= float(np.sum(bound.risk(1.0 / t))) <= es.alpha * (1.0 + 1e-9)


def test_the_budget_cap_on_t_keeps_every_plan_in_its_box():
    """Boxes around certified plans: the capped ``t`` ranges still hold the plan's own ``t``."""
    es = build(spec('beta/vp/a0.15'), 4)
    bound = get_bound('vp')
    problem = compile_problem(es.scenario)
    rng = np.random.default_rng(7)
    for x0 in es.states:
        sol = problem.solve(x0=x0, alpha=es.alpha)
        relax = relaxation.Relaxation(problem, x0, bound, es.alpha, sol.cost)
        t = 1.0 / sol.lambdas[relax.random]
        for share in (0.0, 0.5, 0.99, 1.0):
            relax.t_low = t * share * rng.uniform(0.9, 1.0, t.size)
            relax.t_high = np.full(t.size, relax.t_max)
            assert relax.cap_t() and np.all(t <= relax.t_high)
        relax.t_low = t * 1.01                    # beyond the plan: more risk than alpha
        assert not relax.cap_t() or np.any(relax.t_high < relax.t_low)
