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

"""The two U-step implementations solve the same program; the cvxpy one is DPP."""

from ccoc_ros import load_scenario
from ccoc_ros.bounds import get_bound
from ccoc_ros.model.moments import Moments
from ccoc_ros.solvers.ustep import ClarabelUStep, CvxpyUStep, make_ustep, StepStatus
from ccoc_ros.tools.paper import paper_config
import numpy as np
import pytest


@pytest.mark.parametrize('name', ['paper_gamma', 'paper_beta'])
@pytest.mark.parametrize('share', [0.6 / 32, 0.3 / 32])
def test_fast_path_equals_cvxpy(name, share):
    sc = load_scenario(name)
    mo = Moments.of(sc)
    lam = np.full(mo.size, get_bound('vp').lam_for_risk(np.array(share)))
    lam[::3] *= 1.3                       # uneven multipliers
    ref = CvxpyUStep(sc, mo)
    fast = ClarabelUStep(sc, mo)
    assert ref.problem.is_dpp()
    for x0 in (sc.x0, sc.x0 + np.array([0.5, 0.2, -0.3, 0.0, 0.001, 0.0])):
        a, b = ref.solve(lam, x0), fast.solve(lam, x0)
        assert a.status is b.status
        if a.status is StepStatus.OPTIMAL:
            np.testing.assert_allclose(b.u, a.u, atol=1e-5)
            assert b.cost == pytest.approx(a.cost, rel=1e-5)
            scale = max(1.0, np.abs(a.duals).max())
            np.testing.assert_allclose(b.duals, a.duals, atol=1e-6 * scale, rtol=1e-3)


def test_resolve_keeps_no_state():
    sc = load_scenario('paper_gamma')
    mo = Moments.of(sc)
    step = ClarabelUStep(sc, mo)
    lam1 = np.full(mo.size, 4.8)
    first = step.solve(lam1, sc.x0).u
    step.solve(np.full(mo.size, 3.0), sc.x0 * 0.5)
    np.testing.assert_array_equal(step.solve(lam1, sc.x0).u, first)


def test_infeasible_step_is_reported():
    sc = load_scenario('paper_gamma')
    mo = Moments.of(sc)
    lam = np.full(mo.size, 50.0)
    assert ClarabelUStep(sc, mo).solve(lam, sc.x0).status is StepStatus.INFEASIBLE
    assert CvxpyUStep(sc, mo).solve(lam, sc.x0).status is StepStatus.INFEASIBLE


def test_general_problems_use_cvxpy():
    cfg = paper_config('gamma')
    cfg['cost'] = 'fuel_l1'
    sc = load_scenario(cfg)
    assert isinstance(make_ustep(sc, Moments.of(sc)), CvxpyUStep)
    assert isinstance(make_ustep(load_scenario('paper_gamma'), Moments.of(sc)), ClarabelUStep)
