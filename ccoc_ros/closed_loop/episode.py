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
One closed-loop episode: the loop every Monte Carlo of this package flies.

:func:`fly_episode` runs the receding-horizon planner against the simulator from one
(possibly dispersed) initial state and returns an :class:`EpisodeRecord`. The in-process
:func:`closed_loop` and the distributed campaigns of :mod:`ccoc_ros.campaign` both call it, so
there is one implementation of the loop.

An episode's random streams depend on the campaign seed and the episode index alone
(:func:`~ccoc_ros.closed_loop.streams.episode_streams`): the same episode flies the same way in
any process, in any order.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import time
from typing import Any

from ccoc_ros.analysis.stats import clopper_pearson, median_max
from ccoc_ros.closed_loop.dispersion import Dispersion
from ccoc_ros.closed_loop.planner import RecedingHorizonPlanner
from ccoc_ros.closed_loop.simulator import Simulator
from ccoc_ros.closed_loop.streams import BOOKS_STREAM, episode_streams
from ccoc_ros.closed_loop.world import WorldFault
from ccoc_ros.model.problem import Scenario
from ccoc_ros.plants import PlantKind
from ccoc_ros.solvers.result import Status
from ccoc_ros.validation import integer
import numpy as np


@dataclass(frozen=True, kw_only=True)
class EpisodeRecord:
    """
    Everything one episode did.

    Deterministic given the campaign seed and the episode index, but ``solve_times_ms``.

    Attributes
    ----------
    episode : int
        Episode index.
    success : bool
        Every half-space of every step held.
    docked : bool
        The final step's half-spaces held.
    cost : float
        Scenario cost of the applied inputs.
    certified_steps, fallback_steps : int
        Steps commanded from a fresh certified plan / from a fallback.
    fallback_proven : int
        Fallback steps with a proof that no certified plan existed (status ``infeasible``,
        or no risk budget left).
    violated_step : int
        First step ``1 .. N`` whose half-spaces did not all hold, ``0`` when none.
    min_margin : float
        Smallest ``h - g x`` over every half-space of every step, in the constraint's units
        (m for the paper's position constraints); negative when one was violated.
    risk_spent : float
        Risk the planner's books hold at the end of the episode: the sum ``B`` of the bounds
        each step flown booked given the state it was flown from (:mod:`.books`).
    open_loop_cost : float
        Cost of the first plan (from ``x(0)``), ``nan`` when that solve failed.
    fallback_reasons : tuple of str
        Reasons of the fallback steps (``'<fallback>: <why>'``), each once, in order.
    states : ndarray, shape (N + 1, n)
        Flown trajectory, ``states[0]`` the initial state.
    inputs : ndarray, shape (N, m)
        Applied inputs.
    solve_times_ms : ndarray, shape (N,)
        Per-step solve times, ms (wall clock: with ``step_times_ms``, the non-reproducible
        fields).
    open_loop_lower_bound, open_loop_gap : float
        The first plan's sound lower bound on the global optimum and its relative gap
        (``nan`` unless the planner's ``lower_bound`` is ``first`` or ``every``).
    books_exceeded_step : int
        First step ``1 .. N`` whose booking took the books past alpha (a fallback's bound at
        its state), ``0`` when they stayed within; ``risk_spent - alpha`` says by how much.
    sampled_steps : int
        Steps flown whose booked bound rests on draws (``T``: each holds with probability
        ``1 - beta``).
    certificates : str
        Certified steps by what certified them, ``name=count`` joined by commas (e.g.
        ``sampled=4,vp=1``); empty without one.
    books_void : bool
        A step was flown that the books do not cover (a state lost): ``risk_spent`` bounds
        nothing.
    step_times_ms : ndarray, shape (N,)
        Per-step wall time of the simulator's step (the draw and the plant), ms.
    model_check : str
        The model check's verdict after the last transition (``ok``, ``suspect``,
        ``rejected``, ``off``); the check starts afresh every episode, so that an episode
        flies the same way in any order.
    model_rejected_after : int
        Transitions flown when the model was rejected (0: not rejected).
    model_cause : str
        What the rejection is of (``mean low``, ``dynamics``, ...), empty when not rejected.
    model_statistic : float
        The check's evidence at the end, nats.

    """

    episode: int
    success: bool
    docked: bool
    cost: float
    certified_steps: int
    fallback_steps: int
    fallback_proven: int
    violated_step: int
    min_margin: float
    risk_spent: float
    open_loop_cost: float
    fallback_reasons: tuple[str, ...]
    states: np.ndarray
    inputs: np.ndarray
    solve_times_ms: np.ndarray
    open_loop_lower_bound: float = float('nan')
    open_loop_gap: float = float('nan')
    books_exceeded_step: int = 0
    sampled_steps: int = 0
    certificates: str = ''
    books_void: bool = False
    step_times_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    model_check: str = 'off'
    model_rejected_after: int = 0
    model_cause: str = ''
    model_statistic: float = 0.0


