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

"""The default solve: feasibility phase, honest statuses, KKT points, long horizons."""

from ccoc_ros import load_scenario, monte_carlo, solve, Status
from ccoc_ros.bounds import get_bound
from ccoc_ros.solvers.compiled import compile_problem
from ccoc_ros.solvers.joint.default import reduced_risk
from ccoc_ros.solvers.joint.newton import feasibility, JointProblem, optimality
from ccoc_ros.solvers.result import Allocation
from ccoc_ros.tools.paper import paper_config, paper_scenario
import numpy as np
import pytest
from support.plain_risk import plain_evaluate

MC = 20_000
# Joint local optima of the paper's problems (IPOPT on U and lambda) and the limits.
LIMITS = [('paper_gamma', 'vp', 0.8935e-3), ('paper_gamma', 'cantelli', 1.0060e-3),
          ('paper_beta', 'vp', 0.9915e-3)]


@pytest.mark.parametrize('name,method,limit', LIMITS)
def test_default_reaches_a_kkt_point_of_the_joint_problem(name, method, limit):
    sc = load_scenario(name)
    sol = solve(sc, method=method)
    assert sol.allocation is Allocation.JOINT and sol.status is Status.SOLVED and sol.certified
    assert sol.cost <= limit and sol.risk_bound <= sc.alpha
    assert sol.extra['kkt_residual'] <= 1e-4
    # cheaper than every ACS allocation, from the same problem
    for alloc in ('paper', 'improved', 'refined'):
        assert sol.cost <= solve(sc, method=method, allocation=alloc).cost
    assert monte_carlo(sc, sol.inputs, samples=MC, seed=5).satisfaction >= 0.85


def test_the_reduced_risk_has_exact_derivatives(beta):
    problem = compile_problem(beta)
    risk = reduced_risk(problem)
    vp = get_bound('vp')
    u = solve(beta).inputs.ravel() * 1.01
    ev = risk.evaluate(u, beta.x0, vp, order=2, alpha=beta.alpha)
    rng = np.random.default_rng(3)
    for _ in range(3):
        d = rng.standard_normal(u.size) * 1e-3
        h = 1e-4
        plus = risk.evaluate(u + h * d, beta.x0, vp, order=1, alpha=beta.alpha)
        minus = risk.evaluate(u - h * d, beta.x0, vp, order=1, alpha=beta.alpha)
        assert (plus.phi - minus.phi) / (2 * h) == pytest.approx(ev.grad @ d, rel=1e-6)
        np.testing.assert_allclose((plus.grad - minus.grad) / (2 * h), ev.hess @ d,
                                   rtol=1e-5, atol=1e-8 * np.max(np.abs(ev.hess @ d)))


def test_the_risk_continuation_never_certifies_a_plan_that_misses():
    # Coasting misses the docking box by many standard deviations: the bounds' formulas are
    # even in lambda, the continuation below lam_min is not.
    sc = load_scenario('paper_gamma')
    risk = reduced_risk(compile_problem(sc))
    ev = risk.evaluate(np.full(sc.horizon * sc.m, 1e-6), sc.x0, get_bound('vp'))
    assert ev.phi > 1.0 and np.min(ev.rho) < 0.0


def test_a_state_the_acs_gave_up_on_gets_a_certified_plan(beta):
    x0 = [11.011, -3.977, 6.004, 0.0, 0.0, 0.0]
    for alloc in ('paper', 'improved'):    # the ACS finds none, and says it has no proof
        acs = solve(beta, x0=x0, allocation=alloc)
        assert acs.status is Status.NO_CERTIFIED_PLAN and 'not a proof' in acs.reason
    sol = solve(beta, x0=x0)
    assert sol.status is Status.SOLVED and sol.certified and sol.risk_bound <= beta.alpha
    assert monte_carlo(beta, sol.inputs, samples=MC, x0=np.array(x0),
                       seed=6).satisfaction >= 0.85


def test_infeasible_only_with_the_proof():
    cfg = paper_config('gamma')
    cfg['initial_state'] = [60.0, 0.0, 25.0, 0.0, 0.0, 0.0]   # out of reach of 0.1 m/s impulses
    sc = load_scenario(cfg)
    for alloc in Allocation:
        sol = solve(sc, allocation=alloc)
        assert sol.status is Status.INFEASIBLE and sol.inputs is None
        assert 'lam_min program has no solution' in sol.reason, (alloc, sol.reason)


