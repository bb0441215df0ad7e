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
The paper's two experiments (Tables I and II, Figures 2 and 3) rerun and compared.

``run_paper`` solves both scenarios with every method of the tables, for the authors'
allocation and the project's (improved, refined, joint), checks each plan with 10^5 Monte Carlo
trajectories, and
writes a Markdown table (paper's numbers beside ours) and the trajectory figures as PNG.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass
import json
from pathlib import Path
import time
from typing import Any

from ccoc_ros.analysis.montecarlo import monte_carlo
from ccoc_ros.errors import SolverError
from ccoc_ros.model.problem import Scenario
from ccoc_ros.model.published import PUBLISHED
from ccoc_ros.model.scenario_file import config_dir, load_scenario
from ccoc_ros.solvers.api import solve
from ccoc_ros.solvers.compiled import compile_problem
from ccoc_ros.yaml_reader import load_yaml_file
import numpy as np


def paper_config(case: str) -> dict[str, Any]:
    """Read the YAML of ``paper_gamma`` or ``paper_beta`` (with the package's safe reader)."""
    return load_yaml_file(config_dir() / 'scenarios' / f'paper_{case}.yaml')


def paper_scenario(case: str, horizon: int | None = None) -> Scenario:
    """
    Load a paper scenario, optionally refined to another horizon.

    With ``horizon = N`` the same five-minute manoeuvre is flown with N impulses, ``300 / N``
    seconds apart: the line-of-sight cone holds at every step from the paper's first one
    (60 s) to the last but one, and the docking box at 300 s, as in the paper's N = 5. (Keeping
    60 s steps over a longer horizon makes the docking box unreachable with the required
    margin, and imposing the cone before 60 s leaves too little time to enter it.)

    Parameters
    ----------
    case : {'gamma', 'beta'}
        Which experiment.
    horizon : int, optional
        Number of steps N (default: the file's).

    """
    cfg = paper_config(case)
    if horizon is not None and horizon != cfg['horizon']:
        cfg = copy.deepcopy(cfg)
        total = cfg['horizon'] * cfg['dynamics']['period']
        cfg['horizon'] = int(horizon)
        cfg['dynamics']['period'] = total / horizon
        cone, box = cfg['targets']
        first = max(1, int(round(60.0 / cfg['dynamics']['period'])))
        cone['steps'] = list(range(first, horizon))
        box['steps'] = [horizon]
        cfg['targets'] = [cone, box] if horizon > 1 else [box]
        cfg['name'] = f'paper_{case}_N{horizon}'
    return load_scenario(cfg)


@dataclass(frozen=True)
class Row:
    """One line of the comparison table."""

    case: str
    method: str
    allocation: str
    status: str
    certified: bool
    cost: float
    iterations: int
    time_s: float
    mc: float
    mc_ci: tuple[float, float]
    risk_bound: float
    note: str = ''


def _timed_solve(sc: Scenario, repeats: int, **kwargs: Any) -> tuple[Any, float]:
    compile_problem(sc)
    times = []
    sol = None
    for _ in range(repeats):
        sol = solve(sc, **kwargs)
        times.append(sol.solve_time_s)
    return sol, float(np.median(times))


def run_paper(*, mc_samples: int = 100_000, repeats: int = 20, scenario_draws: int = 20,
              seed: int = 0) -> tuple[list[Row], dict[str, Any]]:
    """
    Rerun both experiments.

    Parameters
    ----------
    mc_samples : int
        Monte Carlo trajectories per plan.
    repeats : int
        Solves per method; the median solve time is reported.
    scenario_draws : int
        Independent sample draws of the scenario approach (seeds ``seed .. seed+draws-1``);
        its cost and satisfaction are reported for the first draw and as medians.
    seed : int
        Seed of the random draws (None: fresh entropy).

    Returns
    -------
    rows : list of Row
    plans : dict
        Plans by ``(case, method, allocation)`` for the figures.

    """
    rows: list[Row] = []
    plans: dict[str, Any] = {}
    runs = [('gamma', 'vp'), ('gamma', 'cantelli'), ('beta', 'vp'), ('beta', 'scenario')]
    for case, method in runs:
        sc = paper_scenario(case)
        allocations = (['paper', 'improved', 'refined', 'joint'] if method != 'scenario'
                       else ['-'])
        for alloc in allocations:
            if method == 'scenario':
                costs, sats, times, draws = [], [], [], []
                for d in range(scenario_draws):
                    sol = solve(sc, method='scenario', seed=seed + d)
                    if sol.inputs is None:
                        raise SolverError(f'scenario approach, {case}, seed {seed + d}: '
                                          f'{sol.status.value} ({sol.reason})')
                    mc = monte_carlo(sc, sol.inputs, samples=mc_samples, seed=seed + 1000 + d)
                    costs.append(sol.cost)
                    sats.append(mc.satisfaction)
                    times.append(sol.solve_time_s)
                    draws.append((sol, mc))
                sol, mc = draws[0]
                rows.append(Row(case, method, f'seed {seed}', sol.status.value, sol.certified,
                                sol.cost, 0, float(np.median(times)), mc.satisfaction,
                                (mc.ci_low, mc.ci_high), sol.risk_bound))
                rows.append(Row(case, method, f'median of {scenario_draws} draws', 'solved', True,
                                float(np.median(costs)), 0, float(np.median(times)),
                                float(np.median(sats)), (float(np.min(sats)), float(np.max(sats))),
                                sol.risk_bound, 'MC column: median, range over draws'))
                plans[f'{case}/scenario'] = sol.inputs
                continue
            sol, t = _timed_solve(sc, repeats, method=method, allocation=alloc)
            if sol.ok:
                mc = monte_carlo(sc, sol.inputs, samples=mc_samples, seed=seed + 7)
                sat, ci = mc.satisfaction, (mc.ci_low, mc.ci_high)
            else:
                sat, ci = float('nan'), (float('nan'), float('nan'))
            rows.append(Row(case, method, alloc, sol.status.value, sol.certified, sol.cost,
                            sol.iterations, t, sat, ci, sol.risk_bound, sol.reason))
            plans[f'{case}/{method}/{alloc}'] = sol.inputs
    return rows, plans


def markdown_table(rows: list[Row]) -> str:
    """Format the comparison as a Markdown table, the paper's figures beside ours."""
    lines = [
        '| case | method | allocation | paper time | our time (median) | paper iter. | our iter. '
        '| paper cost | our cost | vs paper | paper MC | our MC (95% CI) | certified |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        pub = PUBLISHED.get((r.case, r.method))
        p_time = f'{pub.time_s:.4f} s' if pub else '-'
        p_it = str(pub.iterations) if pub and pub.iterations is not None else '-'
        p_cost = f'{pub.cost:.3e}' if pub else '-'
        p_mc = f'{pub.mc:.4f}' if pub else '-'
        delta = f'{(r.cost / pub.cost - 1) * 100:+.2f}%' if pub and np.isfinite(r.cost) else '-'
        lines.append(
            f'| {r.case} | {r.method} | {r.allocation} | {p_time} | {r.time_s * 1e3:.2f} ms '
            f'| {p_it} | {r.iterations if r.method != "scenario" else "-"} | {p_cost} '
            f'| {r.cost:.4e} | {delta} | {p_mc} '
            f'| {r.mc:.5f} [{r.mc_ci[0]:.4f}, {r.mc_ci[1]:.4f}] '
            f'| {"yes" if r.certified else "no"} |')
    return '\n'.join(lines) + '\n'


def plot_trajectories(case: str, plans: dict[str, Any], path: Path) -> None:
    """
    Mean trajectories in x-y and x-z with the line-of-sight cone and the docking box.

    Parameters
    ----------
    case : {'gamma', 'beta'}
        ``'gamma'`` or ``'beta'``.
    plans : dict
        ``{label: inputs (N, m)}``; the first is drawn red (ours), the rest black/grey.
    path : Path
        PNG file to write.

    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    sc = paper_scenario(case)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    styles = [('tab:red', '-', 'o'), ('black', '--', 's'),
              ('tab:gray', ':', '^'), ('tab:blue', '-.', 'd')]
    xs = np.linspace(0, 12, 50)
    for ax, (j, label) in zip(axes, [(1, 'y'), (2, 'z')]):
        ax.fill_between(xs, -xs / 2, xs / 2, color='tab:green',
                        alpha=0.12, label='line-of-sight cone')
        ax.plot(xs, xs / 2, color='tab:green', lw=0.8)
        ax.plot(xs, -xs / 2, color='tab:green', lw=0.8)
        ax.axvline(10, color='tab:green', lw=0.8, ls=':')
        ax.add_patch(matplotlib.patches.Rectangle((0, -0.5), 2, 1.0, fill=False,
                     ec='tab:blue', lw=1.5, label='docking box (step 5)'))
        for (name, u), (color, ls, mk) in zip(plans.items(), styles):
            if u is None:
                continue
            traj = sc.mean_trajectory(np.asarray(u))
            ax.plot(traj[:, 0], traj[:, j], color=color, ls=ls, marker=mk, ms=4, label=name)
        ax.set_xlabel('x (radial) [m]')
        ax.set_ylabel(f'{label} ({"along-track" if j == 1 else "cross-track"}) [m]')
        ax.set_xlim(-0.5, 12)
        ax.set_ylim(-6.5, 6.5)
        ax.grid(alpha=0.3)
    axes[0].legend(loc='lower left', fontsize=8)
    fig.suptitle(f'Mean trajectories, CWH with {case} random control matrix')
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_paper(out: Path, **kwargs: Any) -> dict[str, Path]:
    """
    Run :func:`run_paper` and write ``paper_results.md``, ``paper_results.json`` and figures.

    Returns
    -------
    dict
        Paths written, by kind.

    """
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    rows, plans = run_paper(**kwargs)
    md = out / 'paper_results.md'
    md.write_text(
        '# Priore & Oishi, Tables I and II: the paper beside ccoc_ros\n\n' +
        markdown_table(rows) +
        '\nPaper: MATLAB + CVX + Gurobi on a 1.8 GHz i7. Ours: median wall time of repeated '
        'solves of the compiled problem on this machine. MC: 10^5 trajectories.\n'
        f'\nTotal run time {time.perf_counter() - start:.1f} s.\n')
    js = out / 'paper_results.json'
    js.write_text(json.dumps([asdict(r) for r in rows], indent=2, default=float))
    figs = {
        'gamma_png': out / 'gamma_trajectories.png',
        'beta_png': out / 'beta_trajectories.png',
    }
    plot_trajectories('gamma',
                      {'VP-ACS (paper allocation)': plans.get('gamma/vp/paper'),
                       'Cantelli-ACS (paper allocation)': plans.get('gamma/cantelli/paper'),
                       'VP, joint allocation (KKT point)': plans.get('gamma/vp/joint')},
                      figs['gamma_png'])
    plot_trajectories('beta',
                      {'VP-ACS (paper allocation)': plans.get('beta/vp/paper'),
                       'scenario approach': plans.get('beta/scenario'),
                       'VP, joint allocation (KKT point)': plans.get('beta/vp/joint')},
                      figs['beta_png'])
    return {'markdown': md, 'json': js, **figs}
