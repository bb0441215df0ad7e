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

"""Result and certificate records returned by every solver of the package."""

from __future__ import annotations

from dataclasses import dataclass, field
import enum
from typing import Any

import numpy as np


class Status(enum.Enum):
    """Outcome of a solve. Only ``SOLVED`` (and a certified ``ITERATION_LIMIT``) carry a plan."""

    SOLVED = 'solved'
    """A certified plan was found and the method converged."""

    ITERATION_LIMIT = 'iteration_limit'
    """The iteration limit was reached; the best certified plan so far, if any, is attached."""

    INFEASIBLE = 'infeasible'
    """Proven: no plan meets the reformulated constraints for any risk allocation (the program
    with every multiplier at the bound's minimum has no solution), or the method's own program
    (the scenario approach's sampled one) has none. The reason names the proof."""

    NO_CERTIFIED_PLAN = 'no_certified_plan'
    """No certified plan was found, but infeasibility is not proven: ``least_risk`` holds the
    least total risk bound the search reached (above alpha)."""

    NOT_CERTIFIED = 'not_certified'
    """A plan was computed but failed the floating-point certificate."""

    SOLVER_ERROR = 'solver_error'
    """The convex solver failed numerically."""


def _method_names() -> dict[str, str]:
    """Member name -> value: one ACS method per registered tail bound, then the baselines."""
    from ccoc_ros.bounds import names
    return {**{name.upper(): name for name in names()}, 'SCENARIO': 'scenario',
            'UNIFORM': 'uniform'}


# Built from the bound registry, so a new bound is a new method without touching this file.
Method = enum.Enum('Method', _method_names(), module=__name__,  # type: ignore[misc]
                   qualname='Method')
Method.__doc__ = """
Solution method: ACS with a registered tail bound (``VP`` is the paper's VP-ACS, ``CANTELLI``,
``GAUSSIAN``: exact quantile, Gaussian models only), ``SCENARIO`` (scenario approach of Campi,
Garatti and Prandini) or ``UNIFORM`` (one SOCP, risk spread evenly, scenario's bound).
"""
BASELINES = ('scenario', 'uniform')


class Allocation(enum.Enum):
    """Risk-allocation (lambda) step of the alternate convex search."""

    PAPER = 'paper'
    """The authors' slack lambda-step and initialisation (for reproduction)."""

    IMPROVED = 'improved'
    """Risk moved to the binding half-spaces; every iterate stays certified, cost never rises."""

    JOINT = 'joint'
    """The default: a first-order (KKT) point of the joint problem in ``(U, lam)``, reached by
    Newton steps in the reduced space of plans from the ``lam = lam_min`` program (feasibility
    phase first when that plan is not certified); every accepted iterate is certified."""

    REFINED = 'refined'
    """``improved``, then trust-region exchanges of risk between binding half-spaces: a trial
    allocation is kept only if its plan is certified and cheaper (slower, cheaper plans)."""


@dataclass(frozen=True, kw_only=True)
class Certificate:
    """
    Floating-point check of a plan against the reformulated chance constraint.

    Attributes
    ----------
    certified : bool
    reason : str
        Empty when certified, else the first failed condition.
    risk_bound : float
        ``sum_i r(lam_i)`` over half-spaces with non-zero std: an upper bound on the joint
        violation probability (Boole).
    risk : ndarray, shape (M,)
        Risk allocated to each half-space (0 where the std is 0).
    mean, std : ndarray, shape (M,)
        ``E[g_i]`` and ``Std[g_i]`` of the plan.

    """

    certified: bool
    reason: str
    risk_bound: float
    risk: np.ndarray
    mean: np.ndarray
    std: np.ndarray


