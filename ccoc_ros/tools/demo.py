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
Closed-loop demo: the simulator and the planner as two processes over DDS on loopback.

``python -m ccoc_ros.tools.demo [--scenario paper_gamma] [--out runs/demo] [--seed S]`` starts
``sim_node`` and ``planner_node`` (the same modules ``ros2 run`` starts), flies one episode in
lockstep, prints a per-step table and a verdict, and writes ``summary.json``, the simulator's
``episode.json`` and the planner's ``planner.jsonl`` to the output folder. The run gets its own
``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import time
from typing import Sequence

from ccoc_ros.analysis.stats import median_max
from ccoc_ros.bounds import names as bound_names
from ccoc_ros.model.scenario_file import config_dir


def ros_env(domain: int | None = None) -> dict[str, str]:
    """
    Environment for a ROS run that stays on this machine.

    Parameters
    ----------
    domain : int, optional
        ``ROS_DOMAIN_ID`` (default: the environment's, else random in 1..99).

    Returns
    -------
    dict

    """
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_STATIC_PEERS', None)
    env.pop('ROS_LOCALHOST_ONLY', None)
    if domain is not None:
        env['ROS_DOMAIN_ID'] = str(domain)
    elif 'ROS_DOMAIN_ID' not in env:
        env['ROS_DOMAIN_ID'] = str(random.SystemRandom().randrange(1, 100))
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env


def _stop(proc: subprocess.Popen, timeout: float = 10.0) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def run_demo(scenario: str, out: Path, *, seed: int = 0, timeout: float = 300.0,
             domain: int | None = None, quiet: bool = False, method: str = 'vp',
             plant: str = 'cwh') -> dict:
    """
    Fly one closed-loop episode with two node processes.

    Parameters
    ----------
    scenario : str
        Shipped name or YAML path.
    out : Path
        Output folder.
    seed : int
        Seed of the simulator's B(k) draws.
    timeout : float
        Wall-time limit of the episode, s.
    domain : int, optional
        ROS domain id (default: random).
    quiet : bool
        Do not print the table.
    method : str
        The planner's ``method`` parameter (``vp``, ``sampled``, ...).
    plant : str
        The simulator's ``plant`` parameter (``cwh``, ``basilisk``).

    Returns
    -------
    dict
        The summary written to ``summary.json``.

    """
    out.mkdir(parents=True, exist_ok=True)
    episode_file, report_file, log_file = (out / 'episode.json', out / 'planner.jsonl',
                                           out / 'log.mcap')
    for f in (episode_file, report_file, log_file):
        f.unlink(missing_ok=True)
    env = ros_env(domain)
    cfg = config_dir()
    planner = subprocess.Popen(
        [sys.executable, '-m', 'ccoc_ros.ros.planner_node', '--ros-args',
         '--params-file', str(cfg / 'planner.yaml'), '-p', f'scenario:={scenario}',
         '-p', f'report_file:={report_file}', '-p', f'method:={method}'], env=env)
    sim = subprocess.Popen(
        [sys.executable, '-m', 'ccoc_ros.ros.sim_node', '--ros-args',
         '--params-file', str(cfg / 'sim.yaml'), '-p', f'scenario:={scenario}',
         '-p', f'seed:={seed}', '-p', f'result_file:={episode_file}',
         '-p', f'log_file:={log_file}', '-p', f'plant:={plant}'], env=env)
    start = time.monotonic()
    try:
        sim.wait(timeout)
    except subprocess.TimeoutExpired:
        pass
    finally:
        sim_rc = _stop(sim)
        planner_rc = _stop(planner)
    if not episode_file.exists():
        raise RuntimeError(f'the simulator wrote no result (exit {sim_rc}); '
                           f'planner exit {planner_rc}')
    episode = json.loads(episode_file.read_text())['episodes'][0]
    decisions = [json.loads(line) for line in report_file.read_text().splitlines() if line]
    solve = [d['solve_time_ms'] for d in decisions]
    lat = [s['latency_ms'] for s in episode['per_step'] if s['latency_ms'] is not None]
    summary = {
        'scenario': scenario, 'seed': seed, 'plant': plant,
        'ros_domain_id': int(env['ROS_DOMAIN_ID']),
        'success': bool(episode['success']), 'docked': bool(episode['docked']),
        'steps': episode['steps'], 'cost': episode['cost'],
        'constraints_held': episode['constraints_held'],
        'certified_steps': sum(d['certified'] for d in decisions),
        'all_certified': bool(decisions) and all(d['certified'] for d in decisions)
        and len(decisions) == episode['steps'],
        'solve_time_ms': median_max(solve, empty=float('nan')),
        'latency_ms': median_max(lat, empty=float('nan')),
        'timed_out_steps': sum(s['timed_out'] for s in episode['per_step']),
        'wall_time_s': time.monotonic() - start,
        'exit_codes': {'sim': sim_rc, 'planner': planner_rc},
    }
    if log_file.exists():
        from ccoc_ros.tools.report import load_run, write_report
        summary['log'] = str(log_file)
        summary['report'] = {k: str(v) for k, v in write_report(load_run(log_file), out).items()}
    (out / 'summary.json').write_text(json.dumps(summary, indent=2))
    if not quiet:
        print(format_table(episode, decisions, summary))
    return summary


