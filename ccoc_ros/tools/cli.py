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
Command line: ``ccoc solve | paper | bench | closed-loop | campaign | replan | report | log``.

Bad input exits with status 2 and one line on stderr (no traceback).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys
from typing import Any, Callable, NoReturn, Sequence

from ccoc_ros.errors import CcocError
import numpy as np

#: ``ccoc solve``'s time box of the lower bound, s (``--lower-bound-time``).
LOWER_BOUND_BOX = 2.0


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2
        sys.stderr.write(f'ccoc: error: {message}\n')
        raise SystemExit(2)


def _typed(convert: Callable[[str], Any], expected: str,
           accept: Callable[[Any], Any] = lambda value: True,
           refused: str | None = None) -> Callable[[str], Any]:
    """Make an argparse type: ``convert`` the text, then refuse it unless ``accept`` holds."""
    def parse(text: str) -> Any:
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'expected {expected}, got {text!r}') from None
        if not accept(value):
            raise argparse.ArgumentTypeError(f'expected {refused or expected}, got {text!r}')
        return value
    return parse


_positive_int = _typed(int, 'a positive integer', lambda value: value >= 1)
_float = _typed(float, 'a number', np.isfinite, 'a finite number')
# A campaign's episode table stores the seed as int64.
_seed = _typed(int, 'an integer in [0, 2^63)', lambda value: 0 <= value < 2**63)
_int = _typed(int, 'an integer')
_fraction = _typed(float, 'a number in (0, 1)', lambda value: 0.0 < value < 1.0)
_seconds = _typed(float, 'a positive number of seconds',
                  lambda value: np.isfinite(value) and value > 0.0)


def _seconds_or_none(text: str) -> float | None:
    """Parse a positive number of seconds, or ``none``."""
    return None if text.strip().lower() == 'none' else _seconds(text)


