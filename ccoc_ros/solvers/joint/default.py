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
The default solve: certified plans wherever the local search finds one, at a KKT point.

``solve_joint`` runs, on a compiled problem with box inputs:

1. the feasibility phase of :mod:`ccoc_ros.solvers.joint` from the start plan if one is given
   (``AcsSettings.start``, a receding horizon's last certified plan shifted by one step), then
   from the closed-form plan of :meth:`~ccoc_ros.solvers.joint.risk.ReducedRisk.start_plan`; the
   first to reach a total risk at most alpha is the certified start, and no program is solved;
2. only if neither does: the lam_min program, every multiplier at the least any certified
   allocation can give (``max(lam_min, r^-1(alpha))``): its feasible set holds every certified
   plan, so no solution is the proof of infeasibility (status ``INFEASIBLE``); else the
   feasibility phase from its plan; without a plan of total risk at most alpha the status is
   ``NO_CERTIFIED_PLAN`` with the least risk bound reached;
3. the optimality phase from the certified plan (quadratic cost), to a first-order point of the
   joint problem in ``(U, lam)``.

The plan returned passes the same certificate whichever start it came from.

Other input sets and costs run the improved ACS, with the same honest statuses; for box inputs
with another cost, the feasibility phase gives a certified plan where the ACS finds none.
:func:`solve_allocation` is the one entry by allocation: ``joint`` here, the others the ACS.
"""

from __future__ import annotations

from dataclasses import replace
import time

from ccoc_ros.model.problem import Cost, InputSetKind, plan_cost
from ccoc_ros.solvers.certificate import certify, infeasibility_verified, proof_reason
from ccoc_ros.solvers.joint.newton import feasibility, JointProblem, optimality
from ccoc_ros.solvers.joint.risk import ReducedRisk
from ccoc_ros.solvers.paper.acs import AcsSettings, run_acs
from ccoc_ros.solvers.parts import CompiledScenario
from ccoc_ros.solvers.result import Allocation, Method, Solution, Status
from ccoc_ros.solvers.threads import one_blas_thread
from ccoc_ros.solvers.ustep import StepStatus
import numpy as np


def _above(value: float, limit: float) -> str:
    """Format ``value > limit`` with the fewest digits (3 to 8) that show it is above."""
    for digits in range(3, 9):
        text = f'{value:.{digits}g}'
        if float(text) > float(f'{limit:.3g}'):
            return text
    return text


def lam_min_program(problem: CompiledScenario, x0: np.ndarray,
                    lam: float) -> tuple[np.ndarray | None, StepStatus, str]:
    """
    Solve the U-step with every multiplier at ``lam`` (working set: the last step's targets).

    With ``lam`` from :meth:`~ccoc_ros.bounds.base.TailBound.least_lam` its feasible set holds
    every certified plan: no solution proves that no risk allocation can work, once that is
    verified (the U-step solves against tightened right-hand sides and reports a status):
    ``INFEASIBLE`` only with a Farkas ray verified on the true program
    (:func:`~ccoc_ros.solvers.certificate.infeasibility_verified`; box inputs), else
    ``ERROR`` saying the infeasibility did not verify.

    Parameters
    ----------
    problem : CompiledScenario
        The compiled problem, whose moments and U-step are used.
    x0 : ndarray, shape (n,)
        Initial state.
    lam : float
        The multiplier of every half-space.

    Returns
    -------
    tuple
        The plan (N, m) or None, the step status and its detail.

    """
    mo = problem.moments
    step = problem.ustep.solve(np.full(mo.size, lam), x0,
                               mo.step == int(np.max(mo.step, initial=0)))
    if step.status is StepStatus.OPTIMAL and step.u is not None:
        return problem.scenario.inputs_project(step.u), step.status, step.detail
    if step.status is StepStatus.INFEASIBLE:
        sc = problem.scenario
        verified = False
        if sc.inputs.kind is InputSetKind.BOX:
            low, high = sc.inputs.box()
            verified = infeasibility_verified(mo, x0, lam, np.tile(low, sc.horizon),
                                              np.tile(high, sc.horizon))
        if not verified:
            return None, StepStatus.ERROR, (f'{step.detail} by the solver, not verified by a '
                                            'Farkas ray on the program with the true h')
    return None, step.status, step.detail


def reduced_risk(problem: CompiledScenario) -> ReducedRisk:
    """Risk function of a compiled problem, built on first use and kept with its parts."""
    cache = problem.parts.cache
    if 'reduced_risk' not in cache:
        cache['reduced_risk'] = ReducedRisk(problem.moments, problem.h_tight)
        cache['reduced_risk'].warm_up()
    return cache['reduced_risk']


def solve_joint(problem: CompiledScenario, settings: AcsSettings) -> Solution:
    """
    Solve for a certified plan at a first-order point of the joint problem.

    Parameters
    ----------
    problem : CompiledScenario
        Moment maps and U-step of the scenario.
    settings : AcsSettings
        Bound, initial state, alpha and limits (``allocation`` is ``JOINT``).

    Returns
    -------
    Solution
        ``SOLVED`` with a certified plan (``extra``: ``kkt_residual``, the phases' iterations),
        ``INFEASIBLE`` with the proof, ``NO_CERTIFIED_PLAN`` with ``least_risk``, or
        ``SOLVER_ERROR``.

    """
    start = time.perf_counter()
    s = settings
    bound, x0, alpha = s.bound, s.x0, s.alpha
    bound.check_alpha(alpha)
    sc = problem.scenario
    method = Method(bound.name)
    if sc.inputs.kind is not InputSetKind.BOX or sc.cost is not Cost.QUADRATIC:
        # The optimality phase is for the quadratic cost over a box: other problems take the
        # improved ACS, and the feasibility phase only where it finds no certified plan.
        sol = run_acs(problem, replace(s, allocation=Allocation.IMPROVED))
        if sol.ok or sc.inputs.kind is not InputSetKind.BOX:
            return honest(problem, s, sol)

    def fail(status: Status, reason: str, least: float = float('nan'),
             iterations: int = 0) -> Solution:
        return Solution.failure(status, method, reason, alpha=alpha,
                                solve_time_s=time.perf_counter() - start,
                                allocation=Allocation.JOINT, iterations=iterations,
                                least_risk=least)

    risk = reduced_risk(problem)
    low, high = sc.inputs.box()
    joint = JointProblem(risk, x0, bound, alpha, np.tile(low, sc.horizon),
                         np.tile(high, sc.horizon))
    notes: list[str] = []
    deadline = None if s.time_limit is None else start + s.time_limit
    certified = alpha * (1.0 - 1e-9)
    # The starts tried before any program is solved: the given plan (a receding horizon's last
    # one, shifted), then the closed-form plan of ReducedRisk.start_plan. The first to certify
    # skips the lam_min program: a certified plan exists, so no proof of infeasibility is
    # wanted. (The authors' ACS was a third start after the lam_min plan: on 840 seeded states,
    # the envelope sets and wider dispersions, it certified none the two Newton starts missed,
    # and took 80% of a failing solve.)
    starts = [] if s.start is None else [('warm start', s.start.ravel())]
    starts.append(('', risk.start_plan(x0)))
    feas, least, iterations = None, float('inf'), 0
    with one_blas_thread():      # the Newton phases' small dense algebra
        for label, plan in starts:
            u_try = np.clip(plan, joint.lower, joint.upper)
            if not np.isfinite(joint.rho(u_try)[0]):      # a sure violation: no Newton start
                continue
            tried = feasibility(joint, u_try, deadline=deadline)
            least, iterations = min(least, tried.phi), iterations + tried.iterations
            if tried.phi <= certified and joint.admits(tried.u):
                feas = tried
                if label:
                    notes.append(label)
                break
        if feas is None:
            floor = bound.least_lam(alpha)
            u_min, status, detail = lam_min_program(problem, x0, floor)
            if u_min is None:
                if status is StepStatus.INFEASIBLE:
                    return fail(Status.INFEASIBLE, proof_reason(floor))
                return fail(Status.NO_CERTIFIED_PLAN,
                            f'least risk bound {_above(least, alpha)} > alpha {alpha:.3g} '
                            f'(local search); no proof of infeasibility: lam = lam_min '
                            f'program: {detail}', least, iterations)
            feas = feasibility(joint, u_min.ravel(), deadline=deadline)
            least, iterations = min(least, feas.phi), iterations + feas.iterations
        if feas.phi > certified or not joint.admits(feas.u):
            if deadline is not None and time.perf_counter() > deadline:
                return fail(Status.ITERATION_LIMIT, f'time limit {s.time_limit:g} s reached '
                            f'without a certified plan (least risk bound so far {least:.3g})',
                            least, iterations)
            return fail(Status.NO_CERTIFIED_PLAN,
                        f'least risk bound {_above(least, alpha)} > alpha {alpha:.3g} (local '
                        'search from the closed-form plan and the lam = lam_min plan)', least,
                        iterations)
        u_cert = feas.u
        kkt = float('nan')
        if sc.cost is Cost.QUADRATIC:
            opt = optimality(joint, u_cert, deadline=deadline, evaluation=feas.evaluation)
            u_cert, kkt, iterations = opt.u, opt.kkt, iterations + opt.iterations
        else:
            notes.append(f'{sc.cost.value} cost: the improved ACS found no certified plan; this '
                         'is the plan of the feasibility phase, not optimised')
        rho = joint.rho(u_cert)[1]
    u = sc.inputs_project(u_cert.reshape(sc.horizon, sc.m))
    lam = np.where(np.isfinite(rho), rho, bound.lam_min)
    cert = certify(problem.moments, x0, u, lam, bound, alpha)
    elapsed = time.perf_counter() - start
    if not cert.certified:
        return fail(Status.NOT_CERTIFIED, cert.reason, least, iterations)
    cost = plan_cost(sc.cost, u)
    extra: dict[str, object] = {'kkt_residual': kkt, 'feasibility_iterations': feas.iterations}
    if notes:
        extra['note'] = '; '.join(notes)
    return Solution(status=Status.SOLVED, certified=True, method=method,
                    allocation=Allocation.JOINT, cost=cost, inputs=u, lambdas=lam,
                    risk_bound=cert.risk_bound, risk=cert.risk, iterations=iterations,
                    solve_time_s=elapsed, alpha=alpha, history=(cost,), extra=extra,
                    least_risk=min(least, cert.risk_bound))


def solve_allocation(problem: CompiledScenario, settings: AcsSettings) -> Solution:
    """
    Run the solve that ``settings.allocation`` names, with ``settings.bound``.

    The joint allocation runs :func:`solve_joint`, the others the ACS of their strategy (with
    an honest status). The bound need not certify: the sampled method passes its surrogate
    and certifies the plans by samples.

    Parameters
    ----------
    problem : CompiledScenario
        Moment maps and U-step of the scenario.
    settings : AcsSettings
        Bound, allocation, initial state, alpha and limits (already checked).

    Returns
    -------
    Solution

    """
    if settings.allocation is Allocation.JOINT:
        return solve_joint(problem, settings)
    return honest(problem, settings, run_acs(problem, settings))


def honest(problem: CompiledScenario, settings: AcsSettings, sol: Solution) -> Solution:
    """
    Keep ``INFEASIBLE`` only with a proof: re-check an ACS failure with the lam_min program.

    Parameters
    ----------
    problem : CompiledScenario
        The compiled problem.
    settings : AcsSettings
        What was solved.
    sol : Solution
        The ACS result.

    Returns
    -------
    Solution
        ``sol``, or the same failure as ``NO_CERTIFIED_PLAN`` when the lam_min program has a
        solution (the plan exists, the search did not find a certified one).

    """
    if sol.status is not Status.INFEASIBLE or sol.reason.startswith('infeasible for every'):
        return sol
    floor = settings.bound.least_lam(settings.alpha)
    u_min, status, detail = lam_min_program(problem, settings.x0, floor)
    if u_min is None and status is StepStatus.INFEASIBLE:
        return replace(sol, reason=f'{sol.reason}; {proof_reason(floor)}')
    least = float('nan')
    if u_min is not None and problem.scenario.inputs.kind is InputSetKind.BOX:
        least = reduced_risk(problem).evaluate(u_min.ravel(), settings.x0, settings.bound).phi
    why = ('the lam = lam_min program has a plan' if u_min is not None
           else f'the lam = lam_min program: {detail}')
    return replace(sol, status=Status.NO_CERTIFIED_PLAN, least_risk=least,
                   reason=f'{sol.reason} (not a proof: {why})')
