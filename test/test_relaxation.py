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
from ccoc_ros.solvers.dual_bound import dual_ball, dual_bound
from ccoc_ros.solvers.proofs import program, relaxation, tightening
from ccoc_ros.tools.paper import paper_scenario
from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import numpy as np
import pytest
import scipy.sparse as sp
from support.allocations import allocation_inputs, allocation_plans
from support.envelope_sets import build, spec
from support.nlp_reference import solve_joint_nlp

# The package's plans and the global lower bounds a spatial branch-and-bound (SCIP, 300 s)
# proved for them (issue 15): the global optimum lies between, and so must every sound bound
# (below the plan; it may be above SCIP's, which is a bound too, not the optimum).
SCIP = {('paper_gamma', 'vp'): (0.892965e-3, 0.891964e-3),
        ('paper_beta', 'vp'): (0.990923e-3, 0.988617e-3),
        ('paper_gamma', 'cantelli'): (1.005419e-3, 0.998278e-3)}


# The issue asked for 4% / 7%, issue 28 for 0.5% in tens of ms; the README says 0.17% / 0.12%
# in 3-4 programs (Cantelli gamma: 0.10% in 5), the ball steps stopping at the gap asked.
@pytest.mark.parametrize('name,method,gap,programs', [('paper_gamma', 'vp', 0.0018, 3),
                                                      ('paper_beta', 'vp', 0.0013, 4),
                                                      ('paper_gamma', 'cantelli', 0.0012, 5)])
def test_the_paper_plans_come_with_a_bound_within_the_readme_gap(name, method, gap, programs):
    sol = solve(name, method=method, lower_bound=True)
    cost, proven = SCIP[(name, method)]
    assert sol.cost == pytest.approx(cost, rel=2e-6)
    assert proven < sol.cost and sol.lower_bound <= sol.cost
    assert sol.gap == pytest.approx((sol.cost - sol.lower_bound) / sol.cost, rel=1e-12)
    assert sol.gap <= gap
    assert 1 < sol.extra['lower_bound_solves'] <= programs
    doc = sol.to_dict()
    assert doc['lower_bound'] == sol.lower_bound and doc['gap'] == sol.gap


def test_tightening_only_raises_the_bound():
    """Rounds of range programs (no balls): each bound at least the last, none above the plan."""
    sc = load_scenario('paper_beta')
    problem = compile_problem(sc)
    sol = problem.solve()
    values = [relaxation.lower_bound(problem, sc.x0, get_bound('vp'), sc.alpha, sol.cost,
                                     rounds=r, rows=8, steps=0, gap=0.0).value
              for r in (0, 1, 2)]
    assert values[0] <= values[1] <= values[2] <= sol.cost
    # rounds 0 is every lam_i at its least value: the lam_min program's cost, from below
    assert (sol.cost - values[0]) / sol.cost == pytest.approx(0.096, abs=0.003)
    # a proof's target ends the rounds once a round's bound meets it, and only then
    for enough, done in ((values[0], 0), (values[1], 1), (math.inf, 2)):
        relax = relaxation.Relaxation(problem, sc.x0, get_bound('vp'), sc.alpha, sol.cost)
        relax.cuts_even, relax.cuts_geometric = relaxation.BALL_CUTS
        best, _, rounds = relax.tighten(2, 8, None, enough=enough, steps=0)
        assert rounds == done and best >= min(enough, values[2]) * (1 - 1e-12), enough


