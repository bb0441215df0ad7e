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
Receding-horizon planner: re-solve the chance-constrained problem over the remaining horizon.

At step ``k`` (``k`` steps flown) with state ``x(k)`` the planner solves the scenario's tail
from ``k`` targets ``k+1 .. N`` and commands the first input of the plan. This class holds no
ROS code: the planner node wraps exactly :meth:`RecedingHorizonPlanner.make_step`.

Risk across re-plans (``RiskMode.CARRY``, the default): every step flown books a bound on the
probability that its targets are missed *given the state it is flown from*
(:mod:`.books`): a certified re-plan at step ``j`` its step-1 risk ``r_{j+1}``, a fallback
step the bound of the input it flies, evaluated at the current state. The plan made at step
``k`` gets ``alpha - sum_{s <= k} b_s`` for steps ``k+1 .. N``. The closed-loop statement
(Boole across the steps): ``P(some target missed) <= E[B] + E[T] beta`` with ``B`` the books of
a path and ``T`` its sampled bounds (each holding with probability ``1 - beta``); on a path
where every step was certified within the budget left, ``B <= alpha``. A fallback can take
``B`` above ``alpha``: :attr:`PlanStep.books_exceeded` says so, and by how much.
``RiskMode.FRESH`` gives every re-plan the full ``alpha`` (the per-plan guarantee only).
The settings (:class:`PlannerConfig`, :class:`RiskMode`) are declared in :mod:`.settings`.

Every certificate rests on the random model. The planner tests it against each transition it
flew (the state it planned from, the command it sent, the state that came back:
:mod:`.model_check`), across episodes until :meth:`RecedingHorizonPlanner.reset_model_check`;
:attr:`PlanStep.model_check` says what the test says when the plan is made, so that a plan
certified under a rejected model says so next to its certificate.

What a step decided is a :class:`~.plan_step.PlanStep`; the settings and states a planner
accepts are checked by :mod:`.admission` (both re-exported here).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import time
from typing import Any

from ccoc_ros.closed_loop.admission import check_config, StateEnvelope
from ccoc_ros.closed_loop.books import Ledger, step_risk, StepRisk
from ccoc_ros.closed_loop.deadline import DeadlineBook
from ccoc_ros.closed_loop.horizons import Horizons
from ccoc_ros.closed_loop.model_check import CheckStatus, ModelCheck, Verdict
from ccoc_ros.closed_loop.observed_law import plan_under_point, solve_widened_plan
from ccoc_ros.closed_loop.plan_step import Fallback, PlanStep
from ccoc_ros.closed_loop.settings import CheckMode, OnRejected, PlannerConfig, RiskMode
from ccoc_ros.closed_loop.widen import Estimate
from ccoc_ros.errors import CcocError, ConfigError
from ccoc_ros.model.problem import Scenario
from ccoc_ros.solvers.compiled import CompiledProblem
from ccoc_ros.solvers.result import Solution
from ccoc_ros.solvers.sampled.search import SearchHint
from ccoc_ros.validation import integer
import numpy as np

__all__ = ['check_config', 'Fallback', 'PlannerConfig', 'PlanStep', 'RecedingHorizonPlanner',
           'StateEnvelope']

#: ``spawn_key`` head of an episode's stream of ``sample_seed`` (``RecedingHorizonPlanner.reset``).
SAMPLED_STREAM = 0x5A5D


@dataclass
class _Active:
    """The certified plan whose inputs are being flown."""

    start: int                  # step it was computed at
    inputs: np.ndarray          # (N - start, m)
    risk_by_step: np.ndarray    # (N - start,) risk given to the targets of steps start+1 ..


@dataclass
class _State:
    books: Ledger = field(default_factory=Ledger)    # the episode's risk accounting
    active: _Active | None = None
    last_step: int = -1
    last_x: np.ndarray | None = None            # state of ``last_step`` (the model check's)
    last_command: np.ndarray | None = None      # the command sent from it
    hint: SearchHint | None = None      # where the episode's last sampled search ended


#: The settings of the model check (a change of one of them starts it anew).
_CHECK_SETTINGS = ('model_check', 'model_check_rate', 'model_check_window',
                   'model_check_tolerance', 'on_model_rejected')


