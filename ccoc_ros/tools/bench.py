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
Solve-time benchmark: median and spread of repeated solves, and growth with the horizon.

Numbers are wall times of the compiled problem (compilation is timed separately), on whatever
machine runs it; the paper's table reports 1.87 s (VP, gamma) to 39.6 s (scenario, beta).
"""

from __future__ import annotations

import time
from typing import Any, Callable, TYPE_CHECKING

from ccoc_ros.analysis.montecarlo import monte_carlo
from ccoc_ros.analysis.stats import spread
from ccoc_ros.model.problem import Scenario
from ccoc_ros.model.scenario_file import load_scenario
from ccoc_ros.solvers.api import solve
from ccoc_ros.solvers.compiled import compile_problem
from ccoc_ros.tools.paper import paper_scenario
import numpy as np

if TYPE_CHECKING:
    from ccoc_ros.closed_loop.dispersion import Dispersion


def bench_dispersion() -> 'Dispersion':
    """Give the dispersion of the bench's dispersed states: uniform +-0.5 m, +-1 mm/s."""
    from ccoc_ros.closed_loop.dispersion import Dispersion
    return Dispersion('uniform', [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])


def run_bench(*, repeats: int = 50, horizons: tuple[int, ...] = (5, 10, 20, 40),
              mc_samples: int = 100_000, latency_runs: int = 3,
              dispersed: int = 20) -> dict[str, Any]:
    """
    Run the benchmark.

    Parameters
    ----------
    repeats : int
        Solves per configuration.
    horizons : tuple of int
        Horizons of the growth study (VP-ACS, both allocations, gamma case; see
        :func:`ccoc_ros.tools.paper.paper_scenario`).
    mc_samples : int
        Trajectories of the Monte Carlo timing.
    latency_runs : int
        Closed-loop demo runs (simulator and planner as two processes over DDS) whose
        state-to-command latency is reported; 0 skips them.
    dispersed : int
        Dispersed initial states per case and alpha for the default-solve timing.

    Returns
    -------
    dict
        ``methods``: per case and method; ``horizon``: per N; ``monte_carlo``: timing.

    """
    out: dict[str, Any] = {'methods': [], 'horizon': [], 'monte_carlo': [], 'latency': {}}
    configs = [('vp', 'joint'), ('vp', 'improved'), ('vp', 'paper'), ('vp', 'refined'),
               ('cantelli', 'joint'), ('cantelli', 'improved'), ('cantelli', 'paper'),
               ('cantelli', 'refined'), ('uniform', 'joint'), ('scenario', 'joint')]
    for case in ('gamma', 'beta'):
        sc = paper_scenario(case)
        start = time.perf_counter()
        compile_problem(sc)
        compile_ms = (time.perf_counter() - start) * 1e3
        for method, alloc in configs:
            reps = repeats if method != 'scenario' else max(5, repeats // 5)
            sols = [solve(sc, method=method, allocation=alloc, seed=r) for r in range(reps)]
            times, sol = [s.solve_time_s for s in sols], sols[-1]
            out['methods'].append({'case': case, 'method': method,
                                   'allocation': alloc if method in ('vp', 'cantelli') else '-',
                                   'status': sol.status.value, 'cost': sol.cost,
                                   'iterations': sol.iterations, 'compile_ms': compile_ms,
                                   **spread(times, scale=1e3, suffix='_ms')})
        plan = solve(sc).inputs
        if plan is not None:
            times = []
            for r in range(5):
                t0 = time.perf_counter()
                monte_carlo(sc, plan, samples=mc_samples, seed=r)
                times.append(time.perf_counter() - t0)
            out['monte_carlo'].append({'case': case, 'samples': mc_samples,
                                       **spread(times, scale=1e3, suffix='_ms')})
    for horizon in horizons:
        sc = paper_scenario('gamma', horizon)
        start = time.perf_counter()
        compile_problem(sc)
        compile_ms = (time.perf_counter() - start) * 1e3
        for alloc in ('paper', 'improved', 'joint'):
            sols = [solve(sc, allocation=alloc)
                    for _ in range(max(5, repeats // (1 + horizon // 10)))]
            times, sol = [s.solve_time_s for s in sols], sols[-1]
            out['horizon'].append({'N': horizon, 'allocation': alloc,
                                   'halfspaces': sc.num_halfspaces, 'status': sol.status.value,
                                   'cost': sol.cost, 'iterations': sol.iterations,
                                   'compile_ms': compile_ms,
                                   **spread(times, scale=1e3, suffix='_ms')})
        out.setdefault('bound_horizon', []).append(_bound_at(sc, sol.cost))
    out['bound_paper'] = bound_figures(max(5, repeats // 2))
    out['dispersion'] = _dispersion_set(dispersed)
    out['port'] = port_figures(max(5, repeats // 2), dispersed)
    out['sampled'] = _sampled(max(5, repeats // 5), dispersed)
    out['sampled_loop'] = sampled_loop(max(10, repeats // 2))
    if latency_runs > 0:
        from ccoc_ros.tools.bench_ros import latency, logging_overhead   # the ROS half
        out['latency'] = latency(latency_runs)
        out['logging'] = logging_overhead()
    return out


def bound_figures(repeats: int) -> list[dict[str, Any]]:
    """
    Time the lower bound that comes with every plan, on the paper states (VP).

    The default (ball steps to the gap asked) over ``repeats`` runs, next to one round of
    range programs without balls (the default before the balls), once.
    """
    from ccoc_ros.bounds.base import RationalTailBound
    from ccoc_ros.solvers.proofs.relaxation import lower_bound, relative_gap, Relaxation
    rows = []
    for case in ('gamma', 'beta'):
        sc = paper_scenario(case)
        problem, bound = compile_problem(sc), sc.bound
        assert isinstance(bound, RationalTailBound)          # the paper's VP
        sol = problem.solve()
        cost, plan = sol.cost, sol.inputs
        runs = [lower_bound(problem, sc.x0, bound, sc.alpha, cost, plan=plan)
                for _ in range(repeats)]
        start = time.perf_counter()          # the default before: its tangents, no balls
        value, solves, _ = Relaxation(problem, sc.x0, bound, sc.alpha, cost).tighten(
            1, 16, steps=0)
        rows.append({'case': case, 'gap': runs[-1].gap, 'solves': runs[-1].solves,
                     **spread([r.time_s for r in runs], scale=1e3, suffix='_ms'),
                     'round_ms': (time.perf_counter() - start) * 1e3,
                     'round_gap': relative_gap(cost, max(value, 0.0)), 'round_solves': solves})
    return rows


def _bound_at(sc: Scenario, cost: float, box: float = 2.0) -> dict[str, Any]:
    """Time the bound of a plan: the root relaxation, and boxed at ``ccoc solve``'s ``box``."""
    from ccoc_ros.bounds.base import RationalTailBound
    from ccoc_ros.solvers.proofs.relaxation import lower_bound
    problem, bound = compile_problem(sc), sc.bound
    assert isinstance(bound, RationalTailBound)          # the gamma case's VP
    root = lower_bound(problem, sc.x0, bound, sc.alpha, cost, steps=0)
    boxed = lower_bound(problem, sc.x0, bound, sc.alpha, cost, time_limit=box)
    return {'N': sc.horizon, 'root_ms': root.time_s * 1e3, 'root_gap': root.gap,
            'boxed_ms': boxed.time_s * 1e3, 'boxed_gap': boxed.gap, 'stopped': boxed.stopped,
            'box_s': box}


def _dispersion_set(count: int) -> list[dict[str, Any]]:
    """Time the default solve over seeded dispersed initial states (+-0.5 m, +-1 mm/s)."""
    rows = []
    disp = bench_dispersion()
    for case in ('gamma', 'beta'):
        sc = paper_scenario(case)
        for alpha in (0.05, 0.15):
            sols = [solve(sc, x0=sc.x0 + disp.sample(0, i), alpha=alpha) for i in range(count)]
            rows.append({'case': case, 'alpha': alpha, 'states': count,
                         'certified': sum(s.certified for s in sols),
                         **spread([s.solve_time_s for s in sols], scale=1e3, suffix='_ms')})
    return rows


def port_figures(repeats: int, count: int, *, n_long: int = 40) -> list[dict[str, Any]]:
    """
    Time the default solve and the straightforward port on the same states, in the same run.

    The four figures of the speed issue, each on a compiled problem: the paper states (gamma
    and beta, ``repeats`` solves each), ``count`` dispersed beta states (+-0.5 m, +-1 mm/s) at
    the scenario's alpha, the same states at alpha 0.05 (most have no certified plan), and the
    gamma paper state at horizon ``n_long``. The port is :mod:`ccoc_ros.tools.port` (the
    authors' ACS with the cvxpy U-step).

    Parameters
    ----------
    repeats : int
        Solves of each paper state (and of the long horizon, at least 3).
    count : int
        Dispersed states.
    n_long : int
        Horizon of the last figure.

    Returns
    -------
    list of dict
        ``figure``, ``solves``, ``certified`` (default solve), ``median_ms`` (default solve),
        ``port_median_ms``, ``port_certified``.

    """
    from ccoc_ros.tools.port import compile_port, solve_port
    disp = bench_dispersion()
    gamma, beta = paper_scenario('gamma'), paper_scenario('beta')
    spread_states = [beta.x0 + disp.sample(0, i) for i in range(count)]
    long = paper_scenario('gamma', n_long)
    group = tuple[Scenario, list[np.ndarray], float | None]
    figures: list[tuple[str, list[group]]] = [
        ('paper states', [(gamma, [gamma.x0] * repeats, None), (beta, [beta.x0] * repeats, None)]),
        ('dispersed beta', [(beta, spread_states, None)]),
        ('dispersed beta, alpha 0.05', [(beta, spread_states, 0.05)]),
        (f'gamma, N = {n_long}', [(long, [long.x0] * max(3, repeats // 5), None)])]
    rows = []
    for name, groups in figures:
        times, port_times, certified, port_certified = [], [], 0, 0
        for sc, states, alpha in groups:
            problem, port = compile_problem(sc), compile_port(sc)
            problem.solve(x0=states[0], alpha=alpha)      # first solve: lazily built data
            solve_port(port, states[0], alpha)
            for x in states:
                sol = problem.solve(x0=x, alpha=alpha)
                ref = solve_port(port, x, alpha)
                times.append(sol.solve_time_s)
                port_times.append(ref.solve_time_s)
                certified += sol.certified
                port_certified += ref.certified
        rows.append({'figure': name, 'solves': len(times), 'certified': certified,
                     'port_certified': port_certified,
                     'median_ms': 1e3 * float(np.median(times)),
                     'port_median_ms': 1e3 * float(np.median(port_times))})
    return rows


def _sampled(repeats: int, count: int) -> list[dict[str, Any]]:
    """
    Time the sampled method per plan on a compiled problem (as the planner solves).

    The paper state ``repeats`` times, then ``count`` dispersed states (+-0.5 m, +-1 mm/s);
    the first solve of a compiled problem also draws its calibration set (timed apart). The
    VP plan of the same states gives the fuel saved, and the cvxpy port's VP plan of each
    state, solved right after its sampled plan, the time to compare with on this machine
    (whose speed drifts by up to 2x within an hour).
    """
    from ccoc_ros.tools.port import compile_port, solve_port
    disp = bench_dispersion()
    rows = []
    for case in ('gamma', 'beta'):
        sc = paper_scenario(case)
        problem, port = compile_problem(sc), compile_port(sc)
        solve_port(port, sc.x0, None)                     # the port's lazily built data
        start = time.perf_counter()
        problem.solve(method='sampled')
        first_ms = (time.perf_counter() - start) * 1e3
        for name, states in (('paper', [sc.x0] * repeats),
                             ('dispersed', [sc.x0 + disp.sample(0, i) for i in range(count)])):
            sols, port_ms = [], []
            for x in states:
                sols.append(problem.solve(method='sampled', x0=x))
                port_ms.append(1e3 * solve_port(port, x, None).solve_time_s)
            vps = [problem.solve(method='vp', x0=x) for x in states]
            pairs = [(s, v) for s, v in zip(sols, vps) if s.ok and v.ok]
            saved = [1.0 - s.cost / v.cost for s, v in pairs]
            rows.append({'case': case, 'states': name, 'count': len(states),
                         'sample_certified': sum(s.certificate_name == 'sampled' for s in sols),
                         'vp_plans': sum(v.ok for v in vps),
                         'cost': sols[-1].cost, 'vp_cost': vps[-1].cost,
                         'saved_mean': sum(saved) / len(saved) if saved else float('nan'),
                         'first_solve_ms': first_ms, 'port_median_ms': float(np.median(port_ms)),
                         **spread([s.solve_time_s for s in sols], scale=1e3, suffix='_ms')})
    return rows


def sampled_loop(episodes: int) -> dict[str, Any]:
    """
    Fly dispersed beta episodes with sampled plans (alpha 0.15, carry), in one process.

    The closed-loop figure of the sampled method: the median re-plan (the shrinking horizon's
    problems are compiled on the first episode, timed apart) and the episodes per second of
    the loop, planner, simulator and books included.

    Parameters
    ----------
    episodes : int
        Episodes after the first.

    Returns
    -------
    dict
        ``episodes``, ``step_median_ms``, ``step_p90_ms``, ``episodes_per_s``,
        ``satisfaction``, ``mean_cost``, ``sample_certified`` (steps flown on a sampled plan).

    """
    from ccoc_ros.closed_loop.episode import fly_episode
    from ccoc_ros.closed_loop.planner import RecedingHorizonPlanner
    from ccoc_ros.closed_loop.settings import PlannerConfig, RiskMode
    from ccoc_ros.closed_loop.simulator import Simulator
    from ccoc_ros.solvers.result import Method
    sc = paper_scenario('beta')
    disp = bench_dispersion()
    planner = RecedingHorizonPlanner(sc, PlannerConfig(method=Method('sampled'),
                                                       risk_mode=RiskMode.CARRY))
    sim = Simulator(sc)
    fly_episode(planner, sim, seed=0, episode=episodes, dispersion=disp)     # compiles
    start = time.perf_counter()
    recs = [fly_episode(planner, sim, seed=0, episode=e, dispersion=disp)
            for e in range(episodes)]
    elapsed = time.perf_counter() - start
    times = np.concatenate([r.solve_times_ms for r in recs])
    return {'episodes': episodes, 'step_median_ms': float(np.median(times)),
            'step_p90_ms': float(np.percentile(times, 90)),
            'episodes_per_s': episodes / elapsed,
            'satisfaction': sum(r.success for r in recs) / episodes,
            'mean_cost': float(np.mean([r.cost for r in recs])),
            'sample_certified': sum(r.sampled_steps for r in recs)}


def _table(lines: list[str], rows: list[dict[str, Any]] | None, title: str, header: str,
           row: Callable[[dict[str, Any]], str]) -> None:
    """Append a titled table of ``rows`` (one line each by ``row``) to ``lines``; none: nothing."""
    if rows:
        lines += ['', title, header, *(row(r) for r in rows)]


def _paragraph(lines: list[str], item: dict[str, Any] | None,
               text: Callable[[dict[str, Any]], str]) -> None:
    """Append ``text(item)`` after a blank line to ``lines``; no item: nothing."""
    if item:
        lines += ['', text(item)]


def format_bench(result: dict[str, Any]) -> str:
    """Plain-text tables of :func:`run_bench` output."""
    lines = ['Solve time of the compiled problem (ms): median [p10, p90], max',
             f'{"case":6} {"method":9} {"alloc":9} {"status":15} {"cost":>11} {"it":>3} '
             f'{"median":>8} {"p10":>8} {"p90":>8} {"max":>8}']
    for r in result['methods']:
        lines.append(
            f'{r["case"]:6} {r["method"]:9} {r["allocation"]:9} {r["status"]:15} '
            f'{r["cost"]:11.4e} {r["iterations"]:3d} {r["median_ms"]:8.2f} {r["p10_ms"]:8.2f} '
            f'{r["p90_ms"]:8.2f} {r["max_ms"]:8.2f}')
    lines += ['', 'Monte Carlo of the joint constraint (ms)']
    for r in result['monte_carlo']:
        lines.append(
            f'{r["case"]:6} samples={r["samples"]} median={r["median_ms"]:.1f} '
            f'max={r["max_ms"]:.1f}')
    lines += ['', 'Horizon growth, VP-ACS, gamma case, 5-minute manoeuvre in N steps (ms)',
              f'{"N":>3} {"M":>4} {"alloc":9} {"status":10} {"cost":>11} {"it":>3} '
              f'{"compile":>8} {"median":>8} {"max":>8}']
    for r in result['horizon']:
        lines.append(
            f'{r["N"]:3d} {r["halfspaces"]:4d} {r["allocation"]:9} {r["status"]:10} '
            f'{r["cost"]:11.4e} {r["iterations"]:3d} {r["compile_ms"]:8.1f} '
            f'{r["median_ms"]:8.2f} {r["max_ms"]:8.2f}')
    _table(lines, result.get('bound_horizon'),
           'Lower bound of the joint plan by horizon (gamma; the root relaxation, and boxed as '
           'ccoc solve does by default; ms, relative gap)',
           f'{"N":>3} {"root":>9} {"gap":>8} {"boxed":>9} {"gap":>8} stopped',
           lambda r: f'{r["N"]:3d} {r["root_ms"]:9.1f} {100 * r["root_gap"]:7.2f}% '
                     f'{r["boxed_ms"]:9.1f} {100 * r["boxed_gap"]:7.2f}% '
                     f'{"yes" if r["stopped"] else "no"}')
    _table(lines, result.get('bound_paper'),
           'Lower bound with every plan, paper states (VP; ms): the default (ball steps to '
           'the gap asked) next to one round of range programs (the default before)',
           f'{"case":6} {"median":>8} {"p90":>8} {"gap":>8} {"programs":>8} {"round":>9} '
           f'{"gap":>8} {"programs":>8}',
           lambda r: f'{r["case"]:6} {r["median_ms"]:8.1f} {r["p90_ms"]:8.1f} '
                     f'{100 * r["gap"]:7.3f}% {r["solves"]:8d} {r["round_ms"]:9.1f} '
                     f'{100 * r["round_gap"]:7.3f}% {r["round_solves"]:8d}')
    _table(lines, result.get('dispersion'),
           'Default solve over dispersed initial states (uniform +-0.5 m, +-1 mm/s; ms)',
           f'{"case":6} {"alpha":>5} {"certified":>10} {"median":>8} {"p90":>8} {"max":>8}',
           lambda r: f'{r["case"]:6} {r["alpha"]:5.2f} {r["certified"]:4d} of '
                     f'{r["states"]:<3d} {r["median_ms"]:8.2f} {r["p90_ms"]:8.2f} '
                     f'{r["max_ms"]:8.2f}')
    _table(lines, result.get('port'),
           "Default solve next to the port (the authors' ACS, cvxpy U-step), same states and "
           'run (median ms)',
           f'{"figure":28} {"solves":>6} {"certified":>9} {"default":>8} {"port":>8} '
           f'{"port cert.":>10}',
           lambda r: f'{r["figure"]:28} {r["solves"]:6d} {r["certified"]:9d} '
                     f'{r["median_ms"]:8.2f} {r["port_median_ms"]:8.2f} '
                     f'{r["port_certified"]:10d}')
    _table(lines, result.get('sampled'),
           'Sampled method per plan, compiled problem (ms; confidence 1 - 1e-6, 20 000 fresh '
           "draws per plan; port: the cvxpy port's VP plan of the same states, in turn)",
           f'{"case":6} {"states":9} {"certified":>12} {"cost":>11} {"saved vs VP":>11} '
           f'{"median":>8} {"p90":>8} {"max":>8} {"first":>8} {"port":>8}',
           lambda r: f'{r["case"]:6} {r["states"]:9} {r["sample_certified"]:4d} of '
                     f'{r["count"]:<3d}   {r["cost"]:11.4e} {100 * r["saved_mean"]:10.1f}% '
                     f'{r["median_ms"]:8.2f} {r["p90_ms"]:8.2f} {r["max_ms"]:8.2f} '
                     f'{r["first_solve_ms"]:8.1f} {r["port_median_ms"]:8.2f}')
    _paragraph(lines, result.get('sampled_loop'), lambda loop: (
        f'Sampled method in the closed loop ({loop["episodes"]} dispersed beta episodes, alpha '
        f'0.15, carry, one process): re-plan median {loop["step_median_ms"]:.2f} ms, p90 '
        f'{loop["step_p90_ms"]:.2f} ms; {loop["episodes_per_s"]:.1f} episodes/s; satisfaction '
        f'{loop["satisfaction"]:.3f}, mean fuel {loop["mean_cost"]:.4e}'))
    _paragraph(lines, result.get('latency'), lambda lat: (
        f'Planner latency, state stamp to command receipt, {lat["runs"]} demo runs '
        f'({lat["steps"]} steps, two processes over DDS): median {lat["latency_median_ms"]:.2f} '
        f'ms, max {lat["latency_max_ms"]:.2f} ms; solve median {lat["solve_median_ms"]:.2f} ms, '
        f'max {lat["solve_max_ms"]:.2f} ms; {lat["successful_certified_runs"]}/{lat["runs"]} '
        'runs docked with every plan certified'))
    _paragraph(lines, result.get('logging'), lambda log: (
        'Simulator steps per second (lockstep, zero-command responder): '
        f'{log["without_log"]:.0f} without the MCAP log, {log["with_log"]:.0f} with it (one '
        f'chunk and fsync per step): {log["overhead_percent"]:.0f}% slower'))
    return '\n'.join(lines)


#: The proof figures of issue 15: (scenario, method, gap, time limit s, target s).
PROOFS = (('paper_gamma', 'vp', 1e-3, 120.0, 60.0), ('paper_beta', 'vp', 2.5e-3, 240.0, 120.0),
          ('paper_gamma', 'cantelli', 7e-3, 300.0, 300.0),
          ('paper_beta', 'cantelli', 1e-3, 120.0, None))


#: The wide dispersion of issue 15 (+-2 m, +-5 mm/s about ``paper_beta``'s state, seed 0):
#: states, ``prove`` time limit s.
WIDE = (12, 120.0)


def prove_figures() -> list[dict[str, Any]]:
    """
    Run :func:`ccoc_ros.solvers.proofs.prove.prove` on :data:`PROOFS` and the :data:`WIDE` states.

    The wide states are ``paper_beta`` from ``x0 + Dispersion('uniform', [2, 2, 2, 5e-3,
    5e-3, 5e-3]).sample(0, j)`` (scenario ``beta_wide_j``), at the default gap.

    Returns
    -------
    list of dict
        ``scenario, method, gap_asked, status, cost, lower_bound, gap, least_risk, nodes,
        time_s, target_s``.

    """
    from ccoc_ros.closed_loop.dispersion import Dispersion
    from ccoc_ros.solvers.proofs.prove import prove
    runs = [(name, compile_problem(load_scenario(name)), None, method, gap, limit, target)
            for name, method, gap, limit, target in PROOFS]
    beta = compile_problem(load_scenario('paper_beta'))
    wide = Dispersion('uniform', [2.0, 2.0, 2.0, 5e-3, 5e-3, 5e-3])
    count, limit = WIDE
    runs += [(f'beta_wide_{j}', beta, beta.scenario.x0 + wide.sample(0, j), 'vp', 1e-3, limit,
              limit) for j in range(count)]
    rows = []
    for name, problem, x0, method, gap, limit, target in runs:
        proof = prove(problem, x0=x0, method=method, gap=gap, time_limit=limit)
        rows.append({'scenario': name, 'method': method, 'gap_asked': gap,
                     **{k: v for k, v in proof.to_dict().items()
                        if k in ('status', 'cost', 'lower_bound', 'gap', 'least_risk', 'nodes',
                                 'time_s')},
                     'target_s': target})
    return rows


def format_proofs(rows: list[dict[str, Any]]) -> str:
    """Format :func:`prove_figures` as a table."""
    lines = ['Proofs (ccoc prove; one thread): certified cost and proven lower bound, or the '
             'least risk bound of the boxes that could hold a plan (- : every box empty)',
             f'{"scenario":13} {"method":9} {"asked":>7} {"status":11} {"cost":>12} '
             f'{"bound":>12} {"gap %":>7} {"box risk":>8} {"nodes":>6} {"time s":>7} '
             f'{"target":>7}']

    def number(value: Any, spec: str) -> str:
        width = int(spec.split('.')[0])
        return format(value, spec) if isinstance(value, float) else '-'.rjust(width)

    for r in rows:
        gap = None if r['gap'] is None else 100.0 * r['gap']
        lines.append(f'{r["scenario"]:13} {r["method"]:9} {r["gap_asked"]:7.1e} '
                     f'{r["status"]:11} {number(r["cost"], "12.6e")} '
                     f'{number(r["lower_bound"], "12.6e")} {number(gap, "7.3f")} '
                     f'{number(r["least_risk"], "8.5f")} {r["nodes"]:6d} '
                     f'{r["time_s"]:7.1f} {number(r["target_s"], "7.0f")}')
    return '\n'.join(lines)
