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
The closed loop's risk books: what one step flown spends, bounded from the state it is flown from.

A receding horizon flies, at step ``k`` from state ``x(k)``, one input ``u(k)``; the targets of
step ``k + 1`` are then violated with probability ``p_k = P(A_{k+1} | x(k), u(k))`` under the
random model. The books add, step by step, a bound ``b_k >= p_k`` computed at that state:

- a certified re-plan books its step-1 risk (VP, Cantelli, Gaussian: the sum of the tail bounds
  of step ``k + 1``'s half-spaces; sampled: the Clopper-Pearson bound of the step-1 part);
- a fallback step (the previous plan's next input, or zero) books :func:`step_risk` of the
  command *at the current state*: the earlier plan's share was a bound given an earlier state,
  and says nothing once the loop has moved off that plan's path (which is where re-plans fail).

By Boole across the steps, ``P(some target missed) <= E[sum_k p_k] <= E[B]`` with ``B = sum_k b_k``
the books of the path: the bound in expectation over paths. Where every step's ``b_k`` comes
from a certified re-plan within the budget left, ``B <= alpha`` on every path. A sampled bound
holds with probability ``1 - beta`` over its draws; with ``T`` sampled bounds on a path,
``P(some target missed) <= E[B] + E[T] beta``. A step whose risk nobody bounded (a state lost,
a planner joined mid-episode) voids the books
(:attr:`~.planner.RecedingHorizonPlanner.history_lost`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import hashlib

from ccoc_ros.bounds import parse_bound
from ccoc_ros.bounds.base import TailBound
from ccoc_ros.bounds.sampled import clopper_pearson_upper
from ccoc_ros.solvers.parts import CompiledScenario
import numpy as np


@dataclass(frozen=True)
class StepRisk:
    """
    The bound booked for one step flown.

    Attributes
    ----------
    risk : float
        Bound on the probability that the step's targets are missed, given the state it is
        flown from, in ``[0, 1]``.
    certificate : str
        What the bound rests on: a tail bound's name (``vp``, ``cantelli``, ``gaussian``) or
        ``sampled`` (Clopper-Pearson on fresh draws, at confidence ``1 - beta``).
    samples : int
        Draws of a sampled bound (0 otherwise).
    violations : int
        Draws that missed a target (sampled bound only).

    """

    risk: float
    certificate: str
    samples: int = 0
    violations: int = 0

    @property
    def sampled(self) -> bool:
        """Tell whether the bound rests on draws (it holds with probability ``1 - beta``)."""
        return self.certificate.split('-')[0] == 'sampled'      # 'sampled-widened' too


@dataclass
class Ledger:
    """
    The books of an episode: what the steps flown booked, and what is booked for the next.

    Attributes
    ----------
    spent : float
        Risk booked by the steps flown so far (``B`` of the closed-loop statement).
    accounted : int
        Steps whose booking has been added to ``spent``.
    booked : dict
        Target step -> the :class:`StepRisk` booked for it, not flown yet.
    history_lost : bool
        A step was flown that the books do not cover (the closed-loop bound is void).
    sampled_steps : int
        Steps flown whose booked bound rests on draws (``T``).
    exceeded_step : int
        First target step whose booking took the books past alpha (0: none).

    """

    spent: float = 0.0
    accounted: int = 0
    booked: dict[int, StepRisk] = field(default_factory=dict)
    history_lost: bool = False
    sampled_steps: int = 0
    exceeded_step: int = 0

    def joined(self, last_step: int, k: int) -> None:
        """
        Note the steps flown without a command of these books before step ``k``.

        Joined mid-episode (``last_step`` -1, e.g. a restarted planner): the steps flown are
        not on the books. A step skipped (a state lost or rejected): its input was not the
        plan's, so the plan's risk no longer bounds it. Either way the history is lost.
        """
        if last_step < 0 and k > 0:
            self.accounted = k
            self.history_lost = True
        elif 0 <= last_step < k - 1:
            self.history_lost = True

    def account(self, k: int, alpha: float) -> None:
        """Add what the steps flown up to ``k`` booked when they were commanded."""
        while self.accounted < k:
            flown = self.accounted + 1            # target step just reached
            booked = self.booked.pop(flown, None)
            if booked is None:                    # flown without a command from here
                self.history_lost = True
            else:
                self.spent += booked.risk
                self.sampled_steps += int(booked.sampled)
                if self.spent > alpha and not self.exceeded_step:
                    self.exceeded_step = flown
            self.accounted += 1

    def book(self, k: int, risk: StepRisk) -> StepRisk:
        """Book ``risk`` for the step commanded at ``k`` (its target ``k + 1``)."""
        self.booked = {k + 1: risk}
        return risk

    def exceeded(self, risk: StepRisk, alpha: float) -> float:
        """Return by how much booking ``risk`` takes the books past ``alpha`` (0: it does not)."""
        return max(0.0, self.spent + risk.risk - alpha)


def _first_step(problem: CompiledScenario, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stack ``u`` as the first input of a plan (zeros after) and pick step 1's rows."""
    sc = problem.scenario
    plan = np.zeros((sc.horizon, sc.m))
    plan[0] = np.asarray(u, dtype=float)
    return plan, problem.moments.step == 1


def tail_step_risk(problem: CompiledScenario, x: np.ndarray, u: np.ndarray,
                   bound: TailBound) -> StepRisk:
    """
    Bound the probability of missing step 1's targets flying ``u`` from ``x``, by a tail bound.

    Each random half-space of step 1 gives ``r(lam_i)`` with ``lam_i = (h_i - E_i) / std_i``
    where ``lam_i >= lam_min`` (the bound holds there), else 1; a deterministic half-space
    gives 0 when met and 1 when missed. The sum (Boole), at most 1.

    Parameters
    ----------
    problem : CompiledScenario
        The compiled problem of the remaining horizon (its step 1 is the step flown).
    x : ndarray, shape (n,)
        State the step is flown from.
    u : ndarray, shape (m,)
        Input flown.
    bound : TailBound
        The tail bound (its model assumptions: VP needs unimodal multipliers).

    Returns
    -------
    StepRisk

    """
    plan, rows = _first_step(problem, u)
    mo = problem.moments
    mean = mo.mean(plan, x)[rows]
    std = mo.std(plan)[rows]
    h = mo.h[rows]
    random = std > 0.0
    risk = np.where(mean > h, 1.0, 0.0)
    lam = (h[random] - mean[random]) / std[random]
    risk[random] = np.where(lam >= bound.lam_min, bound.risk(np.maximum(lam, bound.lam_min)),
                            1.0)
    return StepRisk(float(min(1.0, np.sum(risk))), bound.name)


def sampled_step_risk(problem: CompiledScenario, x: np.ndarray, u: np.ndarray, *,
                      samples: int, confidence: float, seed: int | None) -> StepRisk:
    """
    Bound the same probability by fresh draws of the model: Clopper-Pearson at ``confidence``.

    The draws come from a stream keyed by ``seed``, the state and the input (reproducible, and
    new for every step flown).

    Parameters
    ----------
    problem, x, u
        The step, as in :func:`step_risk`.
    samples : int
        Draws, >= 1.
    confidence : float
        ``1 - beta``, in (0, 1).
    seed : int or None
        Seed of the draws (None: fresh entropy).

    Returns
    -------
    StepRisk

    """
    from ccoc_ros.solvers.sampled.draws import check, model_draws, parts_of
    plan, _ = _first_step(problem, u)
    key = None
    if seed is not None:
        digest = hashlib.blake2b(b'books' + np.ascontiguousarray(np.r_[x, plan[0]],
                                                                 dtype=float).tobytes(),
                                 digest_size=8).digest()
        key = [int(seed), int.from_bytes(digest, 'little')]
    draws = model_draws(problem, np.random.default_rng(key), int(samples), keep=False)
    part = parts_of(problem.scenario.horizon, True)
    c = check(problem, plan, x, draws, part)
    bound = clopper_pearson_upper(int(c.per_part[0]), c.samples, 1.0 - confidence)
    return StepRisk(bound, 'sampled', c.samples, int(c.per_part[0]))


def step_risk(problem: CompiledScenario, x: np.ndarray, u: np.ndarray, method: str, *,
              samples: int, confidence: float, seed: int | None) -> StepRisk:
    """
    Bound a fallback step's risk with the planner's own method (see the module docstring).

    ``sampled`` bounds by fresh draws; a tail bound by its formula.

    Parameters
    ----------
    problem : CompiledScenario
        The compiled problem of the remaining horizon.
    x : ndarray, shape (n,)
        State the step is flown from.
    u : ndarray, shape (m,)
        Input flown.
    method : str
        ``vp``, ``cantelli``, ``gaussian`` or ``sampled``.
    samples, confidence, seed
        The sampled bound's draws (see :func:`sampled_step_risk`).

    Returns
    -------
    StepRisk

    Raises
    ------
    ConfigError
        ``method`` names no registered bound.

    """
    if method == 'sampled':
        return sampled_step_risk(problem, x, u, samples=samples, confidence=confidence,
                                 seed=seed)
    return tail_step_risk(problem, x, u, parse_bound(method, 'method', tail_only=True))
