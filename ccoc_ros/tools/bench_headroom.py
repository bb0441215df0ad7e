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
``ccoc bench --only headroom``: how much cheaper than the sampled plans any plan could be.

For the paper states and seeded dispersed beta states, the sample-average optimum of
:mod:`ccoc_ros.analysis.headroom` (scipy's SLSQP on the empirical joint violation of draws of
the model's own sampler, nothing of the sampled method's surrogate or search) at two levels:
the sampled plan's own violation on those draws (is the plan the best at what it spends?) and
alpha itself (what the whole budget, spent exactly, would save; no finite sample certifies a
plan there). The optimum at alpha is found twice, from the sampled plan and from the VP plan
by a continuation of levels, and judged by a fresh Monte Carlo of the model.
"""

from __future__ import annotations

from typing import Any

from ccoc_ros.analysis.headroom import EmpiricalViolation, sample_optimum, SampleOptimum
from ccoc_ros.analysis.montecarlo import monte_carlo
from ccoc_ros.model.problem import Scenario
from ccoc_ros.solvers.compiled import compile_problem
from ccoc_ros.tools.bench import bench_dispersion
from ccoc_ros.tools.paper import paper_scenario
import numpy as np

#: Levels of the continuation from the VP plan's violation to alpha.
CONTINUATION = 5


def from_plan(sc: Scenario, start: np.ndarray, level: float, emp: EmpiricalViolation,
              steps: int = CONTINUATION) -> SampleOptimum:
    """
    Reach the sample-average optimum at ``level`` from a plan far below it, level by level.

    Parameters
    ----------
    sc : Scenario
        The problem.
    start : ndarray, shape (N, m)
        A plan whose violation on ``emp``'s draws is below ``level`` (a VP plan).
    level : float
        Violation share asked.
    emp : EmpiricalViolation
        The draws.
    steps : int
        Geometric levels from the start's violation (at least 1e-3) to ``level``.

    Returns
    -------
    SampleOptimum
        The last level's (on one dispersed beta state of the bench SLSQP runs onto the flat
        share, where every draw violates, and stays there: it is not judged an optimum).

    """
    plan = np.asarray(start, dtype=float)
    first = max(emp.exact(plan), 1e-3)
    best = None
    for lev in np.geomspace(min(first, level), level, steps + 1)[1:]:
        best = sample_optimum(sc, float(lev), plan, violation=emp)
        plan = best.inputs
    assert best is not None
    return best


def headroom_figures(dispersed: int = 10, samples: int = 20_000, fresh: int = 200_000,
                     continuation: int = CONTINUATION) -> list[dict[str, Any]]:
    """
    Compare every sampled plan with the sample-average optimum at its violation and at alpha.

    Parameters
    ----------
    dispersed : int
        Seeded dispersed beta states (+-0.5 m, +-1 mm/s) after the two paper states.
    samples : int
        Draws of the sample average.
    fresh : int
        Monte Carlo trajectories judging the optimum at alpha.
    continuation : int
        Levels of the continuation from the VP plan (:func:`from_plan`).

    Returns
    -------
    list of dict
        One per state: the sampled plan's cost and violation on the draws, the optimum at
        that violation and at alpha (from the sampled plan; from the VP plan), its fresh
        Monte Carlo violation, and whether each optimum was judged one.

    """
    disp = bench_dispersion()
    rows = []
    for case, count in (('gamma', 0), ('beta', dispersed)):
        sc = paper_scenario(case)
        problem = compile_problem(sc)
        states = [('paper', sc.x0)] + [(f'dispersed {i}', sc.x0 + disp.sample(0, i))
                                       for i in range(count)]
        for name, x in states:
            sam = problem.solve(method='sampled', x0=x)
            vp = problem.solve(method='vp', x0=x)
            if not sam.ok or sam.inputs is None:
                continue
            emp = EmpiricalViolation(sc, sam.inputs, samples=samples, seed=3, x0=x)
            spent = emp.exact(sam.inputs)
            same = sample_optimum(sc, spent, sam.inputs, violation=emp)
            full = sample_optimum(sc, sc.alpha, sam.inputs, violation=emp)
            other = (from_plan(sc, vp.inputs, sc.alpha, emp, continuation)
                     if vp.inputs is not None else None)
            mc = monte_carlo(sc, full.inputs, samples=fresh, seed=11, x0=x)
            rows.append({'case': case, 'state': name, 'alpha': sc.alpha,
                         'sampled_cost': sam.cost, 'certificate': sam.certificate_name,
                         'spent': spent, 'same_cost': same.cost,
                         'same_converged': same.converged, 'full_cost': full.cost,
                         'full_violation': full.violation, 'full_converged': full.converged,
                         'full_fresh': 1.0 - mc.satisfaction,
                         'vp_start_cost': float('nan') if other is None else other.cost,
                         'vp_start_converged': other is not None and other.converged,
                         'samples': samples})
    return rows


def format_headroom(rows: list[dict[str, Any]]) -> str:
    """Plain-text table of :func:`headroom_figures`, with the dispersed states' means."""
    lines = ['Sampled plans against the sample-average optimum (SLSQP on the empirical joint '
             f'violation of {rows[0]["samples"] if rows else 0} draws of the model\'s own '
             'sampler; costs 1e-3 (m/s)^2; * not judged a local optimum)',
             f'{"case":6} {"state":13} {"sampled":>8} {"spent":>6} {"same":>8} {"diff":>7} '
             f'{"at alpha":>8} {"diff":>7} {"from VP":>8} {"fresh MC":>8}']

    def mark(ok: bool) -> str:
        return ' ' if ok else '*'

    for r in rows:
        s = r['sampled_cost']
        lines.append(
            f'{r["case"]:6} {r["state"]:13} {1e3 * s:8.5f} {r["spent"]:6.4f} '
            f'{1e3 * r["same_cost"]:8.5f}{mark(r["same_converged"])}'
            f'{100 * (r["same_cost"] / s - 1):+6.2f}% '
            f'{1e3 * r["full_cost"]:8.5f}{mark(r["full_converged"])}'
            f'{100 * (r["full_cost"] / s - 1):+6.2f}% '
            f'{1e3 * r["vp_start_cost"]:8.5f}{mark(r["vp_start_converged"])}'
            f'{r["full_fresh"]:8.4f}')
    spread = [r for r in rows if r['state'].startswith('dispersed')]
    if spread:
        same = np.mean([r['same_cost'] / r['sampled_cost'] - 1 for r in spread])
        full = np.mean([r['full_cost'] / r['sampled_cost'] - 1 for r in spread])
        lines.append(f'dispersed beta, mean: {100 * same:+.2f}% at the violation the sampled '
                     f'plans spend, {100 * full:+.2f}% at alpha')
    return '\n'.join(lines)