def fly_episode(planner: RecedingHorizonPlanner, simulator: Simulator, *, seed: int,
                episode: int, dispersion: Dispersion | None = None,
                fresh_check: bool = True) -> EpisodeRecord:
    """
    Fly one episode of the receding-horizon loop.

    Parameters
    ----------
    planner : RecedingHorizonPlanner
        Reset at the start of the episode with the episode's own seed (a stream of ``seed``
        and ``episode``): no two episodes share a sampled draw.
    simulator : Simulator
        Re-seeded from :func:`~ccoc_ros.closed_loop.streams.episode_streams`; the planner's
        scenario.
    seed : int
        Campaign seed.
    episode : int
        Episode index.
    dispersion : Dispersion, optional
        Offset of the initial state from the scenario's ``x0`` (its own stream of ``seed``).
    fresh_check : bool
        Start the model check anew (default); False carries it from the planner's last
        episode, as a node's life does (a campaign's ``model_check_life``).

    Returns
    -------
    EpisodeRecord

    """
    sc: Scenario = simulator.scenario
    # the episode's own draws: the books' of a sampled fallback step, and (a stream of this
    # and of sample_seed) the sampled method's calibration and validation draws
    planner.reset(seed=int(np.random.SeedSequence(seed, spawn_key=(episode, BOOKS_STREAM))
                           .generate_state(1)[0]))
    if fresh_check:
        planner.reset_model_check()
    x0 = None if dispersion is None else sc.x0 + dispersion.sample(seed, episode)
    x = simulator.reset(seed=episode_streams(seed, episode), x0=x0)
    times: list[float] = []
    step_times: list[float] = []
    certified = fallback = proven = 0
    reasons: dict[str, None] = {}
    by_certificate: dict[str, int] = {}
    open_loop = bounded = gap = float('nan')
    margin = float('inf')
    while not simulator.done:
        step = planner.make_step(simulator.k, x)
        times.append(step.solve_time_s * 1e3)
        if step.certified:
            certified += 1
            by_certificate[step.certificate] = by_certificate.get(step.certificate, 0) + 1
        else:
            fallback += 1
            reasons[f'{step.fallback.value}: {step.reason}'] = None
            sol = step.solution
            proven += int((sol is not None and sol.status is Status.INFEASIBLE)
                          or 'budget exhausted' in step.reason)
        if simulator.k == 0 and step.solution is not None and step.solution.ok:
            open_loop = float(step.solution.cost)
            bounded, gap = float(step.solution.lower_bound), float(step.solution.gap)
        k = simulator.k
        began = time.perf_counter()
        rec = simulator.make_step(step.command)
        step_times.append((time.perf_counter() - began) * 1e3)
        x = rec.next_state
        if sc.g[k].shape[0]:
            margin = min(margin, float(np.min(sc.h[k] - sc.g[k] @ x)))
    planner.close_books(sc.horizon)
    checked = planner.observe(sc.horizon, x)
    res = simulator.result()
    violated = next((i + 1 for i, held in enumerate(res.constraints_held) if not held), 0)
    return EpisodeRecord(
        episode=episode, success=res.success, docked=res.docked, cost=float(res.cost),
        certified_steps=certified, fallback_steps=fallback, fallback_proven=proven,
        violated_step=violated, min_margin=margin, risk_spent=float(planner.risk_spent),
        open_loop_cost=open_loop, fallback_reasons=tuple(reasons), states=res.states,
        inputs=res.inputs, solve_times_ms=np.asarray(times, dtype=float),
        open_loop_lower_bound=bounded, open_loop_gap=gap,
        books_exceeded_step=planner.books_exceeded_step, sampled_steps=planner.sampled_steps,
        certificates=','.join(f'{name}={count}' for name, count in sorted(by_certificate.items())),
        books_void=planner.history_lost, step_times_ms=np.asarray(step_times, dtype=float),
        model_check=checked.verdict.value, model_rejected_after=checked.rejected_after,
        model_cause=checked.cause if checked.rejected_after else '',
        model_statistic=checked.statistic)


