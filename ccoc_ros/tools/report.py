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
Reading a simulator log back: audit, re-plan check and the run report (figures and summary).

``load_run`` decodes a log written by ``sim_node`` (states, commands as received and applied,
sampled multipliers, planner diagnostics, the scenario it ran) and re-simulates the episode
from the logged multipliers, which also gives the final state. ``replan`` feeds the logged
states to a fresh planner and compares its commands with the logged ones. ``write_report``
draws the figures and writes ``summary.md`` and ``summary.json``.
"""

from __future__ import annotations

from dataclasses import dataclass
import json
import os
from pathlib import Path
from typing import Any

from ccoc_ros.analysis.stats import median_max
from ccoc_ros.errors import ConfigError
from ccoc_ros.logs.reader import decode, read_messages, read_metadata
from ccoc_ros.model.problem import InputSetKind, plan_cost, Scenario
from ccoc_ros.model.scenario_file import load_scenario
from ccoc_ros.model.targets import projected_outline
from ccoc_ros.yaml_reader import parse_yaml
import numpy as np


@dataclass(frozen=True)
class RunLog:
    """
    One episode decoded from a log (the first episode when there are several).

    Attributes
    ----------
    scenario : Scenario
    states : ndarray, shape (K + 1, n)
        Logged states ``x(0) .. x(K)`` (``x(K)`` re-simulated when the log lacks it).
    received : dict
        Step -> command as received (m/s), shape (m,).
    applied : ndarray, shape (K, m)
        Commands after saturation.
    multipliers : ndarray, shape (K, p)
        Sampled coordinates of ``B(k)``.
    diagnostics : dict
        Step -> the planner's diagnostic values for that step (a log cut short may hold the
        decision of a step that was never applied).
    audit_error : float
        Largest one-step residual between logged states and the dynamics driven by the logged
        multipliers and inputs (m, m/s); zero without process noise.
    held : list of list of bool
        Per step ``1 .. K``: which half-spaces held.

    """

    scenario: Scenario
    states: np.ndarray
    received: dict[int, np.ndarray]
    applied: np.ndarray
    multipliers: np.ndarray
    diagnostics: dict[int, dict[str, str]]
    audit_error: float
    held: list[list[bool]]

    @property
    def steps(self) -> int:
        """Count the steps flown."""
        return int(self.applied.shape[0])

    @property
    def success(self) -> bool:
        """Tell whether every half-space of every step held over the full horizon."""
        return self.steps == self.scenario.horizon and all(all(h) for h in self.held)


def load_run(path: str | os.PathLike[str]) -> RunLog:
    """
    Decode and re-simulate the first episode of a simulator log.

    Parameters
    ----------
    path : str or Path
        MCAP file written by ``sim_node``.

    Returns
    -------
    RunLog

    """
    meta = read_metadata(path, 'ccoc_ros')
    if 'scenario_source' not in meta:
        raise ConfigError('log', f'{path} has no ccoc_ros metadata: not a sim_node log')
    sc = load_scenario(parse_yaml(meta['scenario_source'], f'{path} (scenario_source)'))
    period = sc.period
    # Topic names as the simulator resolved them (remapped or not); older logs used the defaults.
    names = {'final_state': '/sim/final_state', 'applied': '/sim/cmd_applied',
             'multipliers': '/sim/b_multipliers', **json.loads(meta.get('topics', '{}'))}
    states: dict[int, np.ndarray] = {}
    received: dict[int, np.ndarray] = {}
    applied: dict[int, np.ndarray] = {}
    xi: dict[int, np.ndarray] = {}
    diags: dict[int, dict[str, str]] = {}
    final: np.ndarray | None = None
    episode = -1

    def step_of(stamp) -> int:
        return int(round((stamp.sec + stamp.nanosec * 1e-9) / period))

    # The first occurrence of every step wins: that is the first episode's. Messages of later
    # episodes are skipped; late planner messages of the first one still count.
    for m in read_messages(path):
        if m.type_name == 'nav_msgs/msg/Odometry':
            msg = decode(m)
            k = step_of(msg.header.stamp)
            p, v = msg.pose.pose.position, msg.twist.twist.linear
            x = np.array([p.x, p.y, p.z, v.x, v.y, v.z])
            if m.topic == names['final_state']:
                if final is None and episode == 0:
                    final = x
                continue
            if k == 0 and 0 not in states:
                episode = 0
            elif k == 0 and not np.array_equal(x, states[0]):
                episode += 1                            # a later episode starts
            if episode == 0:
                states.setdefault(k, x)
        elif episode != 0:
            continue
        elif m.type_name == 'geometry_msgs/msg/Vector3Stamped':
            msg = decode(m)
            vec = np.array([msg.vector.x, msg.vector.y, msg.vector.z])
            target = applied if m.topic == names['applied'] else received
            target.setdefault(step_of(msg.header.stamp), vec)
        elif m.topic == names['multipliers']:     # (the inertial truth is another)
            msg = decode(m)
            k = int(msg.layout.dim[0].label.split('_')[-1]) if msg.layout.dim else len(xi)
            xi.setdefault(k, np.array(msg.data))
        elif m.type_name == 'diagnostic_msgs/msg/DiagnosticArray':
            for status in decode(m).status:
                if status.name != 'ccoc_ros/planner':
                    continue
                values = {kv.key: kv.value for kv in status.values}
                values['level'] = str(int.from_bytes(status.level, 'little')
                                      if isinstance(status.level, bytes) else int(status.level))
                values['message'] = status.message
                if values.get('step', '') != '' and 'rejected' not in status.message:
                    diags.setdefault(int(values['step']), values)
    if 0 not in states:
        raise ConfigError('log', f'{path}: no state of the first step')
    # The longest prefix of complete steps (a hard-killed run may end in the middle of one).
    count = 0
    while count in applied and count in xi and count in states:
        count += 1
    u = np.stack([applied[k] for k in range(count)]) if count else np.zeros((0, sc.m))
    mult = np.stack([xi[k] for k in range(count)]) if count else np.zeros((0, sc.model.dims[2]))
    # Logged states x(0) .. x(K-1); x(K) logged at the end of the episode, else re-simulated
    # (exact without process noise). The audit is the largest one-step residual between the
    # logged next state and the dynamics with the logged multipliers: zero without noise.
    xs = [states[k] for k in range(count)]
    residuals = []
    for k in range(count):
        b = sc.model.matrix(k, mult[k])
        predicted = sc.a[k] @ xs[k] + b @ u[k]
        if k + 1 < count or (k + 1 == count and k + 1 in states):
            residuals.append(float(np.max(np.abs(states[k + 1] - predicted))))
        elif k + 1 == count:
            if final is not None and count == sc.horizon:
                residuals.append(float(np.max(np.abs(final - predicted))))
                predicted = final
            xs.append(predicted)
    if len(xs) == count:
        xs.append(states[count])
    sim_states = np.stack(xs)
    held = [(sc.g[k] @ sim_states[k + 1] <= sc.h[k]).tolist() for k in range(count)]
    audit = max(residuals, default=0.0)
    return RunLog(sc, sim_states, received, u, mult, diags, audit, held)


def replan(run: RunLog, config=None, tol: float = 1e-7) -> list[dict[str, Any]]:
    """
    Feed the logged states to a fresh planner; compare with the logged commands.

    Parameters
    ----------
    run : RunLog
        The decoded log.
    config : PlannerConfig, optional
        Planner settings (default: the planner's defaults, as the demo runs it).
    tol : float
        Largest difference (m/s) accepted as identical.

    Returns
    -------
    list of dict
        Per step: ``step``, ``logged``, ``replanned``, ``difference``, ``match``,
        ``certified``, and the model check of the logged transitions up to the step's state
        (:func:`model_check_log`'s, ``model_check`` and the other keys of
        :meth:`~ccoc_ros.closed_loop.model_check.CheckStatus.to_dict`).

    """
    from ccoc_ros.closed_loop.planner import RecedingHorizonPlanner
    planner = RecedingHorizonPlanner(run.scenario, config)
    checks = model_check_log(run, planner.config)
    rows = []
    for k in range(run.steps):
        step = planner.make_step(k, run.states[k])
        logged = run.received.get(k)
        diff = float('nan') if logged is None else float(np.max(np.abs(step.command - logged)))
        rows.append({'step': k, 'logged': None if logged is None else logged.tolist(),
                     'replanned': step.command.tolist(), 'difference': diff,
                     'match': logged is not None and diff <= tol,
                     'certified': step.certified, **checks[k].to_dict()})
    return rows


def model_check_log(run: RunLog, config=None) -> list[Any]:
    """
    Run the planner's model check on a log's transitions, with the inputs the world applied.

    The same test as the planner's (:mod:`ccoc_ros.closed_loop.model_check`), fed the logged
    state of each step, the input the simulator applied and the next logged state, so that
    a log says whether its world was the model whatever planner flew it.

    Parameters
    ----------
    run : RunLog
        The decoded log.
    config : PlannerConfig, optional
        The check's settings (default: the planner's defaults).

    Returns
    -------
    list of CheckStatus
        ``steps + 1`` entries: the check after the transitions into each logged state (the
        first: none yet).

    """
    from ccoc_ros.closed_loop.model_check import ModelCheck
    from ccoc_ros.closed_loop.settings import CheckMode, PlannerConfig
    cfg = config or PlannerConfig()
    check = ModelCheck(run.scenario, cfg.model_check_rate, cfg.model_check_window,
                       cfg.model_check_tolerance, cfg.model_check is CheckMode.ON)
    out = [check.status()]
    for k in range(run.steps):
        out.append(check.observe(k, run.states[k], run.applied[k], run.states[k + 1]))
    return out


def summary(run: RunLog) -> dict[str, Any]:
    """
    Summarise a run: steps, fuel, delta-v per axis, constraint status, solve statistics.

    Certified steps and solve times count the steps flown only (those whose command was
    applied): a log cut short (SIGTERM) may hold the planner's decision for a step the
    simulator never applied.

    Parameters
    ----------
    run : RunLog
        The decoded log.

    Returns
    -------
    dict

    """
    flown = [run.diagnostics[k] for k in range(run.steps) if k in run.diagnostics]
    solve = [float(d['solve_time_ms']) for d in flown if d.get('solve_time_ms')]
    certified = sum(d.get('certified') == 'true' for d in flown)
    return {
        'scenario': run.scenario.name, 'steps': run.steps, 'success': run.success,
        'docked': bool(run.steps == run.scenario.horizon and run.held and all(run.held[-1])),
        'cost': plan_cost(run.scenario.cost, run.applied) if run.steps else 0.0,
        'delta_v_per_axis': np.abs(run.applied).sum(axis=0).tolist(),
        'constraints_held': [bool(all(h)) for h in run.held],
        'half_spaces_violated': {str(k + 1): [i for i, ok in enumerate(h) if not ok]
                                 for k, h in enumerate(run.held) if not all(h)},
        'certified_steps': certified,
        'solve_time_ms': median_max(solve),
        'final_state': run.states[-1].tolist(),
        'audit_error': run.audit_error,
        # the planner's test of the random model, on the logged transitions
        **model_check_log(run)[-1].to_dict(),
    }


def _outline(ax, scenario: Scenario, step: int, axes: tuple[int, int], **style) -> None:
    loop = projected_outline(scenario.g[step - 1], scenario.h[step - 1], axes)
    if loop is None:
        return
    ax.fill(loop[:, 0], loop[:, 1], alpha=style.pop('alpha', 0.12), **style)


def write_report(run: RunLog, out: str | os.PathLike[str]) -> dict[str, Path]:
    """
    Write the figures and the summary of a run.

    Parameters
    ----------
    run : RunLog
        The decoded log.
    out : str or Path
        Output folder.

    Returns
    -------
    dict
        Paths written, by kind.

    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sc = run.scenario
    paths = {}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, (j, name) in zip(axes, [(1, 'y (along-track)'), (2, 'z (cross-track)')]):
        _outline(ax, sc, 1, (0, j), color='tab:green', label='target set, steps 1..N-1')
        _outline(ax, sc, sc.horizon, (0, j), color='tab:blue', alpha=0.35,
                 label=f'target set, step {sc.horizon} (docking)')
        ax.plot(run.states[:, 0], run.states[:, j], 'o-', color='tab:red', label='flown')
        ax.set_xlabel('x (radial) [m]')
        ax.set_ylabel(f'{name} [m]')
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc='lower left')
    fig.suptitle(f'{sc.name}: trajectory ({"success" if run.success else "FAILED"})')
    fig.tight_layout()
    paths['trajectory_png'] = out / 'trajectory.png'
    fig.savefig(paths['trajectory_png'], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    k = np.arange(run.steps)
    for i, axis in enumerate('xyz'):
        axes[0].bar(k + (i - 1) * 0.25, run.applied[:, i], width=0.25, label=f'dv_{axis}')
    if sc.inputs.kind is InputSetKind.BOX:
        lower, upper = sc.inputs.box()
        axes[0].axhline(float(np.max(upper)), color='k', ls='--', lw=0.8, label='input bounds')
        axes[0].axhline(float(np.min(lower)), color='k', ls='--', lw=0.8)
    axes[0].set(xlabel='step', ylabel='delta-v [m/s]', title='thrust per step')
    axes[0].legend(fontsize=8)
    diags = [run.diagnostics.get(s, {}) for s in range(run.steps)]
    solve = [float(d.get('solve_time_ms') or 'nan') for d in diags]
    axes[1].bar(k, solve, color='tab:purple')
    axes[1].set(xlabel='step', ylabel='ms', title='solve time per step')
    spent = [float(d.get('risk_spent') or 'nan') for d in diags]
    planned = [float(d.get('risk_planned') or 'nan') for d in diags]
    axes[2].bar(k, spent, label='spent on flown steps', color='tab:gray')
    axes[2].bar(k, planned, bottom=spent, label='allocated to remaining steps', color='tab:orange')
    axes[2].axhline(sc.alpha, color='k', ls='--', lw=0.8, label='alpha')
    axes[2].set(xlabel='step', ylabel='risk', title='risk per step')
    axes[2].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    paths['steps_png'] = out / 'steps.png'
    fig.savefig(paths['steps_png'], dpi=110)
    plt.close(fig)

    data = summary(run)
    paths['summary_json'] = out / 'report.json'
    paths['summary_json'].write_text(json.dumps(data, indent=2))
    lines = [f'# Run report: {sc.name}', '',
             f'- result: {"success" if data["success"] else "FAILURE"} '
             f'(docked: {data["docked"]}), {data["steps"]} steps',
             f'- fuel cost ({sc.cost.value}): {data["cost"]:.6e}',
             '- delta-v per axis [m/s]: '
             + ', '.join(f'{v:.5f}' for v in data['delta_v_per_axis']),
             f'- certified steps: {data["certified_steps"]} of {data["steps"]}',
             f'- solve time: median {data["solve_time_ms"]["median"]} ms, '
             f'max {data["solve_time_ms"]["max"]} ms',
             f'- audit (logged vs re-simulated states): {data["audit_error"]:.3g}', '',
             '| step | constraints held | violated half-spaces |', '|---|---|---|']
    for s, ok in enumerate(data['constraints_held'], start=1):
        lines.append(f'| {s} | {"yes" if ok else "no"} | '
                     f'{data["half_spaces_violated"].get(str(s), "")} |')
    paths['summary_md'] = out / 'report.md'
    paths['summary_md'].write_text('\n'.join(lines) + '\n')
    return paths