def test_each_ball_step_raises_the_bound_until_the_gap_asked():
    """
    The balls (one program a step) raise the bound on the paper states to the gap asked.

    Each step's bound is at least the last's and below the plan; the gap asked ends the
    steps at the first bound that meets it (the bench's test has them against a round of
    range programs).
    """
    for name in ('paper_gamma', 'paper_beta'):
        sc = load_scenario(name)
        problem = compile_problem(sc)
        sol = problem.solve()
        vp = get_bound('vp')
        bounds = [relaxation.lower_bound(problem, sc.x0, vp, sc.alpha, sol.cost, steps=s,
                                         gap=0.0) for s in range(5)]
        values = [b.value for b in bounds]
        assert values == sorted(values) and values[-1] <= sol.cost, values
        assert [b.solves for b in bounds] == [1, 2, 3, 4, 5]
        for gap in (5e-2, 5e-3, 1e-3):
            found = relaxation.lower_bound(problem, sc.x0, vp, sc.alpha, sol.cost, gap=gap)
            first = next(i for i, b in enumerate(bounds) if b.gap <= gap)
            assert found.solves == first + 1 and found.gap <= gap, (name, gap)
        # to the end (README: 0.0001% in eight programs on gamma)
        end = relaxation.lower_bound(problem, sc.x0, vp, sc.alpha, sol.cost, gap=0.0)
        assert end.gap <= 5e-6 and end.solves <= 10 and end.value <= sol.cost, end


def test_a_time_boxed_bound_stops_early_says_so_and_keeps_what_it_narrowed():
    """The time box ends the tightening; the ranges narrowed by then still raise the bound."""
    sc = load_scenario('paper_beta')
    problem = compile_problem(sc)
    sol = problem.solve()
    vp = get_bound('vp')
    root, full = (relaxation.lower_bound(problem, sc.x0, vp, sc.alpha, sol.cost, rounds=r,
                                         steps=0, gap=0.0) for r in (0, 1))
    boxed = relaxation.lower_bound(problem, sc.x0, vp, sc.alpha, sol.cost, rounds=1,
                                   steps=0, gap=0.0, time_limit=0.6 * full.time_s)
    assert boxed.stopped and not full.stopped and not root.stopped
    assert root.value < boxed.value < full.value <= sol.cost      # partial, sound, looser
    assert boxed.time_s < full.time_s
    capped = problem.solve(lower_bound=True, lower_bound_time=1e-3)   # the API's box
    assert capped.extra['lower_bound_stopped'] and capped.lower_bound <= sol.cost
    assert capped.to_dict()['lower_bound_stopped'] is True
    # A box shorter than one program holds it too (a long horizon's first relaxation alone
    # took 100 s past a 2 s box): Clarabel stops at the box, its iterate still bounds soundly.
    tiny = relaxation.lower_bound(problem, sc.x0, vp, sc.alpha, sol.cost, time_limit=1e-4)
    assert tiny.stopped and tiny.solves == 1 and tiny.rounds == 0
    assert 0.0 <= tiny.value < root.value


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
        # boxes that stop Clarabel mid-solve: its iterates still bound soundly
        for box in (1e-4, 2e-3):
            boxed = solve(es.scenario, x0=x0, alpha=es.alpha, method=es.bound,
                          lower_bound=True, lower_bound_time=box)
            assert boxed.extra['lower_bound_stopped'], box
            assert 0.0 <= boxed.lower_bound <= min(sol.cost, ref.cost if ref.certified
                                                   else math.inf)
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
    value = dual_bound(p, q, a, b, exact, 1, [3], low, high)
    assert value == pytest.approx(0.5, rel=1e-14) and value <= 0.5
    rng = np.random.default_rng(3)
    for _ in range(2000):
        z = exact + rng.normal(0.0, rng.choice([1e-12, 1e-6, 1e-2, 1.0]), 4)
        assert dual_bound(p, q, a, b, z, 1, [3], low, high) <= 0.5


@settings(max_examples=200, deadline=None)
@given(scale=st.sampled_from([0.0, 1e-12, 1e-6, 1e-2, 1.0, 10.0]), seed=st.integers(0, 10**6),
       cap=st.floats(0.5, 4.0))
