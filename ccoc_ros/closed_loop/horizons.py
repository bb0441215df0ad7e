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
The problems a receding horizon solves: the scenario's tail from every step, compiled once each.

:class:`Horizons` compiles the tail from step ``k`` on first use, gives the solve options of
the planner's settings for the plan made at ``k`` (with the recorded draws of that re-plan, rows
no other re-plan of the episode sees) and solves every tail once at start-up, so that the first
state's plan does not pay for the compilation. The planner (:mod:`.planner`) owns one.
"""

from __future__ import annotations

from typing import Any

from ccoc_ros.closed_loop.settings import LowerBoundMode, PlannerConfig, RiskMode
from ccoc_ros.errors import CcocError
from ccoc_ros.model.problem import Scenario
from ccoc_ros.solvers.compiled import compile_problem, CompiledProblem
from ccoc_ros.solvers.sampled.search import check_episode_draws, replan_draws
import numpy as np


class Horizons:
    """
    Every remaining horizon of a scenario, compiled on first use.

    Parameters
    ----------
    scenario : Scenario
        The full-horizon problem.
    draws : ndarray, shape (S, N, p), optional
        Recorded multipliers of the whole horizon (the ``sampled`` method's draws).

    """

    def __init__(self, scenario: Scenario, draws: np.ndarray | None = None) -> None:
        self.scenario = scenario
        self.draws = None if draws is None else np.asarray(draws, dtype=float)
        #: The scenario's tail from each step ``k`` (targets ``k+1 .. N``).
        self.tails = [scenario.tail(k) for k in range(scenario.horizon)]
        self._problems: list[CompiledProblem | None] = [None] * scenario.horizon

    def problem(self, k: int) -> CompiledProblem:
        """Return the compiled problem of the remaining horizon from step ``k``."""
        problem = self._problems[k]
        if problem is None:
            problem = self._problems[k] = compile_problem(self.tails[k])
        return problem

    def draws_for(self, k: int) -> np.ndarray | None:
        """
        Give the recorded draws of the re-plan at step ``k``: rows no other re-plan sees.

        Parameters
        ----------
        k : int
            Step planned for, ``0 <= k < N``.

        Returns
        -------
        ndarray, shape (S // N, N - k, p), or None without recorded draws

        """
        return (None if self.draws is None
                else replan_draws(self.draws, self.scenario.horizon, k))

    def check_draws(self, cfg: PlannerConfig, alpha: float) -> None:
        """Refuse recorded draws too few to certify the first plan once shared out."""
        if self.draws is not None and cfg.method.value == 'sampled':
            check_episode_draws(self.draws, self.scenario.horizon, alpha, cfg.confidence,
                                2 if cfg.risk_mode is RiskMode.CARRY else 1)

    def options(self, k: int, cfg: PlannerConfig, seed: int, *,
                bound: bool = True) -> dict[str, Any]:
        """
        Return the solve options of the settings for the plan made at step ``k``.

        Parameters
        ----------
        k : int
            Step planned for.
        cfg : PlannerConfig
            The planner's settings.
        seed : int
            Seed of the sampled method's draws (the episode's).
        bound : bool
            The lower bound as the settings ask (False: none).

        Returns
        -------
        dict
            Keyword arguments of :meth:`CompiledProblem.solve`.

        """
        return {'method': cfg.method, 'allocation': cfg.allocation,
                'confidence': cfg.confidence, 'samples': cfg.samples, 'seed': seed,
                'calibration_seed': cfg.sample_seed, 'draws': self.draws_for(k),
                'split_first': cfg.risk_mode is RiskMode.CARRY,
                'lower_bound': bound and (cfg.lower_bound is LowerBoundMode.EVERY
                                          or (cfg.lower_bound is LowerBoundMode.FIRST
                                              and k == 0))}

    def warm_up(self, cfg: PlannerConfig, alpha: float, seed: int) -> None:
        """
        Compile every remaining-horizon problem and solve each once (start-up).

        The solves start from the mean trajectory of the first plan; their answers are
        discarded.

        Parameters
        ----------
        cfg : PlannerConfig
            The planner's settings.
        alpha : float
            Joint violation probability of the plans.
        seed : int
            Seed of the sampled method's draws.

        """
        sc = self.scenario
        first = self.problem(0).solve(**self.options(0, cfg, seed, bound=False), alpha=alpha)
        path = (sc.mean_trajectory(first.inputs) if first.ok and first.inputs is not None
                else np.repeat(sc.x0[None], sc.horizon + 1, axis=0))
        for k in range(1, sc.horizon):
            try:
                self.problem(k).solve(**self.options(k, cfg, seed, bound=False), x0=path[k],
                                      alpha=alpha)
            except CcocError:
                pass