def build_parser() -> argparse.ArgumentParser:
    """Build the ``ccoc`` argument parser."""
    from ccoc_ros.closed_loop.settings import add_flags
    from ccoc_ros.solvers.result import Method
    parser = _Parser(
        prog='ccoc',
        description='Chance-constrained control with a random control matrix.')
    sub = parser.add_subparsers(dest='command', required=True, parser_class=_Parser)
    p = sub.add_parser('solve', help='solve a scenario')
    p.add_argument('scenario', help='YAML file or shipped name (paper_gamma, paper_beta)')
    p.add_argument('--method', choices=[m.value for m in Method], default='vp')
    add_flags(p, skip=('method', 'risk_mode', 'lower_bound'))
    p.add_argument('--lower-bound', choices=['on', 'off'], default='on', dest='bound_plan',
                   help='VP and Cantelli joint plans: a sound lower bound on the global '
                   'optimum and the gap (convex relaxation, ~25-45 ms on the paper cases; '
                   'default: on)')
    p.add_argument('--lower-bound-time', type=_seconds_or_none, default=LOWER_BOUND_BOX,
                   metavar='S', help=f'time box of the bound, s (default: {LOWER_BOUND_BOX:g}; '
                   'none: no box): past it the bound is looser, still sound, '
                   'and says so')
    p.add_argument('--samples-from', type=Path, metavar='FILE',
                   help='recorded multipliers for the sampled method: an MCAP log of sim_node '
                   '(/sim/b_multipliers), a .npy array or a Parquet table')
    p.add_argument('--mc', type=_positive_int, metavar='N',
                   help='validate with N Monte Carlo trajectories')
    p.add_argument(
        '--seed',
        type=_int,
        default=0,
        help='seed of the scenario approach and Monte Carlo')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p = sub.add_parser('prove', help='prove a plan globally optimal (branch-and-bound)')
    p.add_argument('scenario', help='YAML file or shipped name (paper_gamma, paper_beta)')
    p.add_argument('--method', choices=['vp', 'cantelli'], default='vp')
    p.add_argument('--alpha', type=_fraction, metavar='A',
                   help="joint violation level (default: the scenario's)")
    p.add_argument('--gap', type=_fraction, default=1e-3, metavar='G',
                   help='relative gap at which the proof stops (default: 1e-3)')
    p.add_argument('--time-limit', type=_seconds, default=60.0, metavar='S',
                   help='wall time, s (default: 60): then the best plan and bound so far')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p = sub.add_parser('paper', help="rerun the paper's experiments: table and figures")
    p.add_argument('--out', type=Path, default=Path('runs/paper'), help='output folder')
    p.add_argument('--mc', type=_positive_int, default=100_000, metavar='N')
    p.add_argument('--repeats', type=_positive_int, default=20)
    p.add_argument('--draws', type=_positive_int, default=20,
                   help='scenario-approach sample draws')
    p = sub.add_parser('bench', help='solve-time benchmark')
    p.add_argument('--repeats', type=_positive_int, default=50)
    p.add_argument('--latency-runs', type=_int, default=3, metavar='N',
                   help='closed-loop demo runs (two node processes) for the latency '
                   'figures; 0 skips')
    p.add_argument('--only', choices=['all', 'solve', 'campaign', 'compare', 'prove',
                                      'plant', 'headroom', 'model_check', 'widen'],
                   default='all',
                   help='solve: the solve-time and latency figures; campaign: the campaign '
                   'throughput (in process, 1 and 2 workers); compare: the cells of a sweep '
                   'campaign on the same episodes (sampled against VP, about a minute); '
                   'prove: the proofs of the paper cases (about 3 minutes); plant: the '
                   'Basilisk plant (step time, agreement with CWH, drift; about 20 s); '
                   'headroom: the sampled plans against the sample-average optimum of a '
                   'general NLP solver (about 2 minutes); model_check: its false alarms, '
                   'detection delays and cost (--lives; about 10 minutes at 1000); widen: '
                   'report against widen under a 10%% efficiency loss, node lives (--lives, '
                   'default 10 here; about 15 minutes); all: solve, campaign, compare, plant '
                   'and headroom')
    p.add_argument('--campaign', default='paper_beta_dispersed', metavar='FILE',
                   help='campaign of the throughput figures (file or shipped name)')
    p.add_argument('--campaign-episodes', type=_positive_int, default=400, metavar='N',
                   help='episodes per throughput measurement')
    p.add_argument('--compare', default='paper_beta_sampled_vs_vp', metavar='FILE',
                   help='campaign of the comparison figures (file or shipped name)')
    p.add_argument('--compare-episodes', type=_positive_int, default=200, metavar='N',
                   help='episodes per cell of the comparison')
    p.add_argument('--lives', type=_positive_int, metavar='N',
                   help='model_check: lives per fault of the detection figures (default '
                   '1000); widen: lives per cell (default 10)')
    p.add_argument('--fault-step', type=_int, default=0, metavar='K',
                   help='widen: the step of every episode the efficiency loss starts at')
    p.add_argument('--warm', type=_positive_int, metavar='N',
                   help='widen: feed the check N calibration episodes of random commands '
                   'first, then fly 200 episodes, VP and sampled (sampled certifies on '
                   'observed rows once it has enough; about 10 minutes at 2000)')
    p.add_argument('--json', action='store_true')
    p = sub.add_parser('closed-loop', help='Monte Carlo of the receding-horizon planner (no ROS)')
    p.add_argument('scenario', help='YAML file or shipped name')
    p.add_argument('--episodes', type=_positive_int, default=500)
    p.add_argument('--seed', type=_int, default=0)
    add_flags(p)
    p.add_argument('--samples-from', type=Path, metavar='FILE',
                   help='recorded multipliers for the sampled method (as ccoc solve)')
    p.add_argument('--dispersion', choices=['none', 'uniform', 'normal'], default='none',
                   help='initial-state dispersion of the episodes')
    p.add_argument('--spread', type=_float, nargs='+', metavar='W',
                   help='per state component: half-widths (uniform) or standard deviations '
                   '(normal), in m and m/s')
    p.add_argument('--plant', choices=['cwh', 'basilisk'], default='cwh',
                   help="what the simulator flies: cwh (the planner's model) or basilisk "
                   '(chief and deputy integrated by Basilisk, the same draws of B(k))')
    p.add_argument('--thruster-efficiency', '--fault-efficiency', dest='fault_efficiency',
                   type=_float, default=1.0, metavar='E',
                   help='world fault: every multiplier of B(k) scaled (0.9: 10%% less delta-v)')
    p.add_argument('--fault-variance', type=_float, default=1.0, metavar='V',
                   help='world fault: the variance of the multipliers scaled')
    p.add_argument('--stuck-axis', type=_int, default=-1, metavar='J',
                   help='world fault: input column J delivers nothing')
    p.add_argument('--fault-family', default='model', choices=['model', 'uniform', 'two_point'],
                   help='world fault: the law of the multipliers (the same mean and variance)')
    p.add_argument('--fault-step', type=_int, default=0, metavar='K',
                   help='world fault: the first step (0-based) it acts on')
    p.add_argument('--json', action='store_true')
    p = sub.add_parser('campaign', help='Monte Carlo campaign on dask.distributed (resumable)')
    p.add_argument('file', help='campaign YAML file or shipped name (paper_beta_dispersed)')
    p.add_argument('--out', type=Path, required=True,
                   help='output folder; the same command with the same folder resumes')
    p.add_argument('--episodes', type=_positive_int, metavar='N',
                   help="episodes per cell (default: the file's)")
    p.add_argument('--workers', type=_positive_int, metavar='W',
                   help='LocalCluster worker processes (default: the cores available)')
    p.add_argument('--scheduler', metavar='ADDR',
                   help='a running dask scheduler to use instead, e.g. tcp://host:8786')
    p.add_argument('--seed', type=_seed, metavar='S',
                   help="campaign seed, 0 <= S < 2^63 (default: the file's)")
    p.add_argument('--quiet', action='store_true', help='no progress bar, no status lines')
    p.add_argument('--json', action='store_true', help='print summary.json')
    p = sub.add_parser('replan', help='re-plan the logged states offline, compare the commands')
    p.add_argument('log', type=Path, help='MCAP log written by sim_node (a file, or the bag '
                   'directory of a split log)')
    add_flags(p)
    p.add_argument('--tol', type=_float, default=1e-7, help='largest difference accepted, m/s')
    p.add_argument('--json', action='store_true')
    p = sub.add_parser('report', help='figures and summary of a logged run')
    p.add_argument('log', type=Path, help='MCAP log written by sim_node (a file, or the bag '
                   'directory of a split log)')
    p.add_argument('--out', type=Path, help='output folder (default: beside the log)')
    p = sub.add_parser('log', help='run logs: recover a cut-off one')
    log = p.add_subparsers(dest='log_command', required=True, parser_class=_Parser)
    p = log.add_parser('recover', help='rewrite a cut-off log (hard kill, full disk) as a '
                       'finalised rosbag2 MCAP file')
    p.add_argument('input', type=Path, help='the MCAP log, or the bag directory of a split log '
                   '(only read)')
    p.add_argument('output', type=Path, help='the file (a split log: the bag directory) to '
                   'write (never overwritten)')
    return parser