def test_no_certified_plan_reports_the_least_risk(beta):
    sol = solve(beta, method='cantelli')
    assert sol.status is Status.NO_CERTIFIED_PLAN and not sol.certified
    assert sol.least_risk > beta.alpha
    assert f'least risk bound {sol.least_risk:.3g} > alpha 0.15' in sol.reason


def test_a_least_risk_just_above_alpha_is_shown_above_it(beta):
    # A dispersed beta state of the 10^4-episode campaign (episode 2723): IPOPT's least-risk
    # run reaches 0.1505 as well; with 3 digits the reason read "0.15 > alpha 0.15".
    x0 = np.array([11.3528535, -4.41734415, 6.49851099, 8.11332647e-04, -5.19758707e-04,
                   7.16432820e-04])
    sol = solve(beta, x0=x0)
    assert sol.status is Status.NO_CERTIFIED_PLAN
    assert 0.15 < sol.least_risk < 0.151
    assert f'least risk bound {sol.least_risk:.4g} > alpha 0.15 (' in sol.reason
    assert sol.to_dict()['least_risk'] == pytest.approx(sol.least_risk)


def test_a_time_limit_before_any_certified_plan_is_an_iteration_limit(gamma):
    sol = solve(gamma, time_limit=1e-9)
    assert sol.status is Status.ITERATION_LIMIT and 'time limit' in sol.reason


@pytest.mark.parametrize('horizon', [10, 20, 40])
def test_long_horizons_are_certified_and_cheaper_than_the_acs(horizon):
    sc = paper_scenario('gamma', horizon)
    sol = solve(sc)
    assert sol.status is Status.SOLVED and sol.certified and sol.risk_bound <= sc.alpha
    assert sol.cost < solve(sc, allocation='paper').cost


def test_every_accepted_iterate_is_certified_and_the_cost_never_rises(gamma):
    problem = compile_problem(gamma)
    risk = reduced_risk(problem)
    vp = get_bound('vp')
    low, high = gamma.inputs.box()
    joint = JointProblem(risk, gamma.x0, vp, gamma.alpha, np.tile(low, gamma.horizon),
                         np.tile(high, gamma.horizon))
    start = solve(gamma, allocation='paper').inputs.ravel()
    costs = [float(start @ start)]
    for limit in range(1, 8):        # the phase cut after 1, 2, ... iterations
        out = optimality(joint, start, max_iterations=limit)
        assert out.phi <= gamma.alpha
        costs.append(float(out.u @ out.u))
    assert np.all(np.diff(costs) <= 0.0) and costs[-1] < 0.875 * costs[0]
    feas = feasibility(joint, np.zeros_like(start) + 0.01)
    assert feas.phi <= gamma.alpha       # from a poor start too


@pytest.mark.parametrize('cost', ['fuel_l1', 'fuel_l2'])
def test_other_costs_keep_the_acs_plan_and_fall_back_on_the_feasibility_phase(cost):
    cfg = paper_config('gamma')
    cfg['cost'] = cost
    sc = load_scenario(cfg)
    default, improved = solve(sc), solve(sc, allocation='improved')
    assert default.ok and default.cost == improved.cost      # no quadratic-cost SQP here
    assert default.risk_bound <= sc.alpha


def _dispersed(sc, count):
    from ccoc_ros.closed_loop.dispersion import Dispersion
    disp = Dispersion('uniform', [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])
    return [sc.x0 + disp.sample(0, i) for i in range(count)]


@pytest.mark.parametrize('method', ['vp', 'cantelli', 'gaussian'])
def test_the_fused_risk_evaluation_matches_the_plain_one(beta, method):
    problem = compile_problem(beta)
    risk, bound = reduced_risk(problem), get_bound(method)
    plan = solve(beta).inputs.ravel()
    rng = np.random.default_rng(11)
    for x0 in _dispersed(beta, 4):
        for scale in (0.3, 1.0):      # near the plan and far (some rho below lam_min)
            u = plan * (1.0 + scale * rng.standard_normal(plan.size))
            for order in (0, 1, 2):
                fast = risk.evaluate(u, x0, bound, order=order, alpha=0.1)
                ref = plain_evaluate(risk, u, x0, bound, order=order, alpha=0.1)
                assert fast.phi == pytest.approx(ref.phi, rel=1e-13)
                np.testing.assert_allclose(fast.rho, ref.rho, rtol=1e-13)
                if order:
                    np.testing.assert_allclose(fast.grad, ref.grad, rtol=1e-12,
                                               atol=1e-13 * np.max(np.abs(ref.grad)))
                if order > 1:
                    np.testing.assert_allclose(fast.hess, ref.hess, rtol=1e-12,
                                               atol=1e-13 * np.max(np.abs(ref.hess)))