def test_the_ball_holds_every_point_within_the_cap_at_any_dual_point(scale, seed, cap):
    """
    The ball holds every point within the cap, at any dual point.

    ``dual_ball`` at any dual point, even one outside the cone: no point of the small
    program of objective at most the cap is outside its ball (points on a grid, checked here).
    """
    p, q, a, b = _small_program()
    low, high = np.full(2, -2.0), np.full(2, 2.0)
    rng = np.random.default_rng(seed)
    z = np.array([1.0, 0.0, 0.0, 0.0]) + rng.normal(0.0, 1.0, 4) * scale
    value, centre, radius = dual_ball(p, q, a, b, z, 1, [3], low, high, cap)
    assert value <= 0.5
    grid = np.stack(np.meshgrid(np.linspace(-2, 2, 81), np.linspace(-2, 2, 81)), -1)
    x = grid.reshape(-1, 2)
    inside = (x.sum(axis=1) >= 1.0) & (np.linalg.norm(x, axis=1) <= 2.0)
    kept = x[inside & (np.sum(x * x, axis=1) <= cap)]
    assert kept.size
    if math.isfinite(radius):
        assert np.all(np.linalg.norm(kept - centre, axis=1) <= radius)


@pytest.fixture(scope='module')
def beta_problem():
    """Compile the paper's beta once for the property tests of the ball's ranges."""
    sc = load_scenario('paper_beta')
    return sc, compile_problem(sc)


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 10**6), radius=st.sampled_from([1e-9, 1e-5, 1e-3, 1e-2, 0.1]))
def test_every_point_of_a_ball_is_within_the_ranges_it_narrows(beta_problem, seed, radius):
    """
    Narrowing to a ball drops no plan of the ball that the ranges held.

    ``narrow_ball`` over its whole domain: a centre at, near or far from the plan (in the
    input box), any radius, the points that reach each range's ends (along ``e_i``, along
    ``F_i``'s top singular vector, both signs) and random ones, a hair inside the sphere:
    every one the ranges held before (box, a-priori ``w`` and ``s``) has its ``U_j``,
    ``w_i`` and ``sigma_i`` within the narrowed ranges, and ``t_i``'s new lower end below
    ``sigma_i / w_i``.
    """
    sc, problem = beta_problem
    relax = relaxation.Relaxation(problem, sc.x0, get_bound('vp'), sc.alpha, math.inf)
    rng = np.random.default_rng(seed)
    # a centre near the package's plan or anywhere in the input box
    plan = problem.solve().inputs.ravel()
    spread = rng.choice([0.0, 1e-4, 1e-2, 1.0])
    centre = np.clip(plan + spread * (relax.upper - relax.lower) * rng.normal(size=relax.n),
                     relax.lower, relax.upper)
    directions = [rng.normal(size=relax.n) for _ in range(8)]
    for q in rng.choice(relax.random.size, 6, replace=False):
        directions.append(relax.e_u[relax.random[q]])
        fi = relax.factors[q]
        if fi.size:
            directions.append(np.linalg.svd(fi)[2][0])
    points = [centre]
    for d in directions:
        d = d / np.linalg.norm(d)
        points += [centre + radius * (1.0 - 1e-9) * d, centre - radius * (1.0 - 1e-9) * d]
    # a point a hair inside the sphere may land a hair outside once rounded (a small ball
    # far from 0): only the points in the ball as stored are claimed
    k = relax.random.size

    def kept(u):
        """Return the point's sigma and w when it is a plan within the ranges as they are."""
        x = _plan_point(relax, u)
        t, sigma = x[relax.n:relax.n + k], x[relax.n + k:relax.n + 2 * k]
        w = x[relax.n + 3 * k:]
        inside = (np.all(relax.u_low <= u) and np.all(u <= relax.u_high)
                  and np.all(relax.w_low <= w) and np.all(w <= relax.w_high)
                  and np.all(relax.s_low <= sigma) and np.all(sigma <= relax.s_high)
                  and np.all(w > 0.0) and np.all(relax.t_low <= t) and np.all(t <= relax.t_high)
                  and np.sum(relax.risk(t)) <= relax.alpha)   # a plan: its least risk in budget
        return (sigma, w) if inside else None

    # the claim: narrowing drops no point of the ball that the ranges held before
    points = [u for u in points if np.linalg.norm(u - centre) <= radius and kept(u)]
    if not points:
        return
    assert tightening.narrow_ball(relax, centre, radius)
    for u in points:
        sigma, w = kept(u) or (None, None)
        assert sigma is not None, u
        positive = w > 0.0
        assert np.all(relax.t_low[positive] <= sigma[positive] / w[positive])
    # the tangent planes at the centre, as stored: below sigma at every point of the box
    rows, cols, vals, rhs = program.tangent_rows(relax, centre)
    plane = sp.csr_matrix((vals, (rows, cols)), shape=(k, relax.nv))
    for u in points + [relax.u_low + (relax.u_high - relax.u_low) * rng.random(relax.n)
                       for _ in range(20)]:
        x = _plan_point(relax, u)
        assert np.all(plane @ x <= rhs), u


