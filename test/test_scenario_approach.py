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

"""Scenario approach: the paper's sample count, its published cost, exact constraint generation."""

from ccoc_ros import monte_carlo, solve, Status
from ccoc_ros.model.moments import Moments
from ccoc_ros.model.published import PUBLISHED, SCENARIO_COST_RTOL
from ccoc_ros.solvers.paper.scenario_approach import _constraint_generation, sample_count
import cvxpy as cp
import numpy as np
import pytest


def test_sample_count_of_the_paper():
    assert sample_count(0.15, 1e-8, 15) == 446


def test_scenario_cost_and_satisfaction_match_the_table(beta):
    costs, sats = [], []
    for seed in range(5):
        sol = solve(beta, method='scenario', seed=seed)
        assert sol.status is Status.SOLVED and sol.certified and sol.extra['samples'] == 446
        costs.append(sol.cost)
        sats.append(monte_carlo(beta, sol.inputs, samples=20_000, seed=100 + seed).satisfaction)
    published = PUBLISHED['beta', 'scenario']
    assert np.median(costs) == pytest.approx(published.cost, rel=SCENARIO_COST_RTOL)
    assert np.median(sats) >= 0.98


def test_seeded_draws_are_reproducible(beta):
    a = solve(beta, method='scenario', seed=7)
    b = solve(beta, method='scenario', seed=7)
    c = solve(beta, method='scenario', seed=8)
    np.testing.assert_array_equal(a.inputs, b.inputs)
    assert not np.allclose(a.inputs, c.inputs)


def test_constraint_generation_equals_the_full_program(beta):
    mo = Moments.of(beta)
    rng = np.random.default_rng(0)
    xi = beta.model.sample(rng, 446) - beta.model.mean
    rows = mo.scenario_rows(xi).reshape(-1, 15)
    rhs = np.tile(mo.h - mo.e_x0 @ beta.x0, 446)
    u_cg, detail, rounds = _constraint_generation(rows, rhs, -0.1 * np.ones(15), 0.1 * np.ones(15))
    assert detail == '' and rounds >= 1
    u = cp.Variable(15)
    cp.Problem(cp.Minimize(cp.sum_squares(u)), [rows @ u <= rhs, cp.abs(u) <= 0.1]).solve(
        solver=cp.CLARABEL)
    np.testing.assert_allclose(u_cg, u.value, atol=1e-6)
    assert np.max(rows @ u_cg - rhs) <= 1e-9