@dataclass(frozen=True)
class ClosedLoopResult:
    """
    Monte Carlo of the closed loop (planner + simulator, no ROS).

    Attributes
    ----------
    episodes : int
    satisfaction : float
        Fraction of episodes meeting the joint constraint.
    ci_low, ci_high : float
        Clopper-Pearson 95% interval.
    mean_cost : float
        Mean cost of the applied inputs.
    open_loop_cost : float
        Cost of the first plan (the open-loop solution from ``x0``).
    certified_steps, fallback_steps : int
        Steps whose command came from a fresh certified plan / from a fallback.
    solve_time_ms : dict
        ``median`` and ``max`` of the per-step solve times.
    fallbacks : list of str
        Reasons of the fallbacks (deduplicated).
    fallback_proven : int
        Fallback steps whose state provably admits no certified plan (status ``infeasible``
        with its proof, or no risk budget left); the others had no proof.
    replans : int
        Re-plans made (one a step, as the deadline accounting counts them).
    deadline_misses : int
        Re-plans slower than the planner's ``solve_deadline`` (0 without one).
    worst_overrun_s : float or None
        The largest overrun of a miss, s (None: no miss).
    plant : str
        What the simulator flew (``cwh``, ``basilisk``).
    step_time_ms : dict
        ``median`` and ``max`` of the simulator's step times (the plant's share of a step).
    model_check : dict
        What the model check said of the episodes (each checked afresh): ``checked``
        (episodes not ``off``), ``rejected``, ``suspect``, ``rejected_after`` (median and
        95th percentile of the transitions flown at the rejection, None without one),
        ``causes`` (rejected episodes by cause) and ``off`` (why it is off, if it is).

    """

    episodes: int
    satisfaction: float
    ci_low: float
    ci_high: float
    mean_cost: float
    open_loop_cost: float
    certified_steps: int
    fallback_steps: int
    solve_time_ms: dict[str, float | None]
    fallbacks: list[str] = field(default_factory=list)
    fallback_proven: int = 0
    replans: int = 0
    deadline_misses: int = 0
    worst_overrun_s: float | None = None
    plant: str = 'cwh'
    step_time_ms: dict[str, float | None] = field(default_factory=dict)
    model_check: dict[str, Any] = field(default_factory=dict)


