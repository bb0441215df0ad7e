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
from ccoc_ros.closed_loop.books import step_risk, StepRisk
from ccoc_ros.closed_loop.deadline import DeadlineBook
from ccoc_ros.closed_loop.model_check import CheckStatus, ModelCheck, Verdict
from ccoc_ros.closed_loop.plan_step import Fallback, PlanStep
from ccoc_ros.closed_loop.settings import (
    CheckMode, LowerBoundMode, OnRejected, PlannerConfig, RiskMode)
from ccoc_ros.closed_loop.widen import Estimate, solve_observed, solve_widened
from ccoc_ros.errors import CcocError, ConfigError
from ccoc_ros.model.problem import Scenario
from ccoc_ros.solvers.compiled import compile_problem, CompiledProblem
from ccoc_ros.solvers.result import Solution
from ccoc_ros.solvers.sampled.search import check_episode_draws, replan_draws, SearchHint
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
    spent: float = 0.0
    accounted: int = 0          # steps whose risk has been added to ``spent``
    active: _Active | None = None
    history_lost: bool = False  # a step was flown that the books do not cover
    last_step: int = -1
    booked: dict[int, StepRisk] = field(default_factory=dict)   # by target step, not flown
    last_x: np.ndarray | None = None            # state of ``last_step`` (the model check's)
    last_command: np.ndarray | None = None      # the command sent from it
    sampled_steps: int = 0      # steps flown whose booked bound rests on draws (T)
    exceeded_step: int = 0      # first target step whose booking took the books past alpha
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
        self.draws = None if draws is None else np.asarray(draws, dtype=float)
        self.config = config or PlannerConfig()
        #: Seed of the sampled method's draws: ``sample_seed``, or the episode's stream of it.
        self.sample_seed = self.config.sample_seed
        self.alpha = scenario.alpha if self.config.alpha is None else float(self.config.alpha)
        self._check(self.config, self.alpha)
        self._check_draws()
        self._tails = [scenario.tail(k) for k in range(scenario.horizon)]
        self._problems: list[CompiledProblem | None] = [None] * scenario.horizon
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
        """Compiled problem of the remaining horizon from step ``k`` (compiled on first use)."""
        problem = self._problems[k]
        if problem is None:
            problem = self._problems[k] = compile_problem(self._tails[k])
        return problem

    def warm_up(self) -> None:
        """
        Compile every remaining-horizon problem and solve each once (start-up, not first state).

        The solves start from the mean trajectory of the first plan; their answers are
        discarded and the episode state is left untouched.
        """
        x = self.scenario.x0
        first = self._problem(0).solve(**self._options(0, bound=False), alpha=self.alpha)
        path = (self.scenario.mean_trajectory(first.inputs)
                if first.ok and first.inputs is not None
                else np.repeat(x[None], self.horizon + 1, axis=0))
        for k in range(1, self.horizon):
            problem = self._problem(k)
            try:
                problem.solve(**self._options(k, bound=False), x0=path[k], alpha=self.alpha)
            except CcocError:
                pass

    def _options(self, k: int, *, bound: bool = True) -> dict[str, Any]:
        """Solve options of the settings for the plan made at step ``k`` (``bound``: as set)."""
        cfg = self.config
        return {'method': cfg.method, 'allocation': cfg.allocation,
                'confidence': cfg.confidence, 'samples': cfg.samples, 'seed': self.sample_seed,
                'calibration_seed': cfg.sample_seed,
                'draws': None if self.draws is None else self.draws_for(k),
                'split_first': cfg.risk_mode is RiskMode.CARRY,
                'lower_bound': bound and (cfg.lower_bound is LowerBoundMode.EVERY
                                          or (cfg.lower_bound is LowerBoundMode.FIRST
                                              and k == 0))}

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
        return None if self.draws is None else replan_draws(self.draws, self.horizon, k)

    def _check_draws(self) -> None:
        """Refuse recorded draws too few to certify the first plan once shared out."""
        if self.draws is not None and self.config.method.value == 'sampled':
            check_episode_draws(self.draws, self.horizon, self.alpha, self.config.confidence,
                                2 if self.config.risk_mode is RiskMode.CARRY else 1)

    @property
    def horizon(self) -> int:
        """Count the steps (N)."""
        return self.scenario.horizon

    @property
    def risk_spent(self) -> float:
        """Risk given by earlier plans to the steps flown so far."""
        return self._state.spent

    @property
    def history_lost(self) -> bool:
        """Tell whether a step was flown that the books do not cover (closed-loop bound void)."""
        return self._state.history_lost

    @property
    def sampled_steps(self) -> int:
        """Count the steps flown whose booked bound rests on draws (``T`` of the statement)."""
        return self._state.sampled_steps

    @property
    def books_exceeded_step(self) -> int:
        """Give the first target step whose booking took the books past alpha (0: none)."""
        return self._state.exceeded_step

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

    def _solve_widened(self, k: int, x: np.ndarray, budget: float,
                       est: Estimate) -> tuple[Solution, CompiledProblem, Scenario, str]:
        """
        Plan from ``x`` under the multipliers observed since the change (:mod:`.widen`).

        The bound is VP (Cantelli when the settings' is, or when the dip test doubts the
        observed law's unimodality); the budget less ``widen_delta``; the input reach tried
        from the last plan's up to the box (each a problem compiled for it). With ``sampled``
        also a plan certified on the multipliers set aside (:func:`~.widen.solve_observed`:
        the odd transitions after the rejection, of the episodes before this one) at the
        whole budget; the cheaper of the two certified plans is flown. The last item says
        what the plan rests on when it is certified on observed rows (its solution's
        ``draws_from`` is ``data``; no ``widen_delta`` booked), else why no such plan was flown
        ('' without ``sampled``).

        Raises
        ------
        ConfigError
            ``widen_delta``: no budget left for it.

        """
        cfg = self.config
        left = budget - est.delta
        if left <= 0.0:
            raise ConfigError('widen_delta', f'{est.delta:g} is more than the risk budget '
                              f'left ({budget:.3g})')
        method = self._widen_bound(est)
        tail, active = self._tails[k], self._state.active
        rest = (None if active is None or k - active.start >= active.inputs.shape[0]
                else active.inputs[k - active.start:])
        if rest is None:          # the scenario's VP plan from here: a first reach to try
            first = self._problem(k).solve(**{**self._options(k, bound=False), 'method': 'vp'},
                                           x0=x, alpha=left)
            rest = first.inputs if first.ok else None
        carry = {'allocation': cfg.allocation, 'max_iterations': cfg.max_iterations,
                 'time_limit': cfg.time_limit, 'split_first': cfg.risk_mode is RiskMode.CARRY}
        sol, problem, planned = solve_widened(tail, est, rest, method, x, left, **carry)
        if cfg.method.value != 'sampled':
            return sol, problem, planned, ''
        mc = self.model_check
        found = solve_observed(
            tail, est, mc.observed(mc.rejected_after + 1, self._episode_start, 1, when=True),
            k, x, budget, confidence=cfg.confidence, samples=cfg.samples,
            seed=self.sample_seed, **carry)
        if isinstance(found, str):
            return sol, problem, planned, f'not certified on observed rows: {found}'
        if sol.ok and sol.cost < found[0].cost:
            return sol, problem, planned, (f'the plan certified on {found[0].extra["samples"]} '
                                           'observed rows costs more than the widened one')
        return (found[0], found[1], found[1].scenario,
                f'{found[0].extra["samples"]} validation rows of multipliers observed after '
                f'the rejection, {found[0].extra["violations"]} violating')

    def _widen_bound(self, est: Estimate) -> str:
        """Name the bound a plan under the observed law uses: Cantelli if set or if in doubt."""
        return ('cantelli' if self.config.method.value == 'cantelli' or not est.unimodal
                else 'vp')

    def _solve_estimate(self, k: int, x: np.ndarray, budget: float, est: Estimate,
                        failed: Solution, began: float,
                        checked: CheckStatus) -> PlanStep | None:
        """
        Plan under the estimate's point values when no widened plan is certified.

        The observed law's sample means and variances (no interval, no bound), the full input
        box, the bound of :meth:`_widen_bound` (else VP's: a Cantelli plan is often infeasible
        where VP's is not; else VP's least-risk plan, where the budget is out of reach): the
        command of a world that is the estimate, certifying nothing (:attr:`Fallback.ESTIMATE`;
        it books what a fallback books). None when even that has no plan (the caller then
        plans under the rejected model).
        """
        cfg, st = self.config, self._state
        point = est.point(self._tails[k])
        problem = compile_problem(point)

        def plan(bound: str, level: float) -> Solution:         # it certifies nothing
            return problem.solve(method=bound, allocation=cfg.allocation, x0=x, alpha=level,
                                 max_iterations=cfg.max_iterations, time_limit=cfg.time_limit)

        for bound in dict.fromkeys((self._widen_bound(est), 'vp')):
            sol = plan(bound, budget)
            if sol.ok and sol.inputs is not None:
                break
        else:       # the last was VP's: its least-risk plan, the budget being out of reach
            if 1.01 * sol.least_risk < 1.0 / 6.0:
                sol = plan('vp', 1.01 * sol.least_risk)
        if not sol.ok or sol.inputs is None:
            return None
        elapsed = time.perf_counter() - began
        self.deadline.record(elapsed)
        command = self.scenario.inputs.project(sol.inputs[0])
        booked = self._book(k, x, command)
        st.last_command = command
        why = ('no plan certified under the widened model '
               f'({failed.reason or failed.status.value}); planned under the estimate without '
               'its margin, certifying nothing')
        return PlanStep(k, command, Fallback.ESTIMATE, sol, sol.inputs,
                        point.mean_trajectory(sol.inputs, x), budget, st.spent, booked.risk,
                        elapsed, why, risk_booked=booked.risk,
                        certificate=booked.certificate, books_exceeded=self._exceeded(booked),
                        model_check=checked, widened=est.describe())

    def reset_model_check(self) -> None:
        """Forget the model check's evidence (a node's ``~/reset``; episodes keep it)."""
        self.model_check.reset()
        self._episode_start = 0             # no transition of the check's is before this one

    def _account(self, k: int) -> None:
        """Add what the steps flown up to ``k`` booked when they were commanded."""
        st = self._state
        while st.accounted < k:
            flown = st.accounted + 1          # target step just reached
            booked = st.booked.pop(flown, None)
            if booked is None:                # flown without a command from here
                st.history_lost = True
            else:
                st.spent += booked.risk
                st.sampled_steps += int(booked.sampled)
                if st.spent > self.alpha and not st.exceeded_step:
                    st.exceeded_step = flown
            st.accounted += 1

    def close_books(self, k: int) -> None:
        """
        Book the steps flown up to ``k`` (the end of an episode: ``k = N``).

        ``risk_spent`` then holds the last step's booking too.

        Parameters
        ----------
        k : int
            Steps flown, ``0 <= k <= N``.

        """
        self._account(integer(k, 'step', low=0))

    def _book(self, k: int, x: np.ndarray, command: np.ndarray,
              risk: StepRisk | None = None) -> StepRisk:
        """Book the step commanded at ``k`` (its bound at ``x``, unless a plan gave it)."""
        if risk is None:
            cfg = self.config
            risk = step_risk(self._problem(k), x, command, cfg.method.value,
                             samples=cfg.samples, confidence=cfg.confidence,
                             seed=self.seed + k)
        self._state.booked = {k + 1: risk}
        return risk

    def _exceeded(self, risk: StepRisk) -> float:
        return max(0.0, self._state.spent + risk.risk - self.alpha)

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
        if st.last_step < 0 and k > 0:
            # Joined mid-episode (e.g. restarted): the risk of the steps flown is unknown.
            st.accounted = k
            st.history_lost = True
        elif 0 <= st.last_step < k - 1:
            # Steps were flown without a command from here (a state lost or rejected): their
            # inputs were not the plan's, so its risk no longer bounds them.
            st.history_lost = True
        checked = self.observe(k, x)
        self._account(k)
        st.last_step, st.last_x, st.last_command = k, x.copy(), None
        budget = self.alpha - st.spent if self.config.risk_mode is RiskMode.CARRY else self.alpha
        tail = self._tails[k]
        start = time.perf_counter()
        sol: Solution | None = None
        reason = ''
        problem, planned, est, unwidened, note = self._problem(k), tail, None, '', ''
        try:
            if budget <= 0.0:
                raise ConfigError('alpha', f'risk budget exhausted ({budget:.3g} left)')
            if (self.config.on_model_rejected is OnRejected.WIDEN
                    and checked.verdict is Verdict.REJECTED):
                found = self.model_check.estimate(
                    self.config.widen_delta,
                    parity=0 if self.config.method.value == 'sampled' else None)
                if isinstance(found, str):
                    unwidened = f'not widened ({found}): planned under the rejected model'
                else:
                    sol, problem, planned, note = self._solve_widened(k, x, budget, found)
                    est = found
                    if not sol.ok:
                        guess = self._solve_estimate(k, x, budget, found, sol, start, checked)
                        if guess is not None:
                            return guess
                        unwidened = (f'not widened (no plan under the widened model nor its '
                                     f'estimate: {sol.reason or sol.status.value}; '
                                     f'{found.describe()}): planned under the rejected model')
                        sol, problem, planned, est = None, self._problem(k), tail, None
            if sol is None:
                sol = problem.solve(
                    **self._options(k), x0=x, alpha=budget,
                    max_iterations=self.config.max_iterations,
                    time_limit=self.config.time_limit, start=self._shifted(k),
                    search_hint=st.hint)
                st.hint = SearchHint.of(sol) or st.hint
            reason = sol.reason
        except CcocError as exc:   # e.g. a budget the bound cannot certify
            reason = str(exc)
        elapsed = time.perf_counter() - start
        self.deadline.record(elapsed)
        if sol is not None and sol.ok and sol.inputs is not None:
            plan = sol.inputs
            risk_by_step = np.bincount(problem.moments.step - 1, weights=sol.risk,
                                       minlength=tail.horizon)
            st.active = _Active(k, plan, risk_by_step)
            command = self.scenario.inputs.project(plan[0])
            name = sol.certificate_name or self.config.method.value
            first = float(risk_by_step[0])
            on_rows = sol.extra.get('draws_from') == 'data'      # not on the estimate's bounds
            if est is not None:       # the estimate's bounds fail with probability delta
                name, first = f'{name}-widened', first + (0.0 if on_rows else est.delta)
            booked = self._book(k, x, command, StepRisk(first, name))
            st.last_command = command
            return PlanStep(k, command, Fallback.NONE, sol, plan,
                            planned.mean_trajectory(plan, x), budget, st.spent,
                            sol.risk_bound + (0.0 if est is None or on_rows else est.delta),
                            elapsed, risk_booked=booked.risk, certificate=name,
                            books_exceeded=self._exceeded(booked), model_check=checked,
                            widened=(unwidened if est is None else note if on_rows else
                                     '; '.join(filter(None, (est.describe(), note)))))
        if sol is not None and not reason:
            reason = sol.status.value
        if st.active is not None and k - st.active.start < st.active.inputs.shape[0]:
            rest = st.active.inputs[k - st.active.start:]
            command = self.scenario.inputs.project(rest[0])
            booked = self._book(k, x, command)
            st.last_command = command
            return PlanStep(k, command, Fallback.PREVIOUS_PLAN, sol, rest,
                            tail.mean_trajectory(rest, x), budget, st.spent, booked.risk,
                            elapsed, reason, risk_booked=booked.risk,
                            certificate=booked.certificate, books_exceeded=self._exceeded(booked),
                            model_check=checked)
        st.active = None
        zero = self.scenario.inputs.project(np.zeros(self.scenario.m))
        booked = self._book(k, x, zero)
        st.last_command = zero
        return PlanStep(k, zero, Fallback.ZERO, sol, None, None, budget, st.spent, booked.risk,
                        elapsed, reason, risk_booked=booked.risk,
                        certificate=booked.certificate, books_exceeded=self._exceeded(booked),
                        model_check=checked)
