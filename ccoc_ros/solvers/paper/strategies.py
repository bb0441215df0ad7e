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
Risk-allocation strategies of the alternate convex search: one small class per ``Allocation``.

Each strategy decides, between two U-steps, when the search has converged and which
multipliers ``lam`` the next U-step gets (using the numerical lambda-steps of
:mod:`ccoc_ros.solvers.paper.lambda_steps`), and may polish the final certified plan. The loop that
calls them is :mod:`ccoc_ros.solvers.paper.acs`.
"""

from __future__ import annotations

from typing import ClassVar

from ccoc_ros.model.problem import plan_cost
from ccoc_ros.solvers.certificate import certify
from ccoc_ros.solvers.paper.lambda_steps import improved_step, paper_step, RiskBudget
from ccoc_ros.solvers.parts import CompiledScenario
from ccoc_ros.solvers.result import Allocation, Certificate
from ccoc_ros.solvers.ustep import StepResult, StepStatus
import numpy as np

# A certified plan with its multipliers and certificate.
Plan = tuple[np.ndarray, np.ndarray, Certificate]

# Share of a non-binding half-space's slack that the improved lambda-step takes back. Values
# below 1 avoid degenerate U-steps but were measured to converge more slowly on the paper's
# scenarios.
_SLACK_KEPT = 1.0
# Trust region of the refined allocation: relative change of lam allowed per trial, at the
# start and below which the search stops.
_TRUST_START = 0.5
_TRUST_STOP = 1e-3


class PaperStrategy:
    """
    The authors' lambda-step and stopping rule (for reproduction).

    Every round takes the least-squares slack step from the current plan; the search stops when
    the plan moves by at most ``tolerance``. A failure ends the search without a plan.
    """

    allocation: ClassVar[Allocation] = Allocation.PAPER
    keeps_best: ClassVar[bool] = False
    """Whether a certified plan found earlier is returned when the search is cut short."""

    def converged(self, u: np.ndarray, u_prev: np.ndarray | None, cert: Certificate,
                  certified_prev: bool, history: list[float], tolerance: float,
                  cost_tolerance: float) -> bool:
        """
        Tell whether the search stops at this plan.

        Parameters
        ----------
        u : ndarray, shape (N, m)
            Plan of this round.
        u_prev : ndarray, shape (N, m) or None
            Plan of the previous round.
        cert : Certificate
            Certificate of ``u``.
        certified_prev : bool
            Whether the previous round's plan was certified.
        history : list of float
            Cost after every U-step, this round's last.
        tolerance : float
            Change of plan below which the search has converged.
        cost_tolerance : float
            Relative cost decrease below which the search has converged.

        Returns
        -------
        bool

        """
        return u_prev is not None and bool(np.linalg.norm(u - u_prev) <= tolerance)

    def next_lam(self, lam: np.ndarray, rho: np.ndarray, std: np.ndarray, step: StepResult,
                 cert: Certificate, budget: RiskBudget) -> np.ndarray:
        """
        Multipliers of the next U-step.

        Parameters
        ----------
        lam : ndarray, shape (M,)
            Multipliers of this round.
        rho : ndarray, shape (M,)
            Multipliers the plan supports (``inf`` where the std is zero).
        std : ndarray, shape (M,)
            Standard deviation of every half-space under the plan.
        step : StepResult
            This round's U-step (its duals weigh the half-spaces).
        cert : Certificate
            Certificate of this round's plan.
        budget : RiskBudget
            Bound, joint violation probability allowed and largest multiplier.

        Returns
        -------
        ndarray, shape (M,)

        """
        return paper_step(rho, budget)

    def polish(self, problem: CompiledScenario, best: Plan, x0: np.ndarray,
               budget: RiskBudget, history: list[float],
               max_trials: int) -> tuple[Plan, int, str]:
        """
        Improve the final certified plan (nothing here).

        Parameters
        ----------
        problem : CompiledScenario
            The compiled problem (moments and U-step).
        best : tuple
            ``(u, lam, certificate)`` of the final certified plan.
        x0 : ndarray, shape (n,)
            Initial state.
        budget : RiskBudget
            Bound, joint violation probability allowed and largest multiplier.
        history : list of float
            Cost after every U-step; kept plans append theirs.
        max_trials : int
            Most U-steps to spend.

        Returns
        -------
        tuple
            The plan, the U-steps spent and a note (empty when nothing was tried).

        """
        return best, 0, ''


class ImprovedStrategy(PaperStrategy):
    """
    Iterative risk allocation from the first certified plan on (the default).

    Until a plan is certified it takes the authors' step; from then on risk moves to the
    binding half-spaces (weights ``mu_i sigma_i`` from the U-step's duals) while every ``lam``
    stays at or below what the current plan supports, so each iterate stays certified and the
    cost never rises. It stops when two consecutive certified plans agree, or when a round
    lowers the cost by less than ``cost_tolerance``.
    """

    allocation: ClassVar[Allocation] = Allocation.IMPROVED
    keeps_best: ClassVar[bool] = True

    def converged(self, u: np.ndarray, u_prev: np.ndarray | None, cert: Certificate,
                  certified_prev: bool, history: list[float], tolerance: float,
                  cost_tolerance: float) -> bool:
        """Tell whether two certified plans in a row agree (parameters as in the base class)."""
        # Converged once two consecutive improved iterates are certified and the plan (or the
        # cost, which can only fall) has stopped moving.
        return cert.certified and certified_prev and bool(
            np.linalg.norm(u - u_prev) <= tolerance
            or history[-2] - history[-1] <= cost_tolerance * max(history[-1], 1e-300))

    def next_lam(self, lam: np.ndarray, rho: np.ndarray, std: np.ndarray, step: StepResult,
                 cert: Certificate, budget: RiskBudget) -> np.ndarray:
        """Take the authors' step until certified, then risk to the binding half-spaces."""
        if not cert.certified:
            return paper_step(rho, budget)
        upper = np.maximum(lam + _SLACK_KEPT * (rho - lam), lam)
        upper = np.clip(upper, budget.bound.lam_min, budget.cap)
        assert step.duals is not None          # an optimal U-step has duals
        return improved_step(np.maximum(step.duals, 0.0) * std, upper, budget)


class RefinedStrategy(ImprovedStrategy):
    """
    ``improved``, then trust-region exchanges of risk between binding half-spaces.

    The improved allocation stops where risk could only flow between binding half-spaces, which
    would leave the current plan infeasible. Here the linearised cost ``sum_i mu_i std_i lam_i``
    is minimised over budget-feasible ``lam`` within ``|lam_i / lam_i^0 - 1| <= delta``; the
    trial is kept only if its U-step plan is certified and cheaper, otherwise ``delta`` is
    halved. Every kept plan is certified and the cost never rises.
    """

    allocation: ClassVar[Allocation] = Allocation.REFINED

    def polish(self, problem: CompiledScenario, best: Plan, x0: np.ndarray,
               budget: RiskBudget, history: list[float],
               max_trials: int) -> tuple[Plan, int, str]:
        """Exchange risk by trust-region trials from the final plan (parameters as in the base)."""
        u, lam, cert = best
        bound, alpha, cap = budget.bound, budget.alpha, budget.cap
        sc = problem.scenario
        cost = plan_cost(sc.cost, u)
        step = problem.ustep.solve(lam, x0)
        if step.status is not StepStatus.OPTIMAL:
            return best, 0, '0 trust-region trials'
        delta = _TRUST_START
        trials = 0
        while trials < max_trials and delta >= _TRUST_STOP:
            trials += 1
            assert step.u is not None and step.duals is not None   # optimal U-steps only
            std = problem.moments.std(step.u)
            weight = np.maximum(step.duals, 0.0) * std
            lower = np.maximum(lam * (1.0 - delta), bound.lam_min)
            upper = np.minimum(lam * (1.0 + delta), cap)
            trial_lam = improved_step(weight, upper, budget, lower)
            trial = problem.ustep.solve(trial_lam, x0)
            if trial.status is StepStatus.OPTIMAL and trial.u is not None:
                trial_u = sc.inputs_project(trial.u)
                trial_cert = certify(problem.moments, x0, trial_u, trial_lam, bound, alpha)
                trial_cost = plan_cost(sc.cost, trial_u)
                if trial_cert.certified and trial_cost < cost * (1.0 - 1e-7):
                    u, lam, cert, cost, step = trial_u, trial_lam, trial_cert, trial_cost, trial
                    history.append(cost)
                    delta = min(1.5 * delta, _TRUST_START)
                    continue
            delta *= 0.5
        return (u, lam, cert), trials, f'{trials} trust-region trials'


#: The strategy of every allocation option.
STRATEGIES: dict[Allocation, PaperStrategy] = {
    Allocation.PAPER: PaperStrategy(),
    Allocation.IMPROVED: ImprovedStrategy(),
    Allocation.REFINED: RefinedStrategy(),
}