class RecedingHorizonPlanner:
    """
    Shrinking-horizon MPC around VP-ACS (or another ACS bound).

    Parameters
    ----------
    scenario : Scenario
        The full-horizon problem; steps are counted from its start.
    config : PlannerConfig
    precompile : bool
        Compile the U-step of every remaining horizon now (start-up), not on the first state.
    draws : ndarray, shape (S, N, p), optional
        Recorded multipliers of the whole horizon for the ``sampled`` method (default: draws
        of the scenario's model). Each re-plan gets rows no other re-plan of the episode
        sees (``S // N`` of them: the plan at step ``k`` rows ``k S/N .. (k+1) S/N``, their
        steps ``k ..``), so that no certificate rests on draws an earlier choice depended
        on; too few to certify the first plan is refused, naming how many the episode needs.
    warm_start : bool
        Pass the last certified plan, shifted to the step planned for, as the solver's start
        (the joint allocation uses it; the plan is certified by the solver all the same).
    seed : int
        Seed of the draws that bound a fallback step of the sampled method (:mod:`.books`);
        :func:`~.episode.fly_episode` sets one per episode (:meth:`reset`).

    """

    def __init__(self, scenario: Scenario, config: PlannerConfig | None = None, *,
                 precompile: bool = True, draws: np.ndarray | None = None,
                 warm_start: bool = True, seed: int = 0) -> None:
        self.scenario = scenario
        self.seed = integer(seed, 'seed', low=0)
        self.warm_start = warm_start
        self.config = config or PlannerConfig()
        #: Seed of the sampled method's draws: ``sample_seed``, or the episode's stream of it.
        self.sample_seed = self.config.sample_seed
        self.alpha = scenario.alpha if self.config.alpha is None else float(self.config.alpha)
        self._check(self.config, self.alpha)
        #: The problems of every remaining horizon (:mod:`.horizons`).
        self.horizons = Horizons(scenario, draws)
        self.horizons.check_draws(self.config, self.alpha)
        self._state = _State()
        self._episode_start = 0
        #: Deadline misses of the re-plans since the planner was made (:mod:`.deadline`).
        self.deadline = DeadlineBook(self.config.solve_deadline)
        #: The sequential test of the random model (:mod:`.model_check`).
        self.model_check = self._check_of(self.config)
        if precompile:
            self.warm_up()

    def _check_of(self, config: PlannerConfig) -> ModelCheck:
        return ModelCheck(self.scenario, config.model_check_rate, config.model_check_window,
                          config.model_check_tolerance, config.model_check is CheckMode.ON,
                          history=config.on_model_rejected is OnRejected.WIDEN)

    def reconfigure(self, config: PlannerConfig) -> None:
        """
        Switch to new settings mid-episode, keeping the risk accounting and compiled problems.

        A change of a model-check setting starts the check anew (its evidence is forgotten).

        Parameters
        ----------
        config : PlannerConfig
            New settings; checked against the scenario first (nothing changes on error).

        Raises
        ------
        ConfigError
            The settings do not fit the scenario (e.g. VP with alpha >= 1/6).

        """
        alpha = self.scenario.alpha if config.alpha is None else float(config.alpha)
        self._check(config, alpha)
        if any(getattr(self.config, name) != getattr(config, name) for name in _CHECK_SETTINGS):
            self.model_check = self._check_of(config)     # new settings: the test starts anew
        self.config, self.alpha = config, alpha
        self.deadline.deadline = config.solve_deadline   # the counts so far are kept

    def _check(self, config: PlannerConfig, alpha: float) -> None:
        check_config(self.scenario, config, alpha)

    def _problem(self, k: int) -> CompiledProblem:
        return self.horizons.problem(k)

    def warm_up(self) -> None:
        """Compile and solve every remaining-horizon problem once (start-up, not first state)."""
        self.horizons.warm_up(self.config, self.alpha, self.sample_seed)

    def _options(self, k: int, *, bound: bool = True) -> dict[str, Any]:
        return self.horizons.options(k, self.config, self.sample_seed, bound=bound)

    def draws_for(self, k: int) -> np.ndarray | None:
        """Give the recorded draws of the re-plan at step ``k`` (:meth:`.Horizons.draws_for`)."""
        return self.horizons.draws_for(k)

    @property
    def horizon(self) -> int:
        """Count the steps (N)."""
        return self.scenario.horizon

    @property
    def risk_spent(self) -> float:
        """Risk given by earlier plans to the steps flown so far."""
        return self._state.books.spent

    @property
    def history_lost(self) -> bool:
        """Tell whether a step was flown that the books do not cover (closed-loop bound void)."""
        return self._state.books.history_lost

    @property
    def sampled_steps(self) -> int:
        """Count the steps flown whose booked bound rests on draws (``T`` of the statement)."""
        return self._state.books.sampled_steps

    @property
    def books_exceeded_step(self) -> int:
        """Give the first target step whose booking took the books past alpha (0: none)."""
        return self._state.books.exceeded_step

    def reset(self, seed: int | None = None) -> None:
        """
        Forget the episode (risk spent, last certified plan).

        The deadline counts and the model check's evidence stay (:meth:`reset_model_check`
        forgets the latter).

        Parameters
        ----------
        seed : int, optional
            The episode's own seed (:func:`~.episode.fly_episode` passes one per episode of
            a campaign): it seeds the draws that bound a fallback step, and the sampled
            method's calibration and validation draws become a stream of it and of
            ``sample_seed``, so that no two episodes share a draw. None keeps the seeds (a
            node's run: ``sample_seed`` alone).

        """
        self._state = _State()
        #: The check's transitions before this episode (rows to certify on come from them).
        self._episode_start = self.model_check.steps
        if seed is not None:
            self.seed = integer(seed, 'seed', low=0)
            words = np.random.SeedSequence(self.config.sample_seed,
                                           spawn_key=(SAMPLED_STREAM, self.seed))
            self.sample_seed = int.from_bytes(words.generate_state(2).tobytes(), 'little')

    def observe(self, k: int, x: np.ndarray) -> CheckStatus:
        """
        Test the transition into state ``x`` of step ``k`` against the model (once).

        :meth:`make_step` calls it; call it for a state no plan is made from (the last one of
        an episode, step ``N``). Only a transition from the last state planned from, by the
        command sent from it, is tested.

        Parameters
        ----------
        k : int
            Step of ``x``, ``1 <= k <= N``.
        x : ndarray, shape (n,)
            The state seen at step ``k``.

        Returns
        -------
        CheckStatus

        """
        st = self._state
        if st.last_step == k - 1 and st.last_command is not None and st.last_x is not None:
            command, st.last_command = st.last_command, None     # each transition once
            return self.model_check.observe(k - 1, st.last_x, command, x)
        return self.model_check.status()

    def reset_model_check(self) -> None:
        """Forget the model check's evidence (a node's ``~/reset``; episodes keep it)."""
        self.model_check.reset()
        self._episode_start = 0             # no transition of the check's is before this one

    def close_books(self, k: int) -> None:
        """
        Book the steps flown up to ``k`` (the end of an episode: ``k = N``).

        ``risk_spent`` then holds the last step's booking too.

        Parameters
        ----------
        k : int
            Steps flown, ``0 <= k <= N``.

        """
        self._state.books.account(integer(k, 'step', low=0), self.alpha)

    def _book(self, k: int, x: np.ndarray, command: np.ndarray,
              risk: StepRisk | None = None) -> StepRisk:
        """Book the step commanded at ``k`` (its bound at ``x``, unless a plan gave it)."""
        if risk is None:
            cfg = self.config
            risk = step_risk(self._problem(k), x, command, cfg.method.value,
                             samples=cfg.samples, confidence=cfg.confidence,
                             seed=self.seed + k)
        return self._state.books.book(k, risk)

    def _exceeded(self, risk: StepRisk) -> float:
        return self._state.books.exceeded(risk, self.alpha)

    def _shifted(self, k: int) -> np.ndarray | None:
        """Return the last certified plan's inputs from step ``k`` on, the warm start (or None)."""
        active = self._state.active
        if not self.warm_start or active is None or not 0 < k - active.start:
            return None
        rest = active.inputs[k - active.start:]
        return rest if rest.shape[0] == self.horizon - k else None

    def make_step(self, k: int, x: np.ndarray) -> PlanStep:
        """
        Plan from state ``x`` at step ``k`` and return the command.

        A state of an earlier step than the last one (or of step 0 again) starts a new
        episode: the books are reset as by :meth:`reset`.

        Parameters
        ----------
        k : int
            Steps flown so far, ``0 <= k < N``.
        x : ndarray, shape (n,)
            Current state (m, m/s for CWH).

        Returns
        -------
        PlanStep
            Never raises for a bad solve: failures fall back to the last certified plan, or to
            zero input, and say why.

        Raises
        ------
        ConfigError
            ``k`` outside the horizon or ``x`` of the wrong size or not finite.

        """
        k = integer(k, 'step', low=0)
        if k >= self.horizon:
            raise ConfigError('step', f'expected 0 <= step < {self.horizon}, got {k!r}')
        x = np.asarray(x, dtype=float)
        if x.shape != (self.scenario.n,) or not np.all(np.isfinite(x)):
            raise ConfigError('state', f'expected {self.scenario.n} finite numbers')
        if k < self._state.last_step or (k == 0 and self._state.last_step >= 0):
            self.reset()            # a state of an earlier step: a new episode, new books
        st = self._state
        st.books.joined(st.last_step, k)          # a join mid-episode, a step skipped
        checked = self.observe(k, x)
        st.books.account(k, self.alpha)
        st.last_step, st.last_x, st.last_command = k, x.copy(), None
        budget = (self.alpha - st.books.spent if self.config.risk_mode is RiskMode.CARRY
                  else self.alpha)
        return _Replan(self, k, x, budget, checked).step()


