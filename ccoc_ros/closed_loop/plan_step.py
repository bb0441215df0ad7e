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
What the planner decided at one step, and where a command came from.

:class:`PlanStep` is the result of :meth:`~.planner.RecedingHorizonPlanner.make_step`;
:class:`Fallback` says where the command came from when no certified plan was made for it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import enum

from ccoc_ros.closed_loop.model_check import CheckStatus, Verdict
from ccoc_ros.solvers.result import Solution
import numpy as np


class Fallback(enum.Enum):
    """Where a command came from when the solve did not give a certified plan."""

    NONE = 'none'
    """The command is the first input of a certified plan computed for this step."""

    PREVIOUS_PLAN = 'previous_plan'
    """The next input of the last certified plan."""

    ZERO = 'zero'
    """No certified plan was ever available: coast (zero input)."""

    ESTIMATE = 'estimate'
    """``widen`` found no plan certified under the observed law: the first input of a plan
    under its point estimate (sample means and variances, no margin), which certifies
    nothing."""


@dataclass(frozen=True)
class PlanStep:
    """
    What the planner decided at one step, with the plan and the risk it rests on.

    Attributes
    ----------
    step : int
        Index ``k`` of the step whose input is commanded (0-based).
    command : ndarray, shape (m,)
        Input to apply, always in the admissible set.
    fallback : Fallback
    solution : Solution or None
        The solve of this step (None when the step was past the horizon).
    plan : ndarray, shape (N - k, m) or None
        Remaining plan the command comes from.
    predicted : ndarray, shape (N - k + 1, n) or None
        Mean trajectory of that plan from ``x(k)``.
    risk_budget : float
        Alpha given to this solve.
    risk_spent : float
        Risk given by earlier plans to the steps flown so far.
    risk_planned : float
        Risk the commanded plan gives to the remaining steps (a fallback: the bound of the
        commanded step at the current state, :attr:`risk_booked`).
    solve_time_s : float
    reason : str
        Why the solve failed, if it did.
    risk_booked : float
        What the commanded step spends once flown: a bound on missing its targets given the
        state it is flown from (:mod:`.books`); ``nan`` for a step the books do not cover.
    certificate : str
        What :attr:`risk_booked` rests on (``vp``, ``cantelli``, ``gaussian``, ``sampled``).
    books_exceeded : float
        How far the books (``risk_spent + risk_booked``) pass ``alpha`` once this step is flown
        (0: within; only a fallback's booking can pass it).
    model_check : CheckStatus
        The model check when the plan was made (every transition flown up to this state).
    widened : str
        The estimate a widened plan rests on (``on_model_rejected: widen``), empty otherwise.

    """

    step: int
    command: np.ndarray
    fallback: Fallback
    solution: Solution | None
    plan: np.ndarray | None
    predicted: np.ndarray | None
    risk_budget: float
    risk_spent: float
    risk_planned: float
    solve_time_s: float
    reason: str = ''
    risk_booked: float = float('nan')
    certificate: str = ''
    books_exceeded: float = 0.0
    model_check: CheckStatus = field(default_factory=CheckStatus)
    widened: str = ''

    @property
    def certified(self) -> bool:
        """Tell whether the command comes from a certified plan computed for this step."""
        return self.fallback is Fallback.NONE

    @property
    def model_rejected(self) -> bool:
        """Tell whether the plan was made under a model the check has rejected."""
        return self.model_check.verdict is Verdict.REJECTED
