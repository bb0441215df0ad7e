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
Certified plans of fixed risk allocations: an independent upper side for the lower bounds.

For a fixed allocation ``lam`` the joint problem is convex (one SOCP, written here in cvxpy);
its plan is then certified by recomputing its own multipliers and their total risk, so each
cost returned is the cost of a certified plan and no lower bound may exceed it.
"""

import math

import cvxpy as cp
import numpy as np


def allocation_program(problem, x0):
    """
    Return the convex program of a fixed allocation, its plan and its multipliers.

    ``(program, u, lam)``: ``lam`` is a cvxpy parameter, one multiplier per half-space (unused
    for a deterministic one), so a sweep over allocations compiles the program once.
    """
    sc = problem.scenario
    mo = problem.moments
    big_m, n = mo.e_u.shape
    f = mo.f.reshape(big_m, -1, n)
    low, high = sc.inputs.box()
    u = cp.Variable(n)
    lam = cp.Parameter(big_m, nonneg=True)
    base = problem.h_tight - mo.e_x0 @ x0
    cons = [u >= np.tile(low, sc.horizon), u <= np.tile(high, sc.horizon)]
    for i in range(big_m):
        rows = f[i][np.any(f[i] != 0.0, axis=1)]          # the std factor's nonzero rows
        if not rows.size and mo.c[i] == 0.0:
            cons.append(mo.e_u[i] @ u <= base[i])
            continue
        parts = ([rows @ u] if rows.size else []) + ([np.array([mo.c[i]])] if mo.c[i] else [])
        cons.append(mo.e_u[i] @ u + lam[i] * cp.norm(cp.hstack(parts)) <= base[i])
    return cp.Problem(cp.Minimize(cp.sum_squares(u)), cons), u, lam


def solve_allocation(program, lam_value):
    """Solve an :func:`allocation_program` at ``lam_value``: its plan, or None if none."""
    prob, u, lam = program
    lam.value = lam_value
    try:
        prob.solve(solver='CLARABEL')
    except cp.error.SolverError:      # numerically hopeless allocations: not a plan
        return None
    return None if u.value is None else np.asarray(u.value)


def allocation_plan(problem, x0, lam):
    """Return the cheapest plan of a fixed allocation (a convex program; None if none)."""
    return solve_allocation(allocation_program(problem, x0), lam)


def certified_cost(problem, x0, u, bound, alpha):
    """Cost of ``u`` if its own multipliers certify it at ``alpha``, else None."""
    mo = problem.moments
    big_m, n = mo.e_u.shape
    f = mo.f.reshape(big_m, -1, n)
    sigma = np.sqrt(np.sum((f @ u) ** 2, axis=1) + mo.c ** 2)
    rho = (problem.h_tight - mo.e_x0 @ x0 - mo.e_u @ u) / sigma
    if np.min(rho) < bound.least_lam(alpha) or np.sum(bound.risk(rho)) > alpha:
        return None
    return float(u @ u)


def allocation_plans(problem, x0, bound, alpha, risk, count, seed=15):
    """
    Return the costs of the certified plans of ``count`` allocations near ``risk``.

    Each draw moves every half-space's share of ``risk`` by a log-normal factor (std 0.02, 0.05
    or 0.15 in turn) and rescales the total to just under ``alpha``.
    """
    return [cost for cost, _ in allocation_inputs(problem, x0, bound, alpha, risk, count, seed)]


def allocation_inputs(problem, x0, bound, alpha, risk, count, seed=15):
    """Return ``(cost, U)`` of the certified plans of :func:`allocation_plans`' allocations."""
    rng = np.random.default_rng(seed)
    lo = bound.least_lam(alpha)
    program = allocation_program(problem, x0)
    plans = []
    for k in range(count):
        share = risk * np.exp(rng.normal(0.0, (0.02, 0.05, 0.15)[k % 3], risk.size))
        share *= alpha * (1.0 - 1e-6) / share.sum()      # room for the solver's tolerance
        lam = np.clip(bound.lam_for_risk(share), lo, 50.0)  # (larger: badly scaled programs)
        u = solve_allocation(program, lam)
        cost = None if u is None else certified_cost(problem, x0, u, bound, alpha)
        if cost is not None:
            plans.append((cost, u))
    return plans


def grid_optimum(problem, x0, bound, alpha, levels=(40, 8, 8)):
    """
    Return the least certified cost over a grid of allocations of three random half-spaces.

    The shares ``(a, b, 1 - a - b)`` of ``alpha`` (times ``1 - 1e-6``, room for the solver's
    tolerance) run over the whole simplex at a step of ``1 / levels[0]``; each further level
    searches ``+-`` one step of the last around its best point, ``levels[j]`` times finer. Every
    cost is that of a plan certified at ``alpha`` (:func:`certified_cost`).

    Returns
    -------
    cost : float
        The least certified cost found (``inf`` if none).
    solves : int
        Allocations solved.

    """
    mo = problem.moments
    f = mo.f.reshape(mo.c.size, -1)
    random = np.flatnonzero(np.any(f != 0.0, axis=1) | (mo.c != 0.0))
    assert random.size == 3, f'the grid is over three random half-spaces, not {random.size}'
    program = allocation_program(problem, x0)
    lo = bound.least_lam(alpha)
    solves = 0

    def cost(a, b):
        nonlocal solves
        share = np.array([a, b, 1.0 - a - b])
        if np.any(share <= 0.0):
            return math.inf
        lam = np.zeros(problem.moments.c.size)
        lam[random] = np.clip(bound.lam_for_risk(share * alpha * (1.0 - 1e-6)), lo, 1e3)
        solves += 1
        u = solve_allocation(program, lam)
        value = None if u is None else certified_cost(problem, x0, u, bound, alpha)
        return math.inf if value is None else value

    step = 1.0 / levels[0]
    points = [(i * step, j * step) for i in range(1, levels[0]) for j in range(1, levels[0] - i)]
    best = min((cost(a, b), a, b) for a, b in points)
    for fine in levels[1:]:
        offsets = np.arange(-fine, fine + 1) * (step / fine)
        best = min([best] + [(cost(best[1] + da, best[2] + db), best[1] + da, best[2] + db)
                             for da in offsets for db in offsets if da or db])
        step /= fine
    return best[0], solves