def _broken_duals(monkeypatch, seed):
    """Replace every relaxation program's dual point by a perturbed one (a solver gone bad)."""
    from types import SimpleNamespace
    real = relaxation.Relaxation._solved
    rng = np.random.default_rng(seed)

    def broken(self, solver):
        found = real(self, solver)
        z = np.asarray(found.z, float)
        kind = rng.integers(4)
        if kind == 1:
            z = z * np.exp(rng.normal(0.0, 1.0, z.size))            # every entry off
        elif kind == 2:
            z = z + rng.normal(0.0, 1e-3, z.size) * np.max(np.abs(z), initial=1.0)
        elif kind == 3:
            z = -z                                                   # out of the cone
        return SimpleNamespace(status=found.status, z=z, x=found.x)

    monkeypatch.setattr(relaxation.Relaxation, '_solved', broken)


@pytest.mark.parametrize('case,horizon,seed', [('beta', 3, 0), ('gamma', 5, 1),
                                               ('beta', 5, 2), ('gamma', 8, 3)])
def test_every_ball_holds_every_certified_plan_even_at_broken_dual_points(case, horizon, seed,
                                                                          monkeypatch):
    """
    Each ball holds every certified plan within the cap, even at broken dual points.

    Plans found without the relaxation: the package's, IPOPT's and 30 seeded allocations'
    (each certified on its own), all within the cap (the dearest). Each step's ball holds
    every one (distance checked here), and with the ranges it narrows each stays a point of
    every row and bound, also when every program's dual point is broken on purpose (scaled
    entries, noise, sign flipped).
    """
    sc = paper_scenario(case, horizon)
    problem = compile_problem(sc)
    vp = get_bound('vp')
    sol = problem.solve()
    plans = [u for _, u in allocation_inputs(problem, sc.x0, vp, sc.alpha, sol.risk, 30)]
    plans.append(sol.inputs.ravel())
    ref = solve_joint_nlp(sc, sc.x0, sc.alpha, 'vp')
    if ref.certified:
        plans.append(ref.inputs.ravel())
    assert len(plans) >= 10
    cap = max(float(u @ u) for u in plans)
    for broken in (False, True):
        if broken:
            _broken_duals(monkeypatch, seed)
        relax = relaxation.Relaxation(problem, sc.x0, vp, sc.alpha, cap)
        relax.cuts_even, relax.cuts_geometric = relaxation.BALL_CUTS
        shrunk = 0
        for _ in range(6):
            value, centre, radius, point = relax.solve_ball()
            assert value <= min(float(u @ u) for u in plans)
            if centre is None:
                continue
            assert all(np.linalg.norm(u - centre) <= radius for u in plans)
            assert tightening.narrow_ball(relax, centre, radius)
            shrunk += 1
            relax.focus, relax.tangent_at = point, centre        # as the steps set them
            for u in plans:
                assert _violation(relax, _plan_point(relax, u)) <= 1e-12
        assert shrunk == 6 or (broken and shrunk >= 3), (broken, shrunk)


def test_the_risk_cuts_are_below_the_risk_on_their_interval():
    relax = relaxation.Relaxation(*_gamma_problem())
    t = np.linspace(0.0, relax.t_max, 20001)
    risk = relax.scale * t * t / (1.0 + t * t)
    for t_high in (0.3, 1.0 / math.sqrt(3.0), 0.65, relax.t_max):
        for slope, intercept in relax.cuts(0.0, t_high):
            inside = t <= t_high
            assert np.all(slope * t[inside] + intercept <= risk[inside])


