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
The compiled problem: moment maps and U-step of a scenario built once, re-solved many times.

``problem = compile_problem(scenario)`` then ``problem.solve(x0=..., alpha=...)``, as
python-control's ``OptimalControlProblem``. What the compilation depends on (dynamics, random
model, targets, input set, cost) is the scenario's
:meth:`~ccoc_ros.model.problem.Scenario.fingerprint`; scenarios that share it share the
compiled parts through a :class:`ProblemCache`, while their own settings (initial state, alpha,
bound, ACS options) stay theirs. Answers are never cached.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Callable

from ccoc_ros.bounds import parse_bound
from ccoc_ros.bounds.base import TailBound
from ccoc_ros.errors import ConfigError
from ccoc_ros.model.problem import Cost, InputSetKind, Scenario
from ccoc_ros.solvers.joint.default import honest, reduced_risk, solve_allocation
from ccoc_ros.solvers.paper.acs import acs_settings, AcsSettings
from ccoc_ros.solvers.paper.scenario_approach import solve_scenario
from ccoc_ros.solvers.paper.uniform import solve_uniform
from ccoc_ros.solvers.parts import CompiledParts, CompiledScenario
from ccoc_ros.solvers.proofs.relaxation import with_lower_bound
from ccoc_ros.solvers.result import Allocation, Method, Solution
from ccoc_ros.solvers.sampled.search import SearchHint, solve_sampled
from ccoc_ros.validation import finite_number, integer, parse_enum
import numpy as np


class ProblemCache:
    """
    Least-recently-used store of compiled parts, keyed by scenario fingerprint.

    Parameters
    ----------
    size : int
        Most compiled problems kept.

    """

    def __init__(self, size: int = 64) -> None:
        self.size = integer(size, 'size', low=1)
        self._parts: OrderedDict[str, CompiledParts] = OrderedDict()

    def parts(self, scenario: Scenario) -> CompiledParts:
        """Return :meth:`CompiledParts.build` of a scenario, built on first use and then kept."""
        key = scenario.fingerprint()
        parts = self._parts.get(key)
        if parts is None:
            parts = CompiledParts.build(scenario)
            self._parts[key] = parts
            if len(self._parts) > self.size:
                self._parts.popitem(last=False)
        else:
            self._parts.move_to_end(key)
        return parts

    def clear(self) -> None:
        """Forget every compiled problem."""
        self._parts.clear()

    def __len__(self) -> int:
        """Count the compiled problems kept."""
        return len(self._parts)


#: The cache :func:`compile_problem` and :func:`ccoc_ros.solve` use unless given another.
DEFAULT_CACHE = ProblemCache()