def _draws(args: argparse.Namespace, scenario: Any) -> np.ndarray | None:
    """Read the recorded multipliers of ``--samples-from`` (None without it)."""
    if args.samples_from is None:
        return None
    from ccoc_ros.logs.multipliers import load_multipliers
    return load_multipliers(args.samples_from, scenario.horizon, scenario.model.dims[2])


def _solve(args: argparse.Namespace) -> int:
    from ccoc_ros import load_scenario, monte_carlo, solve
    from ccoc_ros.analysis.montecarlo import check_samples
    sc = load_scenario(args.scenario)
    if args.mc:     # before the solve: a budget that is too large fails at once
        check_samples(sc, args.mc, where='--mc')
    from ccoc_ros.closed_loop.settings import from_args
    # The table's settings with their defaults; the method is solve's own (baselines too).
    cfg = from_args(args, method='vp')
    # A lower bound on the global optimum comes with every VP/Cantelli joint plan here (the
    # planner's default is off, the hot path): --lower-bound off skips it.
    bounded = args.bound_plan == 'on'
    sol = solve(sc, method=args.method, allocation=cfg.allocation, alpha=cfg.alpha,
                seed=args.seed, max_iterations=cfg.max_iterations, time_limit=cfg.time_limit,
                confidence=cfg.confidence, samples=cfg.samples, draws=_draws(args, sc),
                lower_bound=bounded, lower_bound_time=args.lower_bound_time)
    out = sol.to_dict()
    if args.mc and sol.ok:
        out['mc'] = monte_carlo(sc, sol.inputs, samples=args.mc, seed=args.seed).to_dict()
    elif args.mc:
        out['mc'] = None
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f'scenario   {sc.name} (N={sc.horizon}, {sc.num_halfspaces} half-spaces, '
            f'alpha={sol.alpha:g})')
        print(
            f'method     {sol.method.value}' + (
                f', {sol.allocation.value} allocation' if sol.allocation else ''))
        print(f'status     {sol.status.value}{" (" + sol.reason + ")" if sol.reason else ""}')
        print(f'certified  {sol.certified}')
        if sol.ok:
            print(f'cost       {sol.cost:.6e}')
            print(f'risk bound {sol.risk_bound:.6g} ({_certificate_text(sol)})')
            if np.isfinite(sol.lower_bound):
                stopped = ('; stopped by the --lower-bound-time box: looser than its steps '
                           'would give' if sol.extra.get('lower_bound_stopped') else '')
                print(f'lower bound {sol.lower_bound:.6e} on the global optimum: the plan is '
                      f'within {100 * sol.gap:.2f}% of it (convex relaxation, '
                      f"{sol.extra['lower_bound_time_s']:.2f} s{stopped})")
            print(f'iterations {sol.iterations}')
            print(f'solve time {sol.solve_time_s * 1e3:.2f} ms')
            print(
                'inputs     ' +
                '\n           '.join(
                    ' '.join(
                        f'{v:+.6f}' for v in row) for row in sol.inputs))
            if out.get('mc'):
                mc = out['mc']
                print(f'MC         {mc["satisfaction"]:.5f} of {mc["samples"]} trajectories '
                      f'[{mc["ci_low"]:.5f}, {mc["ci_high"]:.5f}] (95% CI)')
    return 0 if sol.ok else 1