def format_table(episode: dict, decisions: list[dict], summary: dict) -> str:
    """Per-step table and verdict of one demo episode."""
    by_step = {d['step']: d for d in decisions}
    lines = [f'{"k":>2} {"x [m]":>8} {"y [m]":>8} {"z [m]":>8} {"dv_x":>9} {"dv_y":>9} '
             f'{"dv_z":>9} {"solve ms":>8} {"lat ms":>7} {"cert":>5} {"risk spent":>10} '
             f'{"risk plan":>9} {"held":>5}']
    for s in episode['per_step']:
        d = by_step.get(s['step'], {})
        x, u = s['state'], s['applied']
        lines.append(
            f'{s["step"]:2d} {x[0]:8.3f} {x[1]:8.3f} {x[2]:8.3f} {u[0]:+9.5f} {u[1]:+9.5f} '
            f'{u[2]:+9.5f} {d.get("solve_time_ms", float("nan")):8.2f} '
            f'{s["latency_ms"] if s["latency_ms"] is not None else float("nan"):7.2f} '
            f'{"yes" if d.get("certified") else "NO":>5} '
            f'{d.get("risk_spent", float("nan")):10.4g} '
            f'{d.get("risk_planned", float("nan")):9.4g} {"yes" if all(s["held"]) else "NO":>5}')
    final = episode['per_step'][-1]['next_state'] if episode['per_step'] else [float('nan')] * 3
    lines.append(f'final state x={final[0]:.3f} y={final[1]:.3f} z={final[2]:.3f} m, '
                 f'v=({final[3]:.4f}, {final[4]:.4f}, {final[5]:.4f}) m/s')
    verdict = 'SUCCESS' if summary['success'] and summary['all_certified'] else 'FAILURE'
    lines.append(
        f'{verdict}: docked={summary["docked"]}, constraints held at every step='
        f'{all(summary["constraints_held"])}, all certified={summary["all_certified"]}, '
        f'cost={summary["cost"]:.4e}, solve median/max={summary["solve_time_ms"]["median"]:.2f}/'
        f'{summary["solve_time_ms"]["max"]:.2f} ms, latency median/max='
        f'{summary["latency_ms"]["median"]:.2f}/{summary["latency_ms"]["max"]:.2f} ms')
    return '\n'.join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m ccoc_ros.tools.demo`` (``make demo``)."""
    parser = argparse.ArgumentParser(prog='ccoc-demo', description=__doc__.splitlines()[1])
    parser.add_argument('--scenario', default=None,
                        help='shipped name or YAML path (default: paper_gamma; with --plant '
                        'basilisk paper_beta, whose B(k) reads as a scaled impulse)')
    parser.add_argument('--out', type=Path, default=Path('runs/demo'))
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--timeout', type=float, default=300.0)
    parser.add_argument('--method', default='vp', choices=bound_names(),
                        help="the planner's method (sampled: certified by fresh draws)")
    parser.add_argument('--plant', default='cwh', choices=['cwh', 'basilisk'],
                        help="what the simulator flies: cwh (the planner's model) or basilisk")
    args = parser.parse_args(argv)
    scenario = args.scenario or ('paper_beta' if args.plant == 'basilisk' else 'paper_gamma')
    try:
        summary = run_demo(scenario, args.out, seed=args.seed, timeout=args.timeout,
                           method=args.method, plant=args.plant)
    except (RuntimeError, OSError) as exc:
        sys.stderr.write(f'demo failed: {exc}\n')
        return 1
    print(f'wrote {args.out / "summary.json"}')
    return 0 if summary['success'] and summary['all_certified'] else 1


if __name__ == '__main__':
    sys.exit(main())