@pytest.fixture(scope='module')
def relaxations():
    """Build a relaxation per bound (VP at alpha 0.15, Cantelli at 0.35): scales and t_max."""
    sc = load_scenario('paper_gamma')
    problem = compile_problem(sc)
    return {name: relaxation.Relaxation(problem, sc.x0, get_bound(name), alpha, math.inf)
            for name, alpha in (('vp', 0.15), ('cantelli', 0.35))}


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(bound=st.sampled_from(['vp', 'cantelli']), low=st.floats(0.0, 1.0),
       width=st.floats(1e-9, 1.0), focus=st.floats(0.0, 1.0))
def test_every_cut_is_below_the_risk_on_any_box(relaxations, bound, low, width, focus):
    """
    Property (Hypothesis): on any box ``0 <= t_low < t_high <= t_max`` every cut is below ``f``.

    Dense grids of the box, with and without focus points; past VP's and Cantelli's turn at
    ``1 / sqrt 3`` the tangents at ``t_low`` went above ``f`` (issue 25): there the envelope is
    the chord through both ends.
    """
    relax = relaxations[bound]
    t_low = low * relax.t_max
    t_high = min(t_low + width * (relax.t_max - t_low), relax.t_max)
    if not t_high > t_low:
        return
    t = np.r_[np.linspace(t_low, t_high, 2001), t_low, t_high]
    exact = relax.scale * t * t / (1.0 + t * t)
    for relax.focus in (None, np.array([t_low + focus * (t_high - t_low)])):
        slope, intercept = relax.cut_table(np.array([t_low]), np.array([t_high]))
        cut = slope[0][:, None] * t[None] + intercept[0][:, None]
        assert np.all(cut <= exact), float(np.max(cut - exact))
    relax.focus = None


def test_past_the_turn_the_cut_is_the_chord_and_tight_at_both_ends():
    sc = load_scenario('paper_gamma')
    relax = relaxation.Relaxation(compile_problem(sc), sc.x0, get_bound('vp'), 0.15, math.inf)
    t_low, t_high = 0.6, 0.7137          # the box: a tangent at 0.6 was 4.5e-4 above f
    slope, intercept = relax.cut_table(np.array([t_low]), np.array([t_high]))
    f = relax.risk(np.array([t_low, t_high]))
    assert np.allclose(slope[0], (f[1] - f[0]) / (t_high - t_low), rtol=1e-14)
    ends = slope[0][None] * np.array([[t_low], [t_high]]) + intercept[0][None]
    np.testing.assert_allclose(ends, np.repeat(f[:, None], ends.shape[1], axis=1), rtol=1e-12)
    assert np.all(ends <= f[:, None])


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


def _plan_point(relax: relaxation.Relaxation, u: np.ndarray) -> np.ndarray:
    """Return a plan's own point ``(U, t = sigma / w, s = sigma, r = f(t), w)``, computed here."""
    w = relax.base[relax.random] - relax.e_u[relax.random] @ u
    sigma = np.array([math.hypot(np.linalg.norm(f @ u), relax.c[i])
                      for f, i in zip(relax.factors, relax.random)])
    t = sigma / w
    return np.r_[u, t, sigma, relax.scale * t * t / (1.0 + t * t), w]


def _violation(relax: relaxation.Relaxation, x: np.ndarray) -> float:
    """Return the worst relative violation of the programs' rows and bounds at ``x``."""
    # a linear objective's program (every row, the cost cap's cone too) and the cost's (no
    # cap; its s cones as tangent planes once the balls have set a point)
    return max(_program_violation(relax, x, np.zeros(x.size)), _program_violation(relax, x, None))