def _prove(args: argparse.Namespace) -> int:
    from ccoc_ros import compile_problem, load_scenario
    from ccoc_ros.solvers.proofs.prove import prove, ProofStatus
    sc = load_scenario(args.scenario)
    proof = prove(compile_problem(sc), method=args.method, alpha=args.alpha, gap=args.gap,
                  time_limit=args.time_limit)
    if args.json:
        print(json.dumps(proof.to_dict()))
    else:
        sol = proof.solution
        print(f'scenario    {sc.name} (N={sc.horizon}, alpha={sol.alpha:g}), {args.method}')
        print(f'status      {proof.status.value}')
        if proof.status is ProofStatus.INFEASIBLE:
            print(f'proof       {proof.reason} (alpha = {sol.alpha:g})')
        elif not sol.ok and math.isfinite(proof.least_risk):
            print(f'box risk    >= {proof.least_risk:.6g} in every box that could hold a plan, so '
                  f'far (no plan found, none ruled out)')
        if sol.ok:
            print(f'cost        {sol.cost:.7e} (certified plan)')
            print(f'bound       {proof.lower_bound:.7e} (no certified plan costs less)')
            print(f'gap         {100 * proof.gap:.4f}% (asked {100 * args.gap:g}%)')
        print(f'nodes       {proof.nodes}')
        print(f'time        {proof.time_s:.1f} s')
    return 1 if proof.status is ProofStatus.TIME_LIMIT else 0     # a proof either way


def _certificate_text(sol: Any) -> str:
    """Say what certifies a plan, in words."""
    ex = sol.extra
    if sol.certificate_name == 'sampled':
        return (f"sampled: Clopper-Pearson at confidence {ex['confidence']:g} on "
                f"{ex['samples']} fresh draws, {ex['violations']} violating")
    note = f"; {ex['note']}" if 'fallback' in ex and 'note' in ex else ''
    return f'{sol.certificate_name} bound{note}'