class CompiledProblem(CompiledScenario):
    """
    A scenario with its compiled moment maps and U-step: solve it for any state and alpha.

    Parameters
    ----------
    scenario : Scenario
        The problem; its initial state, alpha, bound and ACS options are the defaults of
        :meth:`solve`.
    parts : CompiledParts, optional
        Compiled parts of a scenario of the same fingerprint (default: compile now).

    """

    def solve(self, *, method: str | Method = 'vp',
              allocation: str | Allocation = Allocation.JOINT,
              x0: np.ndarray | None = None, alpha: float | None = None, seed: int | None = 0,
              max_iterations: int | None = None, time_limit: float | None = None,
              confidence: float = 1.0 - 1e-6, samples: int = 20_000,
              draws: np.ndarray | None = None, split_first: bool = False,
              start: np.ndarray | None = None, lower_bound: bool = False,
              lower_bound_time: float | None = None,
              calibration_seed: int | None = None,
              search_hint: SearchHint | None = None) -> Solution:
        """
        Solve the chance-constrained problem.

        Parameters
        ----------
        method : str or Method
            A registered tail bound (``vp``: the paper's VP-ACS, ``cantelli``, ``gaussian``),
            ``scenario`` (scenario approach) or ``uniform`` (one SOCP with the risk spread
            evenly, with the scenario's bound).
        allocation : str or Allocation
            Lambda-step strategy: ``joint`` (default: a KKT point of the joint problem),
            ``improved``, ``paper`` (the authors', for reproduction) or ``refined``.
        x0 : ndarray, shape (n,), optional
            Initial state overriding the scenario's.
        alpha : float, optional
            Joint violation level overriding the scenario's.
        seed : int or None
            Sample seed of the scenario approach and of the sampled method's draws.
        max_iterations : int, optional
            ACS iteration limit overriding the scenario's.
        time_limit : float, optional
            ACS wall-time budget, s (the best certified plan so far is returned when it runs
            out).
        confidence : float
            ``sampled``: confidence ``1 - beta`` of the certificate.
        samples : int
            ``sampled``: fresh validation draws of the model per solve.
        draws : ndarray, shape (S, N, p), optional
            ``sampled``: recorded multipliers used instead of the model.
        split_first : bool
            ``sampled``: certify step 1 apart from the rest (a receding horizon that carries
            its risk books).
        start : ndarray, shape (N, m), optional
            Joint allocation of a tail bound: a start plan (a receding horizon passes its last
            certified plan, shifted by one step). When the feasibility phase certifies it, the
            lam_min program and the cold start are skipped; the plan returned is certified by
            the same checks. ``sampled`` starts its VP comparison solve from it. Other methods
            ignore it; a wrong shape is a cold start.
        lower_bound : bool
            VP and Cantelli joint solves (box inputs, quadratic cost): also bound the global
            optimum from below (``Solution.lower_bound`` and ``gap``, a convex relaxation:
            :mod:`ccoc_ros.solvers.proofs.relaxation`; about 25-45 ms on the paper cases, not
            in ``solve_time_s``). Other methods ignore it.
        lower_bound_time : float, optional
            Time box of the bound's steps, s (``extra['lower_bound_stopped']`` says when
            it ended it early; the bound is then looser, still sound). None: no box.
        calibration_seed : int, optional
            ``sampled``: seed of the calibration draws that choose the plan, when they should
            not follow ``seed`` (a campaign's episodes share one calibration per compiled
            problem, each with validation draws of its own). Default: ``seed``.
        search_hint : SearchHint, optional
            ``sampled``: where an earlier search ended (a receding horizon passes its last
            re-plan's, :meth:`SearchHint.of`), the first level tried.

        Returns
        -------
        Solution
            ``status``, ``certified``, ``cost``, ``inputs`` (N x m), ``lambdas``,
            ``risk_bound``, ``iterations``, ``solve_time_s``, ``certificate``.

        Raises
        ------
        ConfigError
            On a bad argument, naming it.

        """
        sc = self.scenario
        chosen = parse_enum(Method, method, 'method')
        req = SolveRequest(
            allocation=parse_enum(Allocation, allocation, 'allocation'),
            x0=sc.x0 if x0 is None else self.initial_state(x0),
            alpha=sc.alpha if alpha is None else finite_number(alpha, 'alpha'), seed=seed,
            max_iterations=max_iterations, time_limit=time_limit,
            confidence=finite_number(confidence, 'confidence'),
            samples=integer(samples, 'samples', low=1), draws=draws, split_first=split_first)
        baseline = _BASELINES.get(chosen.value)
        if baseline is not None:
            return baseline(self, req)
        bound = parse_bound(chosen.value, 'method')
        self._check_model(bound)
        if bound.sample_certified:
            if calibration_seed is not None:
                calibration_seed = integer(calibration_seed, 'calibration_seed', low=0)
            if search_hint is not None and not isinstance(search_hint, SearchHint):
                raise ConfigError('search_hint', f'expected a SearchHint (or None), got '
                                  f'{type(search_hint).__name__}')
            return solve_sampled(self, x0=req.x0, alpha=req.alpha, allocation=req.allocation,
                                 confidence=req.confidence, samples=req.samples, seed=req.seed,
                                 draws=req.draws, split_first=req.split_first,
                                 max_iterations=req.max_iterations, time_limit=req.time_limit,
                                 start=start, calibration_seed=calibration_seed,
                                 hint=search_hint)
        sol = self.solve_acs(bound=bound, allocation=req.allocation, x0=req.x0,
                             alpha=req.alpha, max_iterations=req.max_iterations,
                             time_limit=req.time_limit, start=start)
        if not lower_bound:
            return sol
        box = None if lower_bound_time is None else finite_number(
            lower_bound_time, 'lower_bound_time', low=0.0, strict_low=True)
        return with_lower_bound(self, sol, bound, req.x0, req.alpha, box)

    def _check_model(self, bound: TailBound) -> None:
        """Refuse a bound that needs a Gaussian model on another model."""
        if bound.gaussian_only and not self.scenario.model.gaussian:
            raise ConfigError('method', f'the {bound.name} bound needs a Gaussian model (normal '
                              'multipliers or the covariance form); use vp or cantelli')

    def solve_acs(self, *, bound: str | TailBound, allocation: str | Allocation,
                  x0: np.ndarray | None = None, alpha: float | None = None,
                  max_iterations: int | None = None, tolerance: float | None = None,
                  cost_tolerance: float | None = None,
                  time_limit: float | None = None,
                  start: np.ndarray | None = None) -> Solution:
        """
        Run alternate convex search with a tail bound.

        Parameters
        ----------
        bound : str or TailBound
            Tail bound turning a std into a risk.
        allocation : str or Allocation
            Lambda-step strategy.
        x0 : ndarray, shape (n,), optional
            Initial state (default: the scenario's).
        alpha : float, optional
            Joint risk level (default: the scenario's); checked against the bound's domain.
        max_iterations : int, optional
            Override the scenario's ``acs.max_iterations``.
        tolerance : float, optional
            Override the scenario's ``acs.tolerance``.
        cost_tolerance : float, optional
            Override the scenario's ``acs.cost_tolerance``.
        time_limit : float, optional
            Wall-time budget, s: no new round starts after it.
        start : ndarray, shape (N, m), optional
            Start plan of the joint allocation (see :meth:`solve`).

        Returns
        -------
        Solution

        """
        settings = acs_settings(
            self, parse_bound(bound, 'bound', tail_only=True),
            parse_enum(Allocation, allocation, 'allocation'),
            x0=x0, alpha=alpha, max_iterations=max_iterations, tolerance=tolerance,
            cost_tolerance=cost_tolerance, time_limit=time_limit, start=start)
        return solve_allocation(self, settings)


