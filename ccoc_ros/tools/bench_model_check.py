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
``ccoc bench --only model_check``: the model check's false alarms, detection delays and cost.

Four figures (issue 27's acceptance), each printed by :func:`format_model_check`:

- **False alarms of the detector**: windows of ``window`` steps of three exactly uniform PITs
  each (what the check sees of a world that is the model), through the detector's own
  compiled kernel, at the default rate and at looser ones: the share of windows with a
  rejection, with its Clopper-Pearson interval, next to the stated rate.
- **False alarms in the closed loop**: nominal lives of the planner (VP, dispersed
  ``paper_beta``, the check carried from episode to episode as a node's is) on the CWH plant
  and on Basilisk's, with the number of transitions they rest on; and the check's observed
  multipliers' PITs against uniform (Kolmogorov-Smirnov), the premise of the first figure.
- **Detection**: for each fault of :mod:`ccoc_ros.closed_loop.world`, lives flown from the
  fault's start until the model is rejected (or ``cap`` transitions): the median and 95th
  percentile of the transitions to rejection, the lives not rejected within the cap, and the
  causes.
- **Cost**: the planner's step (``make_step``) with the check on and off, interleaved on the
  same states, medians.
"""

from __future__ import annotations

import time
from typing import Any

from ccoc_ros.analysis.stats import clopper_pearson
from ccoc_ros.closed_loop.check_kernels import detect
from ccoc_ros.closed_loop.dispersion import Dispersion
from ccoc_ros.closed_loop.model_check import Detector, Verdict
from ccoc_ros.closed_loop.planner import RecedingHorizonPlanner
from ccoc_ros.closed_loop.settings import CheckMode, OnRejected, PlannerConfig
from ccoc_ros.closed_loop.simulator import Simulator
from ccoc_ros.closed_loop.world import FaultFamily, WorldFault
from ccoc_ros.model.scenario_file import load_scenario
from ccoc_ros.solvers.result import Method
from numba import njit
import numpy as np
import scipy.stats

#: The dispersion of the shipped ``paper_beta_dispersed`` campaign.
DISPERSION = Dispersion('uniform', [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])

#: The faults measured, by label.
FAULTS: dict[str, WorldFault] = {
    'efficiency 0.9': WorldFault(efficiency=0.9),
    'efficiency 0.98': WorldFault(efficiency=0.98),
    'variance x4': WorldFault(variance=4.0),
    'variance x0.25': WorldFault(variance=0.25),
    'axis 1 stuck': WorldFault(stuck_axis=1),
    'two_point law': WorldFault(family=FaultFamily.TWO_POINT),
    'uniform law': WorldFault(family=FaultFamily.UNIFORM),
}


@njit(cache=True)
def _windows(windows, steps, coords, seed, bets, threshold):
    """Count the windows whose detector reaches the threshold on uniform PITs."""
    np.random.seed(seed)
    alarms = 0
    index = np.arange(coords)
    cdf = np.empty(coords)
    sf = np.empty(coords)
    for _ in range(windows):
        cusum = np.zeros(bets.shape[0])
        start = np.ones(bets.shape[0], dtype=np.int64)
        previous = np.full(coords, np.nan)
        for t in range(steps):
            for c in range(coords):
                cdf[c] = np.random.random()
                sf[c] = 1.0 - cdf[c]
            best, _ = detect(cusum, start, t + 1, cdf, sf, True, index, previous, bets)
            if best >= threshold:
                alarms += 1
                break
    return alarms


def detector_false_alarms(windows: int = 10_000, window: int = 10_000,
                          rates: tuple[float, ...] = (1e-3, 0.1, 0.5), coords: int = 3,
                          seed: int = 0) -> list[dict[str, Any]]:
    """
    Measure the detector's false-alarm rate on exactly uniform PITs.

    Parameters
    ----------
    windows : int
        Windows flown per rate.
    window : int
        Steps per window (the rate's ``model_check_window``).
    rates : tuple of float
        Stated rates measured.
    coords : int
        PITs per step (three: every axis fired).
    seed : int
        Seed of the PITs.

    Returns
    -------
    list of dict
        Per rate: ``rate``, ``windows``, ``alarms``, ``measured``, ``ci`` (95%).

    """
    out = []
    for i, rate in enumerate(rates):
        det = Detector(rate, window, coords)
        alarms = int(_windows(windows, window, coords, seed + i, det.bets, det.threshold))
        low, high = clopper_pearson(alarms, windows, 0.95)
        out.append({'rate': rate, 'window': window, 'windows': windows, 'alarms': alarms,
                    'measured': alarms / windows, 'ci': [low, high]})
    return out


def _life(planner: RecedingHorizonPlanner, sim: Simulator, life: int, cap: int,
          seed: int, pits: list[float] | None = None) -> tuple[int, str, int]:
    """
    Fly dispersed episodes with the check carried until it rejects or ``cap`` transitions.

    Returns
    -------
    tuple
        Transitions at the rejection (0: none within the cap), its cause, transitions flown.

    """
    planner.reset_model_check()
    sc = sim.scenario
    flown = episode = 0
    while flown < cap:
        e = life * 100_000 + episode
        x = sim.reset(seed=np.random.SeedSequence(seed, spawn_key=(e,)),
                      x0=sc.x0 + DISPERSION.sample(seed, e))
        planner.reset()
        episode += 1
        while not sim.done and flown < cap:
            rec = sim.make_step(planner.make_step(sim.k, x).command)
            x = rec.next_state
            status = planner.observe(sim.k, x)
            flown += 1
            if pits is not None:
                pits.extend(planner.model_check.last_pits.tolist())
            if status.verdict is Verdict.REJECTED:
                return status.rejected_after, status.cause.split(':')[0], flown
    return 0, '', flown


def closed_loop_false_alarms(lives: int = 4, transitions: int = 25_000, plant: str = 'cwh',
                             seed: int = 0) -> dict[str, Any]:
    """
    Fly nominal lives of the planner (VP, dispersed ``paper_beta``) and count rejections.

    Parameters
    ----------
    lives : int
        Lives (the check restarted at each).
    transitions : int
        Transitions per life.
    plant : str
        ``cwh`` or ``basilisk``.
    seed : int
        Seed of the lives' episodes.

    Returns
    -------
    dict
        ``plant``, ``lives``, ``transitions`` (in all), ``rejections``, ``pits`` (observed)
        and ``ks_pvalue`` (their Kolmogorov-Smirnov test against uniform).

    """
    sc = load_scenario('paper_beta')
    planner = RecedingHorizonPlanner(sc)
    sim = Simulator(sc, seed, plant=plant)
    pits: list[float] = []
    rejections = flown = 0
    for life in range(lives):
        after, _, count = _life(planner, sim, life, transitions, seed, pits)
        rejections += int(after > 0)
        flown += count
    ks = scipy.stats.kstest(pits, 'uniform') if pits else None
    return {'plant': plant, 'lives': lives, 'transitions': flown, 'rejections': rejections,
            'pits': len(pits), 'ks_pvalue': None if ks is None else float(ks.pvalue)}


def detection(lives: int = 1000, cap: int = 300, seed: int = 0,
              faults: dict[str, WorldFault] | None = None) -> list[dict[str, Any]]:
    """
    Measure the transitions to rejection of each fault (from step 0 of each life).

    Parameters
    ----------
    lives : int
        Lives per fault.
    cap : int
        Transitions a life flies at most.
    seed : int
        Seed of the lives' episodes (the same for every fault: common random numbers).
    faults : dict, optional
        Label -> fault (default :data:`FAULTS`).

    Returns
    -------
    list of dict
        Per fault: ``fault``, ``lives``, ``rejected``, ``median``, ``p95`` (over the lives,
        a life not rejected counting as ``cap``: a lower bound then), ``not_within_cap``,
        ``causes``.

    """
    sc = load_scenario('paper_beta')
    planner = RecedingHorizonPlanner(sc)
    out = []
    for label, fault in (faults or FAULTS).items():
        sim = Simulator(sc, seed, fault=fault)
        delays: list[int] = []
        causes: dict[str, int] = {}
        for life in range(lives):
            after, cause, _ = _life(planner, sim, life, cap, seed)
            delays.append(after or cap)
            if after:
                causes[cause] = causes.get(cause, 0) + 1
        arr = np.array(delays)
        out.append({'fault': label, 'lives': lives, 'cap': cap,
                    'rejected': sum(causes.values()),
                    'median': float(np.median(arr)), 'p95': float(np.percentile(arr, 95)),
                    'not_within_cap': lives - sum(causes.values()),
                    'causes': dict(sorted(causes.items()))})
    return out


def overhead(episodes: int = 400, seed: int = 0) -> dict[str, Any]:
    """
    Time the planner's step with the check on and off, interleaved on the same states.

    Parameters
    ----------
    episodes : int
        Dispersed ``paper_beta`` episodes (VP).
    seed : int
        Their seed.

    Returns
    -------
    dict
        ``steps``, ``on_ms`` and ``off_ms`` (medians of ``make_step``), ``overhead``
        (``on / off - 1``).

    """
    sc = load_scenario('paper_beta')
    on = RecedingHorizonPlanner(sc)
    off = RecedingHorizonPlanner(sc, PlannerConfig(model_check=CheckMode.OFF))
    sim = Simulator(sc, seed)
    t_on: list[float] = []
    t_off: list[float] = []
    for e in range(episodes):
        x = sim.reset(seed=e, x0=sc.x0 + DISPERSION.sample(seed, e))
        on.reset()
        off.reset()
        while not sim.done:
            pair = [(on, t_on), (off, t_off)]
            for planner, times in (pair if e % 2 else pair[::-1]):
                began = time.perf_counter()
                step = planner.make_step(sim.k, x)
                times.append(time.perf_counter() - began)
            x = sim.make_step(step.command).next_state
    a, b = float(np.median(t_on)) * 1e3, float(np.median(t_off)) * 1e3
    return {'steps': len(t_on), 'on_ms': a, 'off_ms': b, 'overhead': a / b - 1.0}


def widen_lives(lives: int = 10, episodes: int = 100, burn_in: int = 50, fault_step: int = 0,
                methods: tuple[str, ...] = ('vp', 'sampled'), seed: int = 0,
                samples: int = 20_000) -> list[dict[str, Any]]:
    """
    Fly node lives under a 10% efficiency loss, ``report`` against ``widen``, same episodes.

    Each life flies ``episodes`` dispersed ``paper_beta`` episodes in a row with the check
    (and, for ``widen``, its observations) carried from one to the next, as a node does; the
    figures are over the episodes after ``burn_in`` (when ``widen`` has data to plan with).

    Parameters
    ----------
    lives : int
        Lives per cell.
    episodes : int
        Episodes per life.
    burn_in : int
        First episodes of each life left out of the figures.
    fault_step : int
        Step of every episode the loss starts at (0: a degraded thruster; 1: the issue's
        "from step 1", which makes the world after the change a mixture of two laws).
    methods : tuple of str
        Planner methods.
    seed : int
        Seed of the episodes (the same for every cell: common random numbers).
    samples : int
        The sampled method's validation draws per plan.

    Returns
    -------
    list of dict
        Per cell: ``method``, ``on_model_rejected``, ``episodes``, ``satisfaction``, ``ci``
        (Clopper-Pearson 95%), ``mean_cost``, ``mean_booked_risk``, ``widened_steps`` (share
        of the steps flown from a widened plan), ``all_widened`` (the episodes every step of
        which was widened: their count, satisfaction and interval; the others flew a step whose
        bound rests on the rejected model or on nothing) and ``step_ms`` (median re-plan).

    """
    sc = load_scenario('paper_beta')
    fault = WorldFault(efficiency=0.9, step=fault_step)
    out = []
    for method in methods:
        for mode in ('report', 'widen'):
            planner = RecedingHorizonPlanner(sc, PlannerConfig(
                method=Method(method), on_model_rejected=OnRejected(mode), samples=samples))
            sim = Simulator(sc, seed, fault=fault)
            ok, costs, books, times = [], [], [], []
            widened = steps = 0
            every: list[bool] = []          # episodes whose every step was widened: success
            for life in range(lives):
                planner.reset_model_check()
                for episode in range(episodes):
                    e = life * 100_000 + episode
                    x = sim.reset(seed=np.random.SeedSequence(seed, spawn_key=(e,)),
                                  x0=sc.x0 + DISPERSION.sample(seed, e))
                    planner.reset(seed=e)
                    names = []
                    while not sim.done:
                        step = planner.make_step(sim.k, x)
                        names.append(step.certificate)
                        times.append(step.solve_time_s)
                        x = sim.make_step(step.command).next_state
                        planner.observe(sim.k, x)
                    planner.close_books(sc.horizon)
                    if episode < burn_in:
                        continue
                    res = sim.result()
                    ok.append(res.success)
                    costs.append(res.cost)
                    books.append(planner.risk_spent)
                    widened += sum(name.endswith('-widened') for name in names)
                    steps += len(names)
                    if all(name.endswith('-widened') for name in names):
                        every.append(res.success)
            low, high = clopper_pearson(int(sum(ok)), len(ok), 0.95)
            w_low, w_high = (clopper_pearson(int(sum(every)), len(every), 0.95) if every
                             else (float('nan'), float('nan')))
            out.append({'method': method, 'on_model_rejected': mode, 'fault_step': fault_step,
                        'episodes': len(ok), 'satisfaction': float(np.mean(ok)),
                        'ci': [low, high], 'mean_cost': float(np.mean(costs)),
                        'mean_booked_risk': float(np.mean(books)),
                        'widened_steps': widened / steps if steps else 0.0,
                        'all_widened': {'episodes': len(every),
                                        'satisfaction': (float(np.mean(every)) if every
                                                         else None),
                                        'ci': [w_low, w_high]},
                        'step_ms': float(np.median(times)) * 1e3})
    return out


def format_widen(rows: list[dict[str, Any]]) -> str:
    """Plain-text table of the figures of :func:`widen_lives` (its output ``rows``)."""
    lines = ['model check, report against widen: 10% efficiency loss from step '
             f'{rows[0]["fault_step"]} of every episode, node lives (VP: alpha 0.15, target '
             '0.85)',
             f'  {"method":>8} {"on rejected":>11} {"episodes":>8} {"satisfaction":>12} '
             f'{"95% CI":>18} {"mean cost":>10} {"books":>7} {"widened":>8} {"re-plan":>8}  '
             'episodes widened at every step: satisfaction [95% CI]']
    for r in rows:
        lines.append(f'  {r["method"]:>8} {r["on_model_rejected"]:>11} {r["episodes"]:8d} '
                     f'{r["satisfaction"]:12.4f} [{r["ci"][0]:.4f}, {r["ci"][1]:.4f}] '
                     f'{r["mean_cost"]:10.4e} {r["mean_booked_risk"]:7.4f} '
                     f'{100 * r["widened_steps"]:7.1f}% {r["step_ms"]:6.2f}ms  '
                     + _widened_text(r['all_widened']))
    return '\n'.join(lines)


def widen_warm(warm: int = 2000, episodes: int = 200, seed: int = 0) -> list[dict[str, Any]]:
    """
    Fly ``sampled`` and VP with ``widen`` after a thruster calibration the check has seen.

    A degraded thruster (efficiency 0.9 from step 0): ``warm`` dispersed ``paper_beta``
    episodes of random commands (uniform, 0.02 m/s a side) are fed to the check first, as
    a calibration campaign of burns would be, then ``episodes`` dispersed episodes are flown
    (the same for both cells), the check carried as a node's is.

    Parameters
    ----------
    warm : int
        Calibration episodes fed to the check.
    episodes : int
        Episodes flown after them.
    seed : int
        Seed of the episodes and of the calibration commands.

    Returns
    -------
    list of dict
        Per method: ``method``, ``warm``, ``episodes``, ``satisfaction``, ``ci``, ``mean_cost``,
        ``on_rows`` (share of the steps flown from a plan certified on observed rows),
        ``widened_steps`` (share from any widened plan), ``step_ms`` (median re-plan).

    """
    sc = load_scenario('paper_beta')
    out = []
    for method in ('vp', 'sampled'):
        planner = RecedingHorizonPlanner(sc, PlannerConfig(
            method=Method(method), on_model_rejected=OnRejected.WIDEN))
        sim = Simulator(sc, seed, fault=WorldFault(efficiency=0.9))
        rng = np.random.default_rng(seed)
        for e in range(warm):
            x = sim.reset(seed=np.random.SeedSequence(seed, spawn_key=(1, e)),
                          x0=sc.x0 + DISPERSION.sample(seed, 10 ** 6 + e))
            while not sim.done:
                k, u = sim.k, rng.uniform(-0.02, 0.02, sc.m)
                after = sim.make_step(u).next_state
                planner.model_check.observe(k, x, u, after)
                x = after
        ok, costs, times = [], [], []
        rows = widened = steps = 0
        for e in range(episodes):
            x = sim.reset(seed=np.random.SeedSequence(seed, spawn_key=(e,)),
                          x0=sc.x0 + DISPERSION.sample(seed, e))
            planner.reset(seed=e)
            while not sim.done:
                step = planner.make_step(sim.k, x)
                times.append(step.solve_time_s)
                rows += (step.certified and step.solution is not None
                         and step.solution.extra.get('draws_from') == 'data')
                widened += step.certificate.endswith('-widened')
                steps += 1
                x = sim.make_step(step.command).next_state
                planner.observe(sim.k, x)
            planner.close_books(sc.horizon)
            res = sim.result()
            ok.append(res.success)
            costs.append(res.cost)
        low, high = clopper_pearson(int(sum(ok)), len(ok), 0.95)
        out.append({'method': method, 'warm': warm, 'episodes': len(ok),
                    'satisfaction': float(np.mean(ok)), 'ci': [low, high],
                    'mean_cost': float(np.mean(costs)), 'on_rows': rows / steps,
                    'widened_steps': widened / steps, 'step_ms': float(np.median(times)) * 1e3})
    return out


def format_warm(rows: list[dict[str, Any]]) -> str:
    """Plain-text table of the figures of :func:`widen_warm` (its output ``rows``)."""
    lines = [f'widen after a calibration of {rows[0]["warm"]} episodes the check saw (10% '
             'efficiency loss from step 0; alpha 0.15, target 0.85)',
             f'  {"method":>8} {"episodes":>8} {"satisfaction":>12} {"95% CI":>18} '
             f'{"mean cost":>10} {"on rows":>8} {"widened":>8} {"re-plan":>8}']
    for r in rows:
        lines.append(f'  {r["method"]:>8} {r["episodes"]:8d} {r["satisfaction"]:12.4f} '
                     f'[{r["ci"][0]:.4f}, {r["ci"][1]:.4f}] {r["mean_cost"]:10.4e} '
                     f'{100 * r["on_rows"]:7.1f}% {100 * r["widened_steps"]:7.1f}% '
                     f'{r["step_ms"]:6.1f}ms')
    return '\n'.join(lines)


def _widened_text(every: dict[str, Any]) -> str:
    """Say the satisfaction of the episodes widened at every step (``-`` without one)."""
    if not every['episodes']:
        return '-'
    low, high = every['ci']
    return f'{every["episodes"]}: {every["satisfaction"]:.4f} [{low:.4f}, {high:.4f}]'


def model_check_figures(*, windows: int = 10_000, lives: int = 1000, cap: int = 300,
                        nominal_transitions: int = 25_000,
                        basilisk_transitions: int = 2_500) -> dict[str, Any]:
    """
    Measure every figure of the module docstring.

    Parameters
    ----------
    windows : int
        Windows of ``10^4`` steps per stated rate (detector false alarms).
    lives : int
        Lives per fault (detection).
    cap : int
        Transitions a detection life flies at most.
    nominal_transitions : int
        Transitions of each of the 4 nominal CWH lives.
    basilisk_transitions : int
        Transitions of each of the 4 nominal Basilisk lives.

    Returns
    -------
    dict

    """
    return {'detector': detector_false_alarms(windows),
            'nominal': [closed_loop_false_alarms(4, nominal_transitions, 'cwh'),
                        closed_loop_false_alarms(4, basilisk_transitions, 'basilisk')],
            'detection': detection(lives, cap), 'overhead': overhead()}


def format_model_check(result: dict[str, Any]) -> str:
    """Plain-text table of the figures of :func:`model_check_figures` (its output ``result``)."""
    lines = ['model check: false alarms of the detector on uniform PITs (3 a step)',
             f'  {"stated rate":>12} {"window":>7} {"windows":>8} {"alarms":>7} '
             f'{"measured":>10} {"95% CI":>22}']
    for r in result['detector']:
        lines.append(f'  {r["rate"]:12.3g} {r["window"]:7d} {r["windows"]:8d} {r["alarms"]:7d} '
                     f'{r["measured"]:10.3g} [{r["ci"][0]:.3g}, {r["ci"][1]:.3g}]')
    lines.append('model check: nominal closed loop (VP, dispersed paper_beta, check carried '
                 'across episodes)')
    for r in result['nominal']:
        ks = '-' if r['ks_pvalue'] is None else f'{r["ks_pvalue"]:.3g}'
        lines.append(f'  {r["plant"]:>8}: {r["rejections"]} rejections in {r["lives"]} lives, '
                     f'{r["transitions"]} transitions; {r["pits"]} PITs, KS p-value vs '
                     f'uniform {ks}')
    lines.append("model check: transitions to rejection from the fault's start")
    lines.append(f'  {"fault":>16} {"lives":>6} {"median":>7} {"p95":>7} '
                 f'{"lives not rejected within the cap":>34}  causes')
    for r in result['detection']:
        causes = ', '.join(f'{k} {v}' for k, v in r['causes'].items()) or '-'
        lines.append(f'  {r["fault"]:>16} {r["lives"]:6d} {r["median"]:7g} {r["p95"]:7g} '
                     f'{r["not_within_cap"]:>24} (cap {r["cap"]:4d})  {causes}')
    o = result['overhead']
    lines.append(f'model check: make_step median {o["on_ms"]:.4f} ms on, {o["off_ms"]:.4f} ms '
                 f'off over {o["steps"]} steps: {100 * o["overhead"]:+.2f}%')
    return '\n'.join(lines)