def test_the_positive_definite_modifications():
    """Kept (less the floor) when positive definite; else the eigenvalue or shift modification."""
    from ccoc_ros.solvers.joint import newton as joint
    rng = np.random.default_rng(4)
    for shift in (1.0, -0.5, 1e-12):     # well posed, indefinite, below the floor
        a = rng.standard_normal((15, 15))
        h = a @ a.T / 15 + shift * np.eye(15)
        vals, vecs = np.linalg.eigh(h)
        floored = np.maximum(np.abs(vals), 1e-10 * np.max(np.abs(vals)))
        floor = 1e-10 * np.abs(h).sum(axis=1).max()
        np.testing.assert_allclose(joint._pd(h, False), (vecs * floored) @ vecs.T, rtol=1e-9,
                                   atol=1e-12 * np.max(floored) + floor)
        shifted = joint._pd(h, True)
        if vals.min() > floor:
            # kept, less the floor the test factorised (the kernels' one factorisation)
            np.testing.assert_array_equal(shifted, h - floor * np.eye(15))
        else:
            tau = shifted[0, 0] - h[0, 0]
            np.testing.assert_allclose(shifted, h + tau * np.eye(15), rtol=0, atol=1e-15)
            assert tau > -vals.min() and np.linalg.eigvalsh(shifted).min() > 0.0
            # the least of the doubling sequence: tau0 2^k, and tau / 2 too little when k > 0
            tau0 = max(-np.diag(h).min(), 0.0) + 1e-3 * np.abs(h).sum(axis=1).max()
            k = round(np.log2(tau / tau0))
            assert tau == pytest.approx(tau0 * 2.0 ** k, rel=1e-12)
            assert k == 0 or vals.min() + 0.5 * tau <= 0.0
    with pytest.raises(np.linalg.LinAlgError):
        joint._pd(np.full((3, 3), np.nan), True)


class _PlainRisk:
    """The reduced risk of a problem with :meth:`evaluate` the plain reference form."""

    def __init__(self, risk):
        self._risk = risk

    def evaluate(self, *args, **kwargs):
        return plain_evaluate(self._risk, *args, **kwargs)

    def start_plan(self, x0):
        return self._risk.start_plan(x0)

    def kernel_args(self, *args):
        return None          # the numpy phases


@pytest.mark.parametrize('name,alpha', [('paper_gamma', None), ('paper_beta', None),
                                        ('paper_beta', 0.05)])
def test_the_fast_path_reaches_the_costs_of_the_plain_path(monkeypatch, name, alpha):
    """Dispersed states: the compiled phases and the numpy ones (plain evaluation), same costs."""
    from ccoc_ros.solvers.joint import newton as joint
    sc = load_scenario(name)
    states = _dispersed(sc, 6)
    fast = compile_problem(sc, cache=None)
    fast_sols = [fast.solve(x0=x, alpha=alpha) for x in states]
    plain = compile_problem(sc, cache=None)
    plain.parts.cache['reduced_risk'] = _PlainRisk(reduced_risk(plain))

    shifted = joint._pd

    def plain_pd(h, shift):
        if shift:
            return shifted(h, True)
        vals, vecs = np.linalg.eigh(h)
        vals = np.maximum(np.abs(vals), max(1e-10 * float(np.max(np.abs(vals))), 1e-300))
        return (vecs * vals) @ vecs.T

    monkeypatch.setattr(joint, '_pd', plain_pd)
    for x, sol in zip(states, fast_sols):
        ref = plain.solve(x0=x, alpha=alpha)
        assert sol.status is ref.status and sol.iterations == ref.iterations
        if ref.ok:
            assert sol.cost == pytest.approx(ref.cost, rel=1e-9)


def test_the_solve_table_comparison_reports_what_moved():
    from support.solve_table import compare
    old = [{'key': 'gamma/None/vp/None/narrow/0', 'status': 'solved', 'cost': 1.0,
            'solve_time_s': 0.004},
           {'key': 'gamma/None/vp/0.05/narrow/0', 'status': 'solved', 'cost': 2.0,
            'solve_time_s': 0.004}]
    new = [dict(old[0], cost=1.0 - 2e-9, solve_time_s=0.001),
           dict(old[1], status='no_certified_plan', cost=None)]
    text = compare(old, new)
    assert 'status gamma/None/vp/0.05/narrow/0: solved -> no_certified_plan' in text
    assert 'min -2e-09' in text and 'over 1e-9: 1' in text