def closed_loop(scenario: Scenario, *, episodes: int = 500, seed: int = 0,
                config=None, dispersion=None, draws=None,
                plant: PlantKind | str = PlantKind.CWH,
                fault: WorldFault | None = None) -> ClosedLoopResult:
    """
    Fly the scenario many times with the receding-horizon planner and sampled ``B(k)``.

    The in-process case of a campaign: the same episode loop (:func:`fly_episode`) and the
    same per-episode random streams as :mod:`ccoc_ros.campaign`, in one process.

    Parameters
    ----------
    scenario : Scenario
        The problem.
    episodes : int
        Number of episodes.
    seed : int
        Campaign seed; episode ``e`` draws from its own streams of it
        (:func:`~ccoc_ros.closed_loop.streams.episode_streams`).
    config : PlannerConfig, optional
        Planner settings.
    dispersion : Dispersion, optional
        Offsets of the initial state, episode ``e`` drawing from its own stream of ``seed``
        (default: every episode starts at the scenario's ``x0``).
    draws : ndarray, shape (S, N, p), optional
        Recorded multipliers for the ``sampled`` method (default: the model's).
    plant : PlantKind or str
        What the simulator flies: ``cwh`` (the model, default) or ``basilisk``.
    fault : WorldFault, optional
        How the world's ``B(k)`` departs from the model (default: it does not).

    Returns
    -------
    ClosedLoopResult

    """
    episodes = integer(episodes, 'episodes', low=1)
    seed = integer(seed, 'seed', low=0)
    if dispersion is not None:
        dispersion.check(scenario.n)
    planner = RecedingHorizonPlanner(scenario, config, draws=draws)
    sim = Simulator(scenario, seed, plant=plant, fault=fault)
    records = [fly_episode(planner, sim, seed=seed, episode=e, dispersion=dispersion)
               for e in range(episodes)]
    ok = sum(r.success for r in records)
    low, high = clopper_pearson(ok, episodes, 0.95)
    reasons = sorted({why for r in records for why in r.fallback_reasons})
    return ClosedLoopResult(
        episodes, ok / episodes, low, high, float(np.mean([r.cost for r in records])),
        records[0].open_loop_cost, sum(r.certified_steps for r in records),
        sum(r.fallback_steps for r in records),
        median_max(np.concatenate([r.solve_times_ms for r in records])), reasons,
        sum(r.fallback_proven for r in records), planner.deadline.solves,
        planner.deadline.misses, planner.deadline.worst_overrun, sim.plant.kind.value,
        median_max(np.concatenate([r.step_times_ms for r in records])),
        model_summary(records, planner.model_check.why_off))


def model_summary(records: list[EpisodeRecord], why_off: str = '') -> dict[str, Any]:
    """
    Say what the model check said of some episodes (:attr:`ClosedLoopResult.model_check`).

    Parameters
    ----------
    records : list of EpisodeRecord
        The episodes.
    why_off : str
        Why the check is off ('' when on).

    Returns
    -------
    dict

    """
    return {**verdict_counts([r.model_check for r in records],
                             [r.model_rejected_after for r in records],
                             [r.model_cause for r in records]), 'off': why_off}


def verdict_counts(verdicts: list[str], rejected_after: list[int],
                   causes: list[str]) -> dict[str, Any]:
    """
    Count what the model check said of some episodes (each checked afresh).

    Parameters
    ----------
    verdicts : list of str
        Each episode's verdict at its end (``ok``, ``suspect``, ``rejected``, ``off``).
    rejected_after : list of int
        The transition each rejected at (0: not rejected).
    causes : list of str
        What each rejection was of (``mean low``, ``dynamics: ...``).

    Returns
    -------
    dict
        ``checked`` (verdicts other than ``off``), ``rejected``, ``suspect``,
        ``rejected_after`` (median and 95th percentile over the rejected, None without one)
        and ``causes`` (rejected episodes by the cause's first words).

    """
    after = np.array([a for a in rejected_after if a])
    named: dict[str, int] = {}
    for verdict, cause in zip(verdicts, causes):
        if verdict == 'rejected':
            name = cause.split(':')[0] or 'unknown'
            named[name] = named.get(name, 0) + 1
    return {'checked': sum(v != 'off' for v in verdicts),
            'rejected': sum(v == 'rejected' for v in verdicts),
            'suspect': sum(v == 'suspect' for v in verdicts),
            'rejected_after': ({'median': float(np.median(after)),
                                'p95': float(np.percentile(after, 95))} if after.size else None),
            'causes': dict(sorted(named.items()))}