def _program_violation(relax, x, objective):
    """Return the worst relative violation of one program's rows and bounds at ``x``."""
    _, _, a, b, _, (low, high), (linear, soc) = relax._program(objective)
    slack = b - a @ x
    scale = np.abs(b) + abs(a) @ np.abs(x) + 1e-300
    worst = float(np.max(-slack[:linear] / scale[:linear], initial=0.0))
    start = linear
    for size in soc:
        head, tail = slack[start], slack[start + 1:start + size]
        norm = float(np.linalg.norm(tail))
        worst = max(worst, (norm - head) / (scale[start] + norm + 1e-300))
        start += size
    span = np.maximum(np.abs(low), np.abs(high)) + 1e-300
    return max(worst, float(np.max((low - x) / span)), float(np.max((x - high) / span)))


@pytest.mark.parametrize('name,count', [('gamma/vp/a0.15', 1), ('beta/vp/a0.15', 1),
                                        ('gamma/cantelli/a0.10', 1)])
def test_every_row_of_the_relaxation_holds_at_each_certified_plan(name, count):
    """
    Each certified plan (the package's and IPOPT's) is a point of every relaxation built.

    At the plan's own ``(U, t = sigma / w, s = sigma, r = f(t))``, computed here: every row
    of the program (McCormick, tangents, chord cones, the pairs' ``t_a + t_b >= 4 s / W``,
    the fractions' envelopes with the tightened ``s`` ranges) and every bound (the ``U``,
    ``s`` and ``r`` boxes the dual bound minimises over) holds, with the cost capped at the
    dearer plan and (least risk) with no cap, after the ball steps and a round of
    tightening. Then through the solver: the least-risk relaxation bounds the plan's own risk.
    """
    es = build(spec(name), count)
    bound = get_bound(es.bound)
    problem = compile_problem(es.scenario)
    for x0 in es.states:
        sol = problem.solve(x0=x0, alpha=es.alpha, method=es.bound)
        ref = solve_joint_nlp(es.scenario, x0, es.alpha, es.bound)
        plans = [p.inputs.ravel() for p, ok in ((sol, sol.ok), (ref, ref.certified)) if ok]
        assert plans
        cap = max(float(u @ u) for u in plans)
        for cost in (cap, math.inf):
            tight = relaxation.Relaxation(problem, x0, bound, es.alpha, cost)
            tight.tighten(1, 16)                # the balls (with a cap) and a round
            assert np.all(np.isfinite(tight.s_high)) and tight.pairs.shape == (6, 2)
            for u in plans:
                x = _plan_point(tight, u)
                k = tight.random.size
                sigma = x[tight.n + k:tight.n + 2 * k]
                assert np.all(tight.s_low <= sigma) and np.all(sigma <= tight.s_high)
                assert _violation(tight, x) <= 1e-12
        least = relaxation.Relaxation(problem, x0, bound, es.alpha, math.inf, budget=False)
        least.t_low, least.t_high = tight.t_low, tight.t_high
        least.ranges = tight.ranges
        objective = np.zeros(least.nv)
        objective[least.n + 2 * least.random.size:least.n + 3 * least.random.size] = 1.0
        value, _ = least.solve_point(objective)
        for u in plans:
            assert _violation(least, _plan_point(least, u)) <= 1e-12
            own = float(np.sum(bound.risk(1.0 / _plan_point(least, u)[least.n:least.n + k])))
            assert 0.0 < value <= own <= es.alpha * (1.0 + 1e-9)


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


def test_the_budget_cap_never_makes_nan_when_the_total_is_above_alpha_by_rounding():
    """Issue 25: the others' floors a hair above alpha made sqrt of a negative number."""
    sc = load_scenario('paper_gamma')
    relax = relaxation.Relaxation(compile_problem(sc), sc.x0, get_bound('vp'), 0.15, math.inf)
    k = relax.random.size
    for excess in (0.0, 1e-16, 1e-15, 1e-14, 1e-13):
        share = 0.15 * (1.0 + excess) / k            # every row's floor, f(t) = share
        t = math.sqrt(share / (relax.scale - share))
        relax.t_low, relax.t_high = np.full(k, t), np.full(k, relax.t_max)
        kept = relax.cap_t()
        assert not np.any(np.isnan(relax.t_high))
        if kept:                     # a box kept is a box whose t ranges are not empty
            assert np.all(relax.t_high >= relax.t_low)
