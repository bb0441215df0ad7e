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
Alternate convex search (ACS) for the Boole + tail-bound reformulation (the paper's Algorithm 1).

The U-step (:mod:`ccoc_ros.solvers.ustep`) and the lambda-step
(:mod:`ccoc_ros.solvers.lambda_steps`) alternate
until the plan stops changing. Every plan is checked by :func:`certify` in floating point on the
final ``U``; only certified plans are returned.
"""

from __future__ import annotations

import time

from ccoc_ros.bounds.legacy import TailBound
from ccoc_ros.model.moments import Moments
from ccoc_ros.model.problem import plan_cost, Scenario
from ccoc_ros.solvers.lambda_steps import improved_step, lam_cap, paper_step
from ccoc_ros.solvers.result import Allocation, Certificate, Method, Solution, Status
from ccoc_ros.solvers.ustep import make_ustep, margin_of, StepStatus
import numpy as np


def certify(moments: Moments, x0: np.ndarray, u: np.ndarray, lam: np.ndarray,
            bound: TailBound, alpha: float) -> Certificate:
    """
    Check a plan against the reformulated joint chance constraint, in floating point.

    Certified when, for every half-space with ``std > 0``, ``E + lam std <= h`` and
    ``lam >= lam_min``; for every half-space with ``std == 0``, ``E <= h``; and
    ``sum r(lam) <= alpha`` over the half-spaces with ``std > 0``.

    Parameters
    ----------
    moments : Moments
        Moment maps of the scenario.
    x0 : ndarray, shape (n,)
        Initial state (default: the scenario's).
    u : ndarray, shape (N, m)
        Plan, one row per step (input units, m/s for impulses).
    lam : ndarray, shape (M,)
        Multiplier of each half-space (standard deviations).
    bound : TailBound
        Tail bound turning a std into a risk.
    alpha : float
        Joint violation probability allowed.

    Returns
    -------
    Certificate

    """
    mean = moments.mean(u, x0)
    std = moments.std(u)
    random = std > 0.0
    risk = np.where(random, bound.risk(lam), 0.0)
    total = float(np.sum(risk))
    reason = ''
    bad = np.nonzero(random & (mean + lam * std > moments.h))[0]
    det = np.nonzero(~random & (mean > moments.h))[0]
    low = np.nonzero(random & (lam < bound.lam_min))[0]
    if not np.all(np.isfinite(u)):
        reason = 'plan has non-finite entries'
    elif det.size:
        reason = f'deterministic half-space {int(det[0])} violated'
    elif bad.size:
        i = int(bad[0])
        reason = (f'half-space {i} (step {int(moments.step[i])}): E + lam std exceeds h by '
                  f'{mean[i] + lam[i] * std[i] - moments.h[i]:.3g}')
    elif low.size:
        reason = f'lambda below the bound minimum {bound.lam_min:.6g} at half-space {int(low[0])}'
    elif total > alpha:
        reason = f'risk bound {total:.6g} exceeds alpha {alpha:.6g}'
    return Certificate(reason == '', reason, total, risk, mean, std)


# Share of a non-binding half-space's slack that the improved lambda-step takes back. Values
# below 1 avoid degenerate U-steps but were measured to converge more slowly on the paper's
# scenarios.
_SLACK_KEPT = 1.0
# Trust region of the refined allocation: relative change of lam allowed per trial, at the
# start and below which the search stops.
_TRUST_START = 0.5
_TRUST_STOP = 1e-3
# A half-space is "near binding" for the next U-step when the plan supports at most this
# multiple of its new multiplier (plus one standard deviation).
_NEAR = 1.25


class AcsSolver:
    """
    VP-ACS (or Cantelli / Gaussian ACS) for one scenario, compiled once.

    Parameters
    ----------
    scenario : Scenario
        The problem.

    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.moments = Moments.of(scenario)
        self.ustep = make_ustep(scenario, self.moments)
        self._h_tight = self.moments.h - margin_of(self.moments.h)

    def _rho(self, cert: Certificate) -> tuple[np.ndarray, np.ndarray]:
        """Std and supported multiplier ``(h - margin - E) / std`` (``inf`` where std is 0)."""
        mean, std = cert.mean, cert.std
        with np.errstate(divide='ignore', invalid='ignore'):
            rho = np.where(std > 0.0, (self._h_tight - mean) / std, np.inf)
        return std, rho

    def _refine(self, best: tuple[np.ndarray, np.ndarray, Certificate], x0: np.ndarray,
                bound: TailBound, alpha: float, cap: float, history: list[float],
                max_trials: int) -> tuple[tuple[np.ndarray, np.ndarray, Certificate], int]:
        """
        Trust-region exchange of risk from a certified plan (the ``refined`` allocation).

        The improved allocation stops where risk could only flow between binding half-spaces,
        which would leave the current plan infeasible. Here the linearised cost
        ``sum_i mu_i std_i lam_i`` is minimised over budget-feasible ``lam`` within
        ``|lam_i / lam_i^0 - 1| <= delta``; the trial is kept only if its U-step plan is
        certified and cheaper, otherwise ``delta`` is halved. Every kept plan is certified and
        the cost never rises. Returns the best plan and the number of trials.
        """
        u, lam, cert = best
        sc = self.scenario
        cost = plan_cost(sc.cost, u)
        step = self.ustep.solve(lam, x0)
        if step.status is not StepStatus.OPTIMAL:
            return best, 0
        delta = _TRUST_START
        trials = 0
        while trials < max_trials and delta >= _TRUST_STOP:
            trials += 1
            std = self.moments.std(step.u)
            weight = np.maximum(step.duals, 0.0) * std
            lower = np.maximum(lam * (1.0 - delta), bound.lam_min)
            upper = np.minimum(lam * (1.0 + delta), cap)
            trial_lam = improved_step(weight, upper, bound, alpha, lower)
            trial = self.ustep.solve(trial_lam, x0)
            if trial.status is StepStatus.OPTIMAL:
                trial_u = sc.inputs_project(trial.u)
                trial_cert = certify(self.moments, x0, trial_u, trial_lam, bound, alpha)
                trial_cost = plan_cost(sc.cost, trial_u)
                if trial_cert.certified and trial_cost < cost * (1.0 - 1e-7):
                    u, lam, cert, cost, step = trial_u, trial_lam, trial_cert, trial_cost, trial
                    history.append(cost)
                    delta = min(1.5 * delta, _TRUST_START)
                    continue
            delta *= 0.5
        return (u, lam, cert), trials

    def solve(self, *, bound: TailBound, allocation: Allocation = Allocation.IMPROVED,
              x0: np.ndarray | None = None, alpha: float | None = None,
              max_iterations: int | None = None, tolerance: float | None = None,
              cost_tolerance: float | None = None,
              time_limit: float | None = None) -> Solution:
        """
        Run alternate convex search.

        Parameters
        ----------
        bound : TailBound
            Tail bound turning a std into a risk.
        allocation : Allocation
            Lambda-step to use.
        x0 : ndarray, shape (n,), optional
            Initial state (default: the scenario's).
        alpha : float, optional
            Joint risk level (default: the scenario's); checked against the bound's domain.
        max_iterations, tolerance, cost_tolerance : optional
            Override the scenario's ACS options.
        time_limit : float, optional
            Wall-time budget, s: no new round starts after it. Every improved iterate is
            certified, so the best plan so far is returned (status ``SOLVED`` with a note);
            without one the status is ``ITERATION_LIMIT``.

        Returns
        -------
        Solution

        """
        start = time.perf_counter()
        sc = self.scenario
        x0 = sc.x0 if x0 is None else np.asarray(x0, dtype=float)
        alpha = sc.alpha if alpha is None else float(alpha)
        bound.check_alpha(alpha)
        max_it = sc.acs.max_iterations if max_iterations is None else int(max_iterations)
        tol = sc.acs.tolerance if tolerance is None else float(tolerance)
        cost_tol = sc.acs.cost_tolerance if cost_tolerance is None else float(cost_tolerance)
        method = {TailBound.VP: Method.VP, TailBound.CANTELLI: Method.CANTELLI,
                  TailBound.GAUSSIAN: Method.GAUSSIAN}[bound]
        big_m = self.moments.size
        cap = lam_cap(bound, alpha, big_m)
        # The authors' start: four times the budget spread evenly (not budget-feasible); the
        # first lambda-step makes it feasible. The improved allocation starts the same way and
        # switches to its own lambda-step at the first certified plan.
        share = min(4.0 * alpha / big_m, bound.max_risk)
        lam = np.full(big_m, float(bound.lam_for_risk(np.array(share))))
        history: list[float] = []
        best: tuple[np.ndarray, np.ndarray, Certificate] | None = None
        u_prev: np.ndarray | None = None
        status, reason = Status.ITERATION_LIMIT, f'no convergence in {max_it} iterations'
        rounds = 0
        certified_prev = False
        step = None
        working = None          # half-spaces the next U-step starts from (None: all)
        notes: list[str] = []
        lam_prev = lam
        rho = np.full(big_m, np.inf)
        for it in range(max_it):
            if time_limit is not None and it > 0 and time.perf_counter() - start > time_limit:
                if best is not None and allocation is not Allocation.PAPER:
                    status, reason = Status.SOLVED, ''
                    notes.append(f'time limit {time_limit:g} s reached; kept the best '
                                 'certified plan')
                else:
                    reason = f'time limit {time_limit:g} s reached without a converged plan'
                break
            rounds = it + 1
            if step is not None and np.all(lam >= lam_prev) and np.all(lam <= rho):
                # Every constraint only tightened and the previous plan still meets them all:
                # it stays optimal, so the U-step is answered without calling the solver.
                pass
            else:
                step = self.ustep.solve(lam, x0, working)
                if it == 0 and step.status is StepStatus.INFEASIBLE:
                    # The authors' start can be infeasible (long horizons). Every multiplier at
                    # the bound's minimum gives the largest feasible set any allocation can
                    # have: start from there, or conclude that no certified plan exists.
                    lam = np.full(big_m, max(bound.lam_min, 1e-9))
                    step = self.ustep.solve(lam, x0)
                    if step.status is StepStatus.INFEASIBLE:
                        status = Status.INFEASIBLE
                        reason = ('infeasible for every risk allocation: no plan meets '
                                  f'E + {bound.lam_min:.4g} std <= h on all half-spaces')
                        break
                    notes.append("authors' start infeasible; started from lam = lam_min")
                failed = step.status is not StepStatus.OPTIMAL
                if failed and best is not None and allocation is not Allocation.PAPER:
                    # The improved search can only lower the cost from a certified plan; a
                    # solver failure ends the search there, with that plan.
                    status, reason = Status.SOLVED, ''
                    notes.append(f'U-step {rounds}: {step.detail}; kept the last certified plan')
                    break
                if step.status is not StepStatus.OPTIMAL:
                    status = (Status.INFEASIBLE if step.status is StepStatus.INFEASIBLE
                              else Status.SOLVER_ERROR)
                    reason = f'U-step {rounds}: {step.detail}'
                    break
            u = sc.inputs_project(step.u)
            history.append(plan_cost(sc.cost, u))
            cert = certify(self.moments, x0, u, lam, bound, alpha)
            if cert.certified:
                best = (u, lam.copy(), cert)
            if allocation is Allocation.PAPER:
                done = u_prev is not None and np.linalg.norm(u - u_prev) <= tol
            else:
                # Converged once two consecutive improved iterates are certified and the plan
                # (or the cost, which can only fall) has stopped moving.
                done = cert.certified and certified_prev and (
                    np.linalg.norm(u - u_prev) <= tol
                    or history[-2] - history[-1] <= cost_tol * max(history[-1], 1e-300))
            if done:
                status, reason = Status.SOLVED, ''
                break
            certified_prev = cert.certified
            u_prev = u
            lam_prev = lam
            std, rho = self._rho(cert)
            if allocation is Allocation.PAPER or not cert.certified:
                lam = paper_step(rho, bound, alpha, cap)
            else:
                upper = np.maximum(lam + _SLACK_KEPT * (rho - lam), lam)
                upper = np.clip(upper, bound.lam_min, cap)
                lam = improved_step(np.maximum(step.duals, 0.0) * std, upper, bound, alpha)
            # Start the next U-step from the half-spaces near binding under the new multipliers
            # (the U-step adds any other that its answer violates, so this only saves time).
            working = (rho <= _NEAR * lam + 1.0) | (step.duals > 1e-6 * np.max(step.duals))
        if (allocation is Allocation.REFINED and best is not None and status is Status.SOLVED
                and (time_limit is None or time.perf_counter() - start < time_limit)):
            best, trials = self._refine(best, x0, bound, alpha, cap, history, max_it)
            rounds += trials
            notes.append(f'{trials} trust-region trials')
        elapsed = time.perf_counter() - start
        if best is None:
            if status is Status.SOLVED:
                status = Status.NOT_CERTIFIED
                reason = 'converged plan failed the certificate'
            return Solution.failure(status, method, reason, alpha=alpha, solve_time_s=elapsed,
                                    allocation=allocation, iterations=rounds,
                                    history=tuple(history))
        u, lam_b, cert = best
        return Solution(status, True, method, allocation, plan_cost(sc.cost, u), u, lam_b,
                        cert.risk_bound, cert.risk, rounds, elapsed, reason, alpha, tuple(history),
                        {'note': '; '.join(notes)} if notes else {})