def _replan(args: argparse.Namespace) -> int:
    from ccoc_ros.tools.report import load_run, replan
    run = load_run(args.log)
    from ccoc_ros.closed_loop.settings import from_args
    rows = replan(run, from_args(args), tol=args.tol)
    if args.json:
        print(json.dumps(rows))
    else:
        print(f'{"step":>4} {"logged command [m/s]":>36} {"re-planned [m/s]":>36} {"diff":>9}')
        for r in rows:
            logged = ' '.join(f'{v:+.6f}' for v in r['logged']) if r['logged'] else '(none)'
            print(f'{r["step"]:4d} {logged:>36} '
                  f'{" ".join(f"{v:+.6f}" for v in r["replanned"]):>36} {r["difference"]:9.2e}')
        same = sum(r['match'] for r in rows)
        print(f'{same} of {len(rows)} commands identical within {args.tol:g} m/s')
        from ccoc_ros.tools.report import model_check_log
        print(f'logged world:  {model_check_log(run, from_args(args))[-1].describe()}')
    return 0 if all(r['match'] for r in rows) else 1


def _report(args: argparse.Namespace) -> int:
    from ccoc_ros.tools.report import load_run, summary, write_report
    run = load_run(args.log)
    paths = write_report(run, args.out or args.log.parent)
    data = summary(run)
    print(f'{run.scenario.name}: {"success" if data["success"] else "FAILURE"}, '
          f'{data["steps"]} steps, cost {data["cost"]:.4e}, '
          f'{data["certified_steps"]} certified')
    for path in paths.values():
        print(f'wrote {path}')
    return 0


def _fault(args: argparse.Namespace, sc: Any) -> Any:
    """Build the world fault of the closed-loop flags; errors name the flag."""
    from ccoc_ros.closed_loop.world import WorldFault
    from ccoc_ros.errors import ConfigError
    flags = {'fault.efficiency': '--thruster-efficiency', 'fault.variance': '--fault-variance',
             'fault.stuck_axis': '--stuck-axis', 'fault.family': '--fault-family',
             'fault.step': '--fault-step'}
    try:
        fault = WorldFault(efficiency=args.fault_efficiency, variance=args.fault_variance,
                           stuck_axis=args.stuck_axis, family=args.fault_family,
                           step=args.fault_step)
        fault.check(sc)
    except ConfigError as exc:
        given = [flag for flag, value, default in (
            ('--thruster-efficiency', args.fault_efficiency, 1.0),
            ('--fault-variance', args.fault_variance, 1.0), ('--stuck-axis', args.stuck_axis, -1),
            ('--fault-family', args.fault_family, 'model')) if value != default]
        where = flags.get(exc.field, exc.field) if exc.field != 'fault' else ', '.join(given)
        raise ConfigError(where, exc.detail) from None
    return fault


