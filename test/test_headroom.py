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

"""The sample-average optimum: the yardstick of the sampled plans' cost (README figures)."""

from ccoc_ros import ConfigError, load_scenario, monte_carlo, solve
from ccoc_ros.analysis.headroom import EmpiricalViolation, sample_optimum
from ccoc_ros.tools.bench_headroom import format_headroom, headroom_figures
from ccoc_ros.tools.paper import paper_config
import numpy as np
import pytest

DRAWS = 4000


@pytest.fixture(scope='module')
def gamma_plans(gamma):
    sam = solve(gamma, method='sampled')
    vp = solve(gamma)
    emp = EmpiricalViolation(gamma, sam.inputs, samples=DRAWS, seed=5)
    return sam, vp, emp


def test_the_exact_share_is_the_monte_carlo_count_of_the_same_draws(gamma, gamma_plans):
    # the linear maps laid out per input coordinate give the violations monte_carlo counts
    # by propagating the plan itself, on the same draws (same seed, one batch)
    sam, vp, emp = gamma_plans
    for plan in (sam.inputs, vp.inputs, 1.05 * sam.inputs):
        mc = monte_carlo(gamma, plan, samples=DRAWS, seed=5)
        assert emp.exact(plan) == pytest.approx(1.0 - mc.satisfaction, abs=0.5 / DRAWS)


def test_the_smoothed_share_has_its_gradient(gamma_plans):
    sam, _, emp = gamma_plans
    rng = np.random.default_rng(0)
    u = sam.inputs.ravel()
    share, grad = emp.smoothed(u)
    assert 0.0 < share < 1.0
    for _ in range(4):
        d = rng.normal(size=u.size) * 1e-3 * np.abs(u).max()
        h = 1e-4
        numeric = (emp.smoothed(u + h * d)[0] - emp.smoothed(u - h * d)[0]) / (2 * h)
        # the worst half-space of a draw may switch inside the step: a loose match
        assert grad @ d == pytest.approx(numeric, rel=2e-2, abs=1e-9)


@pytest.fixture(scope='module')
def paper_rows():
    return headroom_figures(dispersed=0, samples=4000, fresh=20_000)


def test_the_sampled_plans_are_near_the_best_at_what_they_spend_and_alpha_is_out_of_reach(
        paper_rows):
    # README and doc/results.md: within 0.1-0.3% of the sample-average optimum at their own
    # violation; spending exactly alpha (which no finite sample certifies) saves under 1%, and
    # issue 28's 0.822e-3 / 0.900e-3 lie below even that
    assert [(r['case'], r['state']) for r in paper_rows] == [('gamma', 'paper'),
                                                             ('beta', 'paper')]
    for r, target in zip(paper_rows, (0.822e-3, 0.900e-3)):
        assert r['certificate'] == 'sampled'
        assert r['same_converged'] and r['full_converged'] and r['vp_start_converged'], r
        assert 0.997 * r['sampled_cost'] <= r['same_cost'] <= r['sampled_cost'] * (1 + 5e-4)
        assert 0.99 * r['sampled_cost'] < r['full_cost'] < r['same_cost']
        assert r['full_cost'] > target
        # the same optimum from the VP plan, level by level: not an artefact of the start
        assert r['vp_start_cost'] == pytest.approx(r['full_cost'], rel=5e-4)
        # a fresh Monte Carlo: the optimum of a sample average is optimistic, not far off
        assert r['full_violation'] <= r['alpha'] + 2.0 / r['samples']
        assert abs(r['full_fresh'] - r['full_violation']) < 0.02
    text = format_headroom(paper_rows)
    lines = text.splitlines()
    assert 'sample-average optimum' in lines[0] and lines[3].startswith('beta   paper')
    assert not any('*' in line for line in lines[2:])          # every optimum judged one


def test_an_optimum_is_judged_here_not_by_slsqps_status(gamma, gamma_plans):
    # a level the VP plan is far below: SLSQP runs onto the trust box, where every draw
    # violates and the smoothed share is flat; the result says it is no optimum
    sam, vp, emp = gamma_plans
    far = sample_optimum(gamma, 0.6, vp.inputs, violation=emp)
    assert not far.converged
    assert 'trust box' in far.message and far.violation > 0.6


def test_bad_arguments_are_refused_by_name(gamma, gamma_plans):
    sam, _, emp = gamma_plans
    for level in (0.0, 1.0, -0.1, float('nan')):
        with pytest.raises(ConfigError, match='level'):
            sample_optimum(gamma, level, sam.inputs, violation=emp)
    with pytest.raises(ConfigError, match=r'start: expected a finite plan of shape \(5, 3\)'):
        EmpiricalViolation(gamma, np.zeros((4, 3)), samples=10, seed=0)
    with pytest.raises(ConfigError, match='width'):
        EmpiricalViolation(gamma, sam.inputs, samples=10, seed=0, width=0.0)
    with pytest.raises(ConfigError, match='samples'):
        EmpiricalViolation(gamma, sam.inputs, samples=10**9, seed=0)
    cfg = paper_config('gamma')
    cfg['cost'] = 'fuel_l1'
    with pytest.raises(ConfigError, match='quadratic cost and box inputs'):
        EmpiricalViolation(load_scenario(cfg), sam.inputs, samples=10, seed=0)
