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
Baseline: the scenario approach (Campi, Garatti & Prandini 2008).

``N_s = ceil(2 / alpha * (ln(1 / delta) + d))`` sampled control-matrix sequences (``d = N m``
decision variables), every half-space enforced on every sample; the plan then violates the
joint constraint with probability at most ``alpha`` with confidence ``1 - delta``.
"""

from __future__ import annotations

import math
import time
import warnings

from ccoc_ros.model.moments import Moments
from ccoc_ros.model.problem import Cost, InputSetKind, plan_cost, Scenario
from ccoc_ros.solvers import conic
from ccoc_ros.solvers.result import Method, Solution, Status
import clarabel
import numpy as np
import scipy.sparse as sp


_METHOD = Method('scenario')


def sample_count(alpha: float, delta: float, decision_vars: int) -> int:
    """
    Count the scenarios by the paper's formula.

    Parameters
    ----------
    alpha : float
        Violation level.
    delta : float
        Confidence parameter.
    decision_vars : int
        ``m N``.

    Returns
    -------
    int
        446 for the paper's ``alpha = 0.15, delta = 1e-8, m N = 15``.

    """
    return int(math.ceil(2.0 / alpha * (math.log(1.0 / delta) + decision_vars)))


def solve_scenario(scenario: Scenario, moments: Moments, *, x0: np.ndarray | None = None,
                   alpha: float | None = None, seed: int | None = 0,
                   samples: int | None = None) -> Solution:
    """
    Solve the sampled convex program.

    Parameters
    ----------
    scenario : Scenario
        The problem.
    moments : Moments
        Moment maps of ``scenario`` (their random sensitivities build the sampled rows).
    x0 : ndarray, shape (n,), optional
        Initial state (default: the scenario's).
    alpha : float, optional
        Joint violation probability allowed.
    seed : int or None
        Seed of the sample draw (None: fresh entropy).
    samples : int, optional
        Override the sample count.

    Returns
    -------
    Solution
        ``certified`` means every sampled constraint holds on the returned plan; ``risk_bound``
        is ``alpha`` (at confidence ``1 - delta``, in ``extra``).

    """
    start = time.perf_counter()
    x0 = scenario.x0 if x0 is None else np.asarray(x0, dtype=float)
    alpha = scenario.alpha if alpha is None else float(alpha)
    horizon, m = scenario.horizon, scenario.m
    count = samples if samples is not None else sample_count(alpha, scenario.delta, horizon * m)
    rng = np.random.default_rng(seed)
    xi = scenario.model.sample(rng, count) - scenario.model.mean[None]
    rows = moments.scenario_rows(xi).reshape(count * moments.size, horizon * m)
    rhs = np.tile(moments.h - moments.e_x0 @ x0, count)
    if scenario.noise_cov is not None:
        noise = scenario.sample_noise(rng, count)
        assert noise is not None        # the scenario has process noise
        rhs -= (noise.reshape(count, -1) @ moments.noise_map.reshape(moments.size, -1).T).ravel()
    extra = {'samples': count, 'confidence': 1.0 - scenario.delta, 'seed': seed}
    if scenario.inputs.kind is InputSetKind.BOX and scenario.cost is Cost.QUADRATIC:
        low, high = scenario.inputs.box()
        found, detail, rounds = _constraint_generation(
            rows, rhs, np.tile(low, horizon), np.tile(high, horizon))
        extra['working_set_rounds'] = rounds
        return _finish(scenario, moments, found, detail, rows, rhs, alpha, start, extra)
    import cvxpy as cp      # here: importing the package must not import cvxpy (0.27 s)
    u = cp.Variable(horizon * m)
    uk = cp.reshape(u, (horizon, m), order='C')
    cons = [rows @ u <= rhs]
    if scenario.inputs.kind is InputSetKind.BOX:
        low, high = scenario.inputs.box()
        cons += [u >= np.tile(low, horizon), u <= np.tile(high, horizon)]
    else:
        cons.append(cp.norm(uk, scenario.inputs.order, axis=1)  # type: ignore[arg-type]
                    <= scenario.inputs.bound)
    objective = {Cost.QUADRATIC: lambda: cp.sum_squares(u), Cost.FUEL_L1: lambda: cp.norm1(u),
                 Cost.FUEL_L2: lambda: cp.sum(cp.norm(uk, 2, axis=1))}[scenario.cost]()
    problem = cp.Problem(cp.Minimize(objective), cons)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', UserWarning)
            problem.solve(solver=cp.CLARABEL)
        if problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            found, detail = None, 'infeasible'
        elif u.value is None:
            found, detail = None, str(problem.status)
        else:
            found, detail = np.asarray(u.value), ''
    except cp.SolverError as exc:
        found, detail = None, f'error: {exc}'
    return _finish(scenario, moments, found, detail, rows, rhs, alpha, start, extra)


def _constraint_generation(rows: np.ndarray, rhs: np.ndarray, lower: np.ndarray,
                           upper: np.ndarray) -> tuple[np.ndarray | None, str, int]:
    """
    ``min U^T U  s.t.  rows U <= rhs,  lower <= U <= upper`` by constraint generation.

    Returns
    -------
    tuple
        ``(U or None, detail, rounds)``; detail is ``'infeasible'`` or a solver status on failure.

    """
    nvar = rows.shape[1]
    scale = float(max(np.max(np.abs(lower)), np.max(np.abs(upper)), 1e-12))
    tol = 1e-9 * max(1.0, float(np.max(np.abs(rhs))))
    settings = conic.settings()
    p = sp.triu(2.0 * sp.identity(nvar, format='csc'), format='csc')
    box = sp.vstack([sp.identity(nvar), -sp.identity(nvar)], format='csr')
    box_b = np.concatenate([upper, -lower]) / scale
    working = np.zeros(rows.shape[0], dtype=bool)
    u = np.zeros(nvar)
    for rounds in range(1, 200):
        viol = rows @ u - rhs
        bad = np.nonzero((viol > tol) & ~working)[0]
        if bad.size == 0:
            return u, '', rounds - 1
        # Add the most violated constraints (at most 64 a round).
        working[bad[np.argsort(viol[bad])[::-1][:64]]] = True
        sel = np.nonzero(working)[0]
        a = sp.vstack([sp.csr_matrix(rows[sel] * scale), box], format='csc')
        b = np.concatenate([rhs[sel], box_b])
        sol = clarabel.DefaultSolver(
            p, np.zeros(nvar), a, b, [
                clarabel.NonnegativeConeT(
                    a.shape[0])], settings).solve()
        status = str(sol.status)
        if status in ('PrimalInfeasible', 'AlmostPrimalInfeasible'):
            return None, 'infeasible', rounds
        if status not in ('Solved', 'AlmostSolved'):
            return None, status, rounds
        u = np.asarray(sol.x) * scale
    return None, 'working set did not converge', rounds


def _finish(scenario: Scenario, moments: Moments, found: np.ndarray | None, detail: str,
            rows: np.ndarray, rhs: np.ndarray, alpha: float, start: float,
            extra: dict) -> Solution:
    """Check the sampled constraints on the plan and build the Solution."""
    elapsed = time.perf_counter() - start
    horizon, m = scenario.horizon, scenario.m
    if found is None:
        status = Status.INFEASIBLE if detail == 'infeasible' else Status.SOLVER_ERROR
        return Solution.failure(status, _METHOD, f'sampled program: {detail}',
                                alpha=alpha, solve_time_s=elapsed, extra=extra)
    plan = scenario.inputs_project(found.reshape(horizon, m))
    worst = float(np.max(rows @ plan.ravel() - rhs))
    extra['max_sample_violation'] = max(worst, 0.0)
    # Interior-point solutions meet the sampled constraints to the solver tolerance only.
    ok = worst <= 1e-7 * max(1.0, float(np.max(np.abs(moments.h))))
    if not ok:
        return Solution.failure(Status.NOT_CERTIFIED, _METHOD,
                                f'sampled constraint violated by {worst:.3g}', alpha=alpha,
                                solve_time_s=elapsed, extra=extra)
    return Solution(status=Status.SOLVED, certified=True, method=_METHOD,
                    allocation=None, cost=plan_cost(scenario.cost, plan), inputs=plan,
                    lambdas=None, risk_bound=alpha, risk=None, iterations=0,
                    solve_time_s=elapsed, alpha=alpha, extra=extra)