@dataclass(frozen=True)
class SolveRequest:
    """
    The checked options of one :meth:`CompiledProblem.solve` (see its parameters).

    Attributes
    ----------
    allocation : Allocation
    x0 : ndarray, shape (n,)
    alpha : float
    seed : int or None
    max_iterations : int or None
    time_limit : float or None
    confidence : float
    samples : int
    draws : ndarray or None
    split_first : bool

    """

    allocation: Allocation
    x0: np.ndarray
    alpha: float
    seed: int | None
    max_iterations: int | None
    time_limit: float | None
    confidence: float
    samples: int
    draws: np.ndarray | None
    split_first: bool


def _scenario_approach(problem: CompiledProblem, req: SolveRequest) -> Solution:
    """Scenario approach of Campi, Garatti and Prandini (a sampled program)."""
    return solve_scenario(problem.scenario, problem.moments, x0=req.x0, alpha=req.alpha,
                          seed=req.seed)


def _uniform(problem: CompiledProblem, req: SolveRequest) -> Solution:
    """One SOCP with the risk spread evenly, with the scenario's bound."""
    bound = problem.scenario.bound
    problem._check_model(bound)
    settings = AcsSettings(bound=bound, allocation=Allocation.JOINT, x0=req.x0, alpha=req.alpha,
                           max_iterations=1, tolerance=0.0, cost_tolerance=0.0)
    return honest(problem, settings, solve_uniform(problem, bound, req.x0, req.alpha))


#: The methods that are not a registered bound (:data:`~ccoc_ros.solvers.result.BASELINES`),
#: by name: one lookup in :meth:`CompiledProblem.solve`, no ``if name ==`` chain.
_BASELINES: dict[str, Callable[[CompiledProblem, SolveRequest], Solution]] = {
    'scenario': _scenario_approach,
    'uniform': _uniform,
}


def compile_problem(scenario: Scenario, *, cache: ProblemCache | None = DEFAULT_CACHE,
                    ) -> CompiledProblem:
    """
    Compile a scenario, reusing the compiled parts of an earlier scenario of the same structure.

    Parameters
    ----------
    scenario : Scenario
        The problem.
    cache : ProblemCache or None
        Where compiled parts are kept (default: the package's); None compiles afresh.

    Returns
    -------
    CompiledProblem

    """
    parts = CompiledParts.build(scenario) if cache is None else cache.parts(scenario)
    problem = CompiledProblem(scenario, parts)
    if scenario.inputs.kind is InputSetKind.BOX and scenario.cost is Cost.QUADRATIC:
        reduced_risk(problem)    # the default solve's data and compiled phases, not in a plan
    return problem