def _closed_loop(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from ccoc_ros import load_scenario
    from ccoc_ros.closed_loop.dispersion import Dispersion
    from ccoc_ros.closed_loop.episode import closed_loop
    from ccoc_ros.closed_loop.settings import from_args
    from ccoc_ros.errors import ConfigError
    sc = load_scenario(args.scenario)
    dispersion = None
    if args.dispersion != 'none':
        if not args.spread:
            raise ConfigError('--spread', f'--dispersion {args.dispersion} needs --spread with '
                              f'{sc.n} values (one per state component)')
        dispersion = Dispersion(args.dispersion, args.spread)
    elif args.spread:
        raise ConfigError('--spread', 'needs --dispersion uniform or normal')
    config = from_args(args)
    fault = _fault(args, sc)
    res = closed_loop(sc, episodes=args.episodes, seed=args.seed, config=config,
                      dispersion=dispersion, draws=_draws(args, sc), plant=args.plant,
                      fault=fault)
    if args.json:
        print(json.dumps(asdict(res)))
        return 0
    print(f'scenario       {sc.name}, {res.episodes} episodes, {config.method.value}/'
          f'{config.allocation.value}, risk {config.risk_mode.value}, plant {res.plant}, '
          f'fault {fault.describe()}')
    print(f'satisfaction   {res.satisfaction:.4f} [{res.ci_low:.4f}, {res.ci_high:.4f}] (95% CI)')
    if dispersion is not None:
        print(f'initial state  {sc.x0.tolist()} + {args.dispersion} '
              f'{dispersion.width.tolist()}')
    print(f'steps          {res.certified_steps} certified, {res.fallback_steps} fallbacks '
          f'({res.fallback_proven} with a proof that no certified plan exists)')
    for why in res.fallbacks:
        print(f'  fallback     {why}')
    print(f'cost           closed loop mean {res.mean_cost:.4e}, '
          f'open loop {res.open_loop_cost:.4e}')
    print(f'solve time     median {res.solve_time_ms["median"]:.2f} ms, '
          f'max {res.solve_time_ms["max"]:.2f} ms')
    print(f'step time      median {res.step_time_ms["median"]:.3f} ms, '
          f'max {res.step_time_ms["max"]:.3f} ms (simulator: draw and plant)')
    check = res.model_check
    if check['off']:
        print(f'model check    off: {check["off"]}')
    else:
        after = check['rejected_after']
        print(f'model check    rejected in {check["rejected"]} of {check["checked"]} episodes'
              + (f' after {after["median"]:g} transitions (median; 95th percentile '
                 f'{after["p95"]:g})' if after else '')
              + (': ' + ', '.join(f'{k} {v}' for k, v in check['causes'].items())
                 if check['causes'] else '') + f'; suspect in {check["suspect"]}')
    if config.solve_deadline is not None:
        worst = ('' if res.worst_overrun_s is None
                 else f', worst overrun {res.worst_overrun_s * 1e3:.2f} ms')
        print(f'deadline       {config.solve_deadline * 1e3:.2f} ms: '
              f'{res.deadline_misses} of {res.replans} re-plans '
              f'missed it{worst}')
    return 0


def _bench(args: argparse.Namespace) -> int:
    from ccoc_ros.tools.bench import format_bench, run_bench
    result: dict[str, Any] = {}
    text = []
    if args.only in ('all', 'solve'):
        result = run_bench(repeats=args.repeats, latency_runs=args.latency_runs)
        text.append(format_bench(result))
    if args.only in ('all', 'campaign'):
        from ccoc_ros.campaign.bench import campaign_throughput, format_throughput
        result['campaign'] = campaign_throughput(args.campaign, episodes=args.campaign_episodes)
        text.append(format_throughput(result['campaign']))
    if args.only in ('all', 'compare'):
        from ccoc_ros.campaign.bench import campaign_comparison, format_comparison
        result['comparison'] = campaign_comparison(args.compare, episodes=args.compare_episodes)
        text.append(format_comparison(result['comparison']))
    if args.only in ('all', 'plant'):
        from ccoc_ros.tools.bench_plant import format_plant, plant_figures
        result['plant'] = plant_figures()
        text.append(format_plant(result['plant']))
    if args.only in ('all', 'headroom'):
        from ccoc_ros.tools.bench_headroom import format_headroom, headroom_figures
        result['headroom'] = headroom_figures()
        text.append(format_headroom(result['headroom']))
    if args.only == 'model_check':
        from ccoc_ros.tools.bench_model_check import format_model_check, model_check_figures
        result['model_check'] = model_check_figures(lives=args.lives or 1000)
        text.append(format_model_check(result['model_check']))
    if args.only == 'widen' and args.warm:
        from ccoc_ros.tools.bench_model_check import format_warm, widen_warm
        result['widen_warm'] = widen_warm(warm=args.warm)
        text.append(format_warm(result['widen_warm']))
    elif args.only == 'widen':
        from ccoc_ros.tools.bench_model_check import format_widen, widen_lives
        result['widen'] = widen_lives(lives=args.lives or 10, fault_step=args.fault_step)
        text.append(format_widen(result['widen']))
    if args.only == 'prove':
        from ccoc_ros.tools.bench import format_proofs, prove_figures
        result['proofs'] = prove_figures()
        text.append(format_proofs(result['proofs']))
    print(json.dumps(result) if args.json else '\n\n'.join(text))
    return 0


def _empty_out(tokens: Sequence[str]) -> bool:
    """Tell whether a command line gives ``--out ''`` (a Path of '' is '.', the working folder)."""
    for i, token in enumerate(tokens):
        name, eq, value = token.partition('=')
        if len(name) > 3 and '--out'.startswith(name):
            if (value if eq else (tokens[i + 1] if i + 1 < len(tokens) else 'x')).strip() == '':
                return True
    return False


def _campaign(args: argparse.Namespace, argv: Sequence[str] | None) -> int:
    import signal

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt(signal.Signals(signum).name)

    # SIGTERM as early as possible: from here on, any signal is exit 130 and one line.
    old = signal.signal(signal.SIGTERM, interrupt)
    try:
        return _campaign_run(args, argv)
    except KeyboardInterrupt as exc:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        name = exc.args[0] if exc.args and exc.args[0] else 'SIGINT'
        sys.stderr.write(f'ccoc: interrupted ({name}); run the same command to start or '
                         'resume\n')
        return 130
    finally:
        signal.signal(signal.SIGTERM, old)
        if 'distributed' in sys.modules:    # dask's exit hooks log too: the line said it all
            import logging
            for name in ('distributed', 'asyncio'):     # asyncio: a nanny cut off mid-start
                logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def _campaign_run(args: argparse.Namespace, argv: Sequence[str] | None) -> int:
    from ccoc_ros.errors import CampaignError, ConfigError
    command = ['ccoc', *(sys.argv[1:] if argv is None else argv)]
    if _empty_out(command[1:]):
        raise ConfigError('--out', 'expected a folder, got an empty path')
    from ccoc_ros.campaign.config import load_campaign
    from ccoc_ros.campaign.runner import run_campaign
    campaign = load_campaign(args.file, episodes=args.episodes, seed=args.seed)

    def say(line: str) -> None:
        if not args.quiet:
            sys.stderr.write(f'ccoc campaign: {line}\n')

    try:
        run = run_campaign(campaign, args.out, workers=args.workers, scheduler=args.scheduler,
                           quiet=args.quiet, say=say,
                           source={'file': str(args.file), 'command': command})
    except CampaignError as exc:
        sys.stderr.write(f'ccoc: {"" if exc.interrupted else "error: "}{exc}\n')
        return 130 if exc.interrupted else 1
    s = run.summary
    if args.json:
        print(json.dumps(s))
        return 0
    print(f'campaign       {s["campaign"]}: {s["scenario"]}, {s["episodes"]} episodes in '
          f'{len(s["cells"])} cells, seed {s["seed"]}')
    print(f'satisfaction   {s["satisfaction"]:.4f} [{s["ci_low"]:.4f}, {s["ci_high"]:.4f}] '
          '(95% CI)')
    for c in s['cells'] if len(s['cells']) > 1 else []:
        print(f'  cell {c["cell"]:<4} {c["label"]:<28} {c["satisfaction"]:.4f} '
              f'[{c["ci_low"]:.4f}, {c["ci_high"]:.4f}] target {c["target"]:.4f}, mean cost '
              f'{c["mean_cost"]:.4e}'
              + ('' if c['cell'] == s['cells'][0]['cell'] or c.get('fuel_vs_cell0') is None
                 else f' ({100 * c["fuel_vs_cell0"]:+.2f}% vs cell 0, same episodes)'))
    print(f'steps          {s["certified_steps"]} certified, {s["fallback_steps"]} fallbacks '
          f'({s["fallback_proven"]} with a proof that no certified plan exists)')
    print(f'cost           mean {s["mean_cost"]:.4e}')
    print(f'wall time      {s["wall_time_s"]:.1f} s, {s["workers"]} workers, '
          f'{run.flown} chunks flown, {run.resumed} resumed')
    print(f'wrote          {args.out}/ (episodes.parquet, summary.json, summary.md, figures)')
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ccoc`` console script."""
    args = build_parser().parse_args(argv)
    try:
        if args.command == 'solve':
            return _solve(args)
        if args.command == 'prove':
            return _prove(args)
        if args.command == 'paper':
            from ccoc_ros.tools.paper import write_paper
            paths = write_paper(args.out, mc_samples=args.mc, repeats=args.repeats,
                                scenario_draws=args.draws)
            print(paths['markdown'].read_text())
            for kind, path in paths.items():
                print(f'wrote {path}')
            return 0
        if args.command == 'closed-loop':
            return _closed_loop(args)
        if args.command == 'campaign':
            return _campaign(args, argv)
        if args.command == 'replan':
            return _replan(args)
        if args.command == 'report':
            return _report(args)
        if args.command == 'log':        # log recover
            from ccoc_ros.logs.recover import recover
            print(recover(args.input, args.output).summary())
            return 0
        return _bench(args)
    except CcocError as exc:
        sys.stderr.write(f'ccoc: error: {exc}\n')
        return 2
    except OSError as exc:
        sys.stderr.write(f'ccoc: error: {exc}\n')
        return 2


if __name__ == '__main__':
    sys.exit(main())