@dataclass(frozen=True, kw_only=True)
class Solution:
    """
    Result of :func:`ccoc_ros.solve`.

    Attributes
    ----------
    status : Status
    certified : bool
        True when ``inputs`` passed the certificate (chance constraint guaranteed).
    method : Method
    allocation : Allocation or None
    cost : float
        Objective value of ``inputs`` (``inf`` without a plan).
    inputs : ndarray, shape (N, m) or None
        The plan ``u(0) .. u(N-1)``; None unless certified.
    lambdas : ndarray, shape (M,) or None
        Multiplier of each half-space.
    risk_bound : float
        Certified bound on the joint violation probability (``nan`` without a plan).
    risk : ndarray, shape (M,) or None
        Risk allocated to each half-space.
    iterations : int
        ACS rounds after the initial U-step (0 for single-solve methods).
    solve_time_s : float
        Wall time of the whole solve, s.
    reason : str
        Why the solve failed (empty on success).
    alpha : float
        Joint risk level asked for.
    history : tuple of float
        Cost after every U-step.
    extra : dict
        Method-specific figures (e.g. ``samples`` for the scenario approach).
    least_risk : float
        Least total risk bound ``sum_i r(lam_i)`` the search reached (``nan`` where the method
        does not search for it): above ``alpha`` with ``NO_CERTIFIED_PLAN``.
    certificate : str
        What certifies the plan: ``sampled`` (Clopper-Pearson on fresh draws), or empty for
        the method's own (its tail bound: ``vp``, ``cantelli``, ...; ``scenario``).
    lower_bound : float
        A sound lower bound on the global optimum of the joint problem (no certified plan
        costs less: :mod:`ccoc_ros.solvers.proofs.relaxation`); ``nan`` where not asked or not
        known (VP and Cantelli joint solves with box inputs and the quadratic cost have one).
    gap : float
        ``(cost - lower_bound) / cost``: the plan is within this share of the global optimum.

    """

    status: Status
    certified: bool
    method: Method
    allocation: Allocation | None
    cost: float
    inputs: np.ndarray | None
    lambdas: np.ndarray | None
    risk_bound: float
    risk: np.ndarray | None
    iterations: int
    solve_time_s: float
    reason: str = ''
    alpha: float = float('nan')
    history: tuple[float, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)
    least_risk: float = float('nan')
    certificate: str = ''
    lower_bound: float = float('nan')
    gap: float = float('nan')

    @classmethod
    def failure(cls, status: Status, method: Method, reason: str, *, alpha: float,
                solve_time_s: float, allocation: Allocation | None = None, iterations: int = 0,
                history: tuple[float, ...] = (), extra: dict[str, Any] | None = None,
                least_risk: float = float('nan')) -> 'Solution':
        """
        Build the result of a solve that has no certified plan.

        Parameters
        ----------
        status : Status
            Why (not ``SOLVED``).
        method : Method
            Method that was run.
        reason : str
            Human-readable explanation.
        alpha : float
            Joint violation probability allowed.
        solve_time_s : float
            Wall time, s.
        allocation : Allocation, optional
            Lambda-step used, for ACS methods.
        iterations : int
            Rounds run.
        history : tuple of float
            Costs of the plans computed.
        extra : dict, optional
            Method-specific figures.
        least_risk : float
            Least total risk bound reached, if searched for.

        Returns
        -------
        Solution

        """
        return cls(status=status, certified=False, method=method, allocation=allocation,
                   cost=float('inf'), inputs=None, lambdas=None, risk_bound=float('nan'),
                   risk=None, iterations=iterations, solve_time_s=solve_time_s, reason=reason,
                   alpha=alpha, history=tuple(history), extra=dict(extra or {}),
                   least_risk=least_risk)

    @property
    def ok(self) -> bool:
        """Tell whether a certified plan is attached."""
        return self.certified and self.inputs is not None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the ``ccoc solve --json`` object)."""
        return {
            'status': self.status.value,
            'certified': self.certified,
            'method': self.method.value,
            'allocation': None if self.allocation is None else self.allocation.value,
            'cost': None if not np.isfinite(self.cost) else self.cost,
            'inputs': None if self.inputs is None else self.inputs.tolist(),
            'lambdas': None if self.lambdas is None else self.lambdas.tolist(),
            'risk_bound': None if not np.isfinite(self.risk_bound) else self.risk_bound,
            'iterations': self.iterations,
            'solve_time_s': self.solve_time_s,
            'reason': self.reason,
            'least_risk': None if not np.isfinite(self.least_risk) else self.least_risk,
            'lower_bound': None if not np.isfinite(self.lower_bound) else self.lower_bound,
            'gap': None if not np.isfinite(self.gap) else self.gap,
            **{k: v for k, v in self.extra.items() if isinstance(v, (int, float, str, bool))},
            'certificate': self.certificate_name,
        }

    @property
    def certificate_name(self) -> str | None:
        """Name what certifies the plan (``vp``, ``sampled``, ...); None without a plan."""
        if not self.ok:
            return None
        return self.certificate or self.method.value
