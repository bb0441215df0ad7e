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
Issue 8's acceptance against an independent joint NLP (IPOPT on U and lambda together).

The reference (``nlp_reference``) and the dispersion sets (``envelope_sets``) are test
helpers in ``support/``; ``support/envelope_report.py`` prints the full comparison.
"""

import casadi
from ccoc_ros import load_scenario, solve, Status
from ccoc_ros.bounds import get_bound
from ccoc_ros.solvers.certificate import certify
from ccoc_ros.solvers.compiled import compile_problem
import numpy as np
import pytest
from support.envelope_sets import build, moved_box_config, spec
from support.nlp_reference import (
    certify_plan, lam_min_socp_status, least_risk_nlp, mean_lp_feasible, RISKS,
    solve_joint_nlp)

#: The issue's tolerance: the package's cost at most 0.5% above the NLP's.
COST_RTOL = 0.005
#: ``paper_beta`` with the initial position moved by a few centimetres (the issue's example).
BETA_SHIFTED = (11.011, -3.977, 6.004, 0.0, 0.0, 0.0)


@pytest.mark.parametrize('name', sorted(RISKS))
def test_reference_risk_functions_are_the_package_bounds(name):
    ours, theirs = RISKS[name], get_bound(name)
    assert ours.lam_min == pytest.approx(theirs.lam_min, rel=1e-15, abs=1e-15)
    lam = np.linspace(theirs.lam_min, 12.0, 101)
    np.testing.assert_allclose(ours.numpy(lam), theirs.risk(lam), rtol=1e-12)
    x = casadi.SX.sym('x')
    f = casadi.Function('r', [x], [ours.casadi(x)])
    np.testing.assert_allclose([float(f(v)) for v in lam[::10]], theirs.risk(lam[::10]),
                               rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(ours.inverse(ours.numpy(lam[1:])), lam[1:], rtol=1e-9)


@pytest.mark.parametrize('case,bound,cost', [
    ('paper_gamma', 'vp', 0.89296e-3),
    ('paper_gamma', 'cantelli', 1.00542e-3),
    ('paper_beta', 'vp', 0.99092e-3),
])
def test_nlp_reproduces_the_joint_local_optima(case, bound, cost):
    sc = load_scenario(case)
    res = solve_joint_nlp(sc, sc.x0, sc.alpha, bound)
    assert res.certified
    assert res.cost == pytest.approx(cost, rel=1e-3)
    assert res.risk_bound <= sc.alpha
    assert res.kkt_residual < 1e-6
    # The package's own certificate accepts the plan too (lambda a hair below rho).
    lam = res.lambdas - 1e-9 * np.maximum(1.0, np.abs(res.lambdas))
    cert = certify(compile_problem(sc).moments, sc.x0, res.inputs, lam, get_bound(bound),
                   sc.alpha)
    assert cert.certified, cert.reason


def test_certificate_rejects_what_it_should(gamma):
    res = solve_joint_nlp(gamma, gamma.x0, gamma.alpha, 'vp', starts=('zero',))
    assert res.certified
    u = res.inputs
    assert not certify_plan(gamma, gamma.x0, u, 0.9 * res.risk_bound, 'vp').certified
    outside = u.copy()
    outside[0, 0] = 0.1 + 1e-9
    assert 'input set' in certify_plan(gamma, gamma.x0, outside, gamma.alpha, 'vp').reason
    assert not certify_plan(gamma, gamma.x0, 0.5 * u, gamma.alpha, 'vp').certified
    zero = certify_plan(gamma, gamma.x0, np.zeros_like(u), gamma.alpha, 'vp')
    assert not zero.certified and not zero.feasible


def test_shifted_beta_state_has_a_plan_within_the_budget(beta):
    lr = least_risk_nlp(beta, BETA_SHIFTED, 'vp')
    assert lr.least_risk == pytest.approx(0.083, abs=1.5e-3)
    assert lr.least_risk < beta.alpha
    res = solve_joint_nlp(beta, BETA_SHIFTED, beta.alpha, 'vp')
    assert res.certified and res.risk_bound <= beta.alpha


def test_package_certifies_the_shifted_beta_state(beta):
    res = solve_joint_nlp(beta, BETA_SHIFTED, beta.alpha, 'vp')
    sol = solve(beta, x0=BETA_SHIFTED, method='vp')
    assert sol.certified, f'{sol.status.value}: {sol.reason}'
    assert sol.cost <= (1.0 + COST_RTOL) * res.cost


def test_dispersion_sets_are_seeded_prefixes():
    s = spec('beta/vp/a0.15')
    small, full = build(s, 3), build(s)
    np.testing.assert_array_equal(small.states, full.states[:3])
    np.testing.assert_array_equal(build(s, 3).states, small.states)
    dev = full.states - full.scenario.x0
    assert np.all(np.abs(dev[:, :3]) <= 0.5) and np.all(np.abs(dev[:, 3:]) <= 1e-3)
    other = build(spec('gamma/vp/a0.05'), 3)
    assert not np.allclose(other.states - other.scenario.x0, small.states - beta_x0(small))


def beta_x0(es):
    return es.scenario.x0


# Small seeded sets (prefixes of the report's): every NLP-certified state must be certified by
# the package, at a cost within 0.5% of the NLP's.
ENVELOPE = [
    ('beta/vp/a0.15', 4),
    ('beta/vp/a0.05', 4),
    ('beta/vp/a0.15/normal', 3),
    ('gamma/vp/a0.05', 4),
    ('gamma/cantelli/a0.10', 3),
    ('normal-gamma/gaussian/a0.15', 4),
    ('gamma-N10/vp/a0.15', 2),
    ('gamma-N20/vp/a0.15', 1),
    ('beta-N20/vp/a0.15', 1),
    ('gamma-box-y8/vp/a0.15', 2),
]


@pytest.mark.parametrize('name,count', ENVELOPE, ids=[n for n, _ in ENVELOPE])
def test_package_certifies_every_state_the_nlp_certifies(name, count):
    es = build(spec(name), count)
    failures = []
    certified = 0
    for k, x0 in enumerate(es.states):
        ref = solve_joint_nlp(es.scenario, x0, es.alpha, es.bound)
        if not ref.certified:
            continue
        certified += 1
        sol = solve(es.scenario, x0=x0, alpha=es.alpha, method=es.bound)
        if not sol.certified:
            failures.append(f'state {k}: NLP cost {ref.cost:.6g}, package {sol.status.value}: '
                            f'{sol.reason}')
        elif not certify_plan(es.scenario, x0, sol.inputs, es.alpha, es.bound).certified:
            failures.append(f'state {k}: package plan fails the reference certificate')
        elif sol.cost > (1.0 + COST_RTOL) * ref.cost:
            failures.append(f'state {k}: package cost {sol.cost:.6g} is '
                            f"{sol.cost / ref.cost - 1:+.2%} above the NLP's {ref.cost:.6g}")
    assert certified, 'the NLP certified none of these states; the set proves nothing'
    assert not failures, '\n'.join(failures)


@pytest.mark.parametrize('y_lower,mean_reachable', [(20.0, False), (9.8, True)])
def test_unreachable_docking_box_has_no_plan(y_lower, mean_reachable):
    # The docking box moved along-track, out of reach of the 0.1 m/s inputs: at y = 20 even
    # the mean cannot get there; at y = 9.8 it can, but never with rho >= sqrt(5/3).
    sc = load_scenario(moved_box_config('gamma', y_lower))
    assert mean_lp_feasible(sc) is mean_reachable
    if mean_reachable:
        assert lam_min_socp_status(sc, sc.x0, 'vp') == 'infeasible'
    lr = least_risk_nlp(sc, sc.x0, 'vp')
    assert lr.least_risk == np.inf and lr.inputs is None
    assert lr.max_min_lambda < RISKS['vp'].lam_min
    res = solve_joint_nlp(sc, sc.x0, sc.alpha, 'vp')
    assert not res.certified and res.least_risk == np.inf
    sol = solve(sc, method='vp')
    assert not sol.certified
    assert sol.status is Status.INFEASIBLE


def test_user_start_polishes_the_package_plan(gamma):
    sol = solve(gamma, method='vp')
    res = solve_joint_nlp(gamma, gamma.x0, gamma.alpha, 'vp', starts=(), u0=sol.inputs)
    assert [s.name for s in res.starts] == ['user']
    assert res.certified and res.cost <= sol.cost
    assert res.cost == pytest.approx(0.89296e-3, rel=1e-3)