@pytest.fixture(scope='module')
def flown_states():
    """States one dispersed VP episode of each paper case really reached, by step."""
    from ccoc_ros.closed_loop.dispersion import Dispersion
    from ccoc_ros.closed_loop.episode import fly_episode
    from ccoc_ros.closed_loop.planner import RecedingHorizonPlanner
    from ccoc_ros.closed_loop.simulator import Simulator
    disp = Dispersion('uniform', [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])
    out = {}
    for name in ('paper_gamma', 'paper_beta'):
        sc = load_scenario(name)
        rec = fly_episode(RecedingHorizonPlanner(sc, precompile=False), Simulator(sc), seed=0,
                          episode=0, dispersion=disp)
        out[name] = (sc, rec.states)
    return out


@pytest.mark.parametrize('name', ['paper_gamma', 'paper_beta'])
@pytest.mark.parametrize('left', [1, 2, 3, 4, 5])
def test_gaussian_shaped_tails_reach_the_nlp_optimum_on_every_tail_and_budget(
        flown_states, name, left):
    """
    Every re-plan of a receding horizon with a Gaussian-shaped tail, against IPOPT.

    The Gaussian bound and the sampled method's surrogate, on the tail of every length from a
    state a closed loop reached, at budgets down to 0.01: certified (checked by the
    reference's own code) and no costlier than the independent joint NLP. The cold start puts
    the last step's mean where a Gaussian tail underflows to 0: the optimality phase stood
    still there (issue 24: 100 times the cost at one step left).
    """
    from ccoc_ros.bounds.sampled import BOUND as SURROGATE
    from ccoc_ros.solvers.joint.default import solve_allocation
    from ccoc_ros.solvers.paper.acs import acs_settings
    from support.nlp_reference import certify_plan, solve_joint_nlp
    sc, states = flown_states[name]
    k = sc.horizon - left
    tail, x = sc.tail(k), states[k]
    problem = compile_problem(tail)
    for alpha in (0.01, 0.05, 0.15):
        ref = solve_joint_nlp(tail, x, alpha, 'gaussian', starts=('zero', 'uniform', 'relaxed'))
        assert ref.certified
        costs = []
        for bound in (get_bound('gaussian'), SURROGATE):
            sol = solve_allocation(problem, acs_settings(problem, bound, Allocation.JOINT,
                                                         x0=x, alpha=alpha))
            assert sol.ok, (alpha, bound.name, sol.reason)
            assert certify_plan(tail, x, sol.inputs, alpha, 'gaussian').certified
            # the reference tightens h by 1e-8 max(1, |h|), the solve by 1e-7: a few 1e-6
            # of the cost where one step is left and the cost is small
            assert sol.cost <= ref.cost * (1.0 + 1e-5), (alpha, bound.name, sol.cost, ref.cost)
            costs.append(sol.cost)
        assert costs[0] == costs[1]       # the surrogate is the Gaussian tail as a shape


@pytest.mark.parametrize('name', ['paper_gamma', 'paper_beta'])
def test_vp_past_one_sixth_certifies_what_ipopt_certifies(name):
    """
    Issue 25: VP at alpha = 0.30 (and Cantelli at 0.8), lam >= lam_min kept explicit.

    The paper's alpha < 1/6 only made it implied; past it a plan within the budget could
    have a half-space below lam_min, which the phases now refuse. Dispersed states: certified
    (by the reference's own check) wherever IPOPT's joint NLP with lam >= lam_min is, at its
    cost.
    """
    from support.nlp_reference import certify_plan, solve_joint_nlp
    sc = load_scenario(name)
    problem = compile_problem(sc)
    for i, x0 in enumerate(_dispersed(sc, 4)):
        for method, alpha in (('vp', 0.30), ('cantelli', 0.8)):
            if method == 'cantelli' and i > 1:
                continue
            sol = problem.solve(x0=x0, alpha=alpha, method=method)
            ref = solve_joint_nlp(sc, x0, alpha, method, starts=('zero', 'uniform', 'relaxed'))
            assert ref.certified
            assert sol.ok, sol.reason
            cert = certify_plan(sc, x0, sol.inputs, alpha, method)
            assert cert.certified and np.all(cert.lambdas >= get_bound(method).lam_min)
            assert sol.cost <= ref.cost * (1.0 + 5e-6)