class _Replan:
    """
    One re-plan of :meth:`RecedingHorizonPlanner.make_step`: the plan flown from ``x`` at ``k``.

    A method object: the decision's working values (step, state, budget, the model check's
    status, the solve's start) are its fields; it solves, books and commands through its
    planner. The plan is the scenario's (under the widened model or the estimate when the
    check rejected the model and the settings say ``widen``), else the last certified plan's
    rest, else zero input.
    """

    def __init__(self, planner: RecedingHorizonPlanner, k: int, x: np.ndarray, budget: float,
                 checked: CheckStatus) -> None:
        self.planner, self.k, self.x, self.budget, self.checked = planner, k, x, budget, checked
        self.tail = planner.horizons.tails[k]
        self.start = time.perf_counter()

    def step(self) -> PlanStep:
        """Solve, then fly the certified plan or a fallback; never raises for a bad solve."""
        p, k, x, budget, checked = self.planner, self.k, self.x, self.budget, self.checked
        st, tail = p._state, self.tail
        sol: Solution | None = None
        reason = ''
        problem, planned, est, unwidened, note = p._problem(k), tail, None, '', ''
        try:
            if budget <= 0.0:
                raise ConfigError('alpha', f'risk budget exhausted ({budget:.3g} left)')
            if (p.config.on_model_rejected is OnRejected.WIDEN
                    and checked.verdict is Verdict.REJECTED):
                found = p.model_check.estimate(
                    p.config.widen_delta,
                    parity=0 if p.config.method.value == 'sampled' else None)
                if isinstance(found, str):
                    unwidened = f'not widened ({found}): planned under the rejected model'
                else:
                    sol, problem, planned, note = self._widened(found)
                    est = found
                    if not sol.ok:
                        guess = self._estimate(found, sol)
                        if guess is not None:
                            return guess
                        unwidened = (f'not widened (no plan under the widened model nor its '
                                     f'estimate: {sol.reason or sol.status.value}; '
                                     f'{found.describe()}): planned under the rejected model')
                        sol, problem, planned, est = None, p._problem(k), tail, None
            if sol is None:
                sol = problem.solve(
                    **p._options(k), x0=x, alpha=budget,
                    max_iterations=p.config.max_iterations,
                    time_limit=p.config.time_limit, start=p._shifted(k),
                    search_hint=st.hint)
                st.hint = SearchHint.of(sol) or st.hint
            reason = sol.reason
        except CcocError as exc:   # e.g. a budget the bound cannot certify
            reason = str(exc)
        elapsed = time.perf_counter() - self.start
        p.deadline.record(elapsed)
        if sol is not None and sol.ok and sol.inputs is not None:
            return self._certified(sol, problem, planned, est, unwidened, note, elapsed)
        if sol is not None and not reason:
            reason = sol.status.value
        return self._fallback(sol, reason, elapsed)

    def _certified(self, sol: Solution, problem: CompiledProblem, planned: Scenario,
                   est: Estimate | None, unwidened: str, note: str, elapsed: float) -> PlanStep:
        """Fly the first input of a certified plan, booking its step-1 risk."""
        p, k, x, st = self.planner, self.k, self.x, self.planner._state
        assert sol.inputs is not None
        plan = sol.inputs
        risk_by_step = np.bincount(problem.moments.step - 1, weights=sol.risk,
                                   minlength=self.tail.horizon)
        st.active = _Active(k, plan, risk_by_step)
        command = p.scenario.inputs.project(plan[0])
        name = sol.certificate_name or p.config.method.value
        first = float(risk_by_step[0])
        on_rows = sol.extra.get('draws_from') == 'data'      # not on the estimate's bounds
        if est is not None:       # the estimate's bounds fail with probability delta
            name, first = f'{name}-widened', first + (0.0 if on_rows else est.delta)
        return self._fly(command, Fallback.NONE, sol, plan, planned.mean_trajectory(plan, x),
                         elapsed, '', StepRisk(first, name),
                         planned_risk=sol.risk_bound + (0.0 if est is None or on_rows
                                                        else est.delta),
                         widened=(unwidened if est is None else note if on_rows else
                                  '; '.join(filter(None, (est.describe(), note)))))

    def _fallback(self, sol: Solution | None, reason: str, elapsed: float) -> PlanStep:
        """Fly the last certified plan's rest, else zero input, booking the bound at ``x``."""
        p, k, x, st = self.planner, self.k, self.x, self.planner._state
        if st.active is not None and k - st.active.start < st.active.inputs.shape[0]:
            rest: np.ndarray | None = st.active.inputs[k - st.active.start:]
            assert rest is not None
            command, fallback = p.scenario.inputs.project(rest[0]), Fallback.PREVIOUS_PLAN
            path = self.tail.mean_trajectory(rest, x)
        else:
            st.active = None
            rest, path, fallback = None, None, Fallback.ZERO
            command = p.scenario.inputs.project(np.zeros(p.scenario.m))
        return self._fly(command, fallback, sol, rest, path, elapsed, reason)

    def _widened(self, est: Estimate) -> tuple[Solution, CompiledProblem, Scenario, str]:
        """Plan under the observed law (:func:`.observed_law.solve_widened_plan`)."""
        p, k, x = self.planner, self.k, self.x
        active, mc = p._state.active, p.model_check
        rest = (None if active is None or k - active.start >= active.inputs.shape[0]
                else active.inputs[k - active.start:])
        return solve_widened_plan(
            p.config, self.tail, est, rest,
            lambda level: p._problem(k).solve(
                **{**p._options(k, bound=False), 'method': 'vp'}, x0=x, alpha=level),
            lambda: mc.observed(mc.rejected_after + 1, p._episode_start, 1, when=True),
            k, x, self.budget, p.sample_seed)

    def _estimate(self, est: Estimate, failed: Solution) -> PlanStep | None:
        """
        Plan under the estimate's point values when no widened plan is certified.

        :func:`.observed_law.plan_under_point`: the command of a world that is the estimate,
        certifying nothing (:attr:`Fallback.ESTIMATE`; it books what a fallback books). None
        when even that has no plan (the caller then plans under the rejected model).
        """
        p, x = self.planner, self.x
        found = plan_under_point(p.config, self.tail, est, x, self.budget)
        if found is None:
            return None
        sol, point = found
        assert sol.inputs is not None
        elapsed = time.perf_counter() - self.start
        p.deadline.record(elapsed)
        why = ('no plan certified under the widened model '
               f'({failed.reason or failed.status.value}); planned under the estimate without '
               'its margin, certifying nothing')
        return self._fly(p.scenario.inputs.project(sol.inputs[0]), Fallback.ESTIMATE, sol,
                         sol.inputs, point.mean_trajectory(sol.inputs, x), elapsed, why,
                         widened=est.describe())

    def _fly(self, command: np.ndarray, fallback: Fallback, sol: Solution | None,
             plan: np.ndarray | None, path: np.ndarray | None, elapsed: float, reason: str,
             risk: StepRisk | None = None, *, planned_risk: float | None = None,
             widened: str = '') -> PlanStep:
        """
        Book and command ``command`` (the plan's step-1 risk, else its bound at ``x``).

        The step's record: its risk planned is ``planned_risk`` (default: what was booked).
        """
        p = self.planner
        booked = p._book(self.k, self.x, command, risk)
        p._state.last_command = command
        return PlanStep(self.k, command, fallback, sol, plan, path, self.budget,
                        p._state.books.spent,
                        booked.risk if planned_risk is None else planned_risk, elapsed, reason,
                        risk_booked=booked.risk, certificate=booked.certificate,
                        books_exceeded=p._exceeded(booked), model_check=self.checked,
                        widened=widened)
