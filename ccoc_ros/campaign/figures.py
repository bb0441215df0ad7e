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
Figures of a campaign (matplotlib, Agg): trajectory fan, fuel, satisfaction, solve times, deadline.

Each figure is rendered to PNG bytes; :mod:`ccoc_ros.campaign.runner` saves them atomically
beside the summary.
"""

from __future__ import annotations

import io
from typing import Any

from ccoc_ros.campaign.config import Campaign
from ccoc_ros.model.targets import projected_outline
import numpy as np
import pyarrow as pa

#: At most this many trajectories per cell are drawn in the fan (the first episodes).
FAN_EPISODES = 300


def _png(fig: Any) -> bytes:
    import matplotlib.pyplot as plt
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format='png', dpi=110)
    plt.close(fig)
    return buf.getvalue()


#: Colour of a trajectory that violated a constraint; no cell is drawn in it.
VIOLATION = 'tab:red'


def cell_colours(count: int) -> list[str]:
    """
    Give each of ``count`` cells a colour of matplotlib's cycle, never the violation colour.

    Parameters
    ----------
    count : int
        Number of cells.

    Returns
    -------
    list of str
        Colours (hex), the cycle repeating past its length.

    """
    from matplotlib.colors import to_hex
    import matplotlib.pyplot as plt
    red = to_hex(VIOLATION)
    cycle = [c for c in map(to_hex, plt.rcParams['axes.prop_cycle'].by_key()['color'])
             if c != red]
    return [cycle[i % len(cycle)] for i in range(count)]


def _fan(campaign: Campaign, episodes: pa.Table) -> bytes:
    import matplotlib.pyplot as plt
    sc = campaign.scenario
    n, horizon = sc.n, sc.horizon
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    cells = episodes['cell'].to_numpy()
    colours = cell_colours(len(campaign.cells))
    for ax, (j, name) in zip(axes, [(1, 'y (along-track)'), (2, 'z (cross-track)')]):
        for step, colour, alpha, label in [(1, 'tab:green', 0.12, 'target set, steps 1..N-1'),
                                           (horizon, 'tab:blue', 0.35,
                                            f'target set, step {horizon} (docking)')]:
            loop = projected_outline(sc.g[step - 1], sc.h[step - 1], (0, j))
            if loop is not None:
                ax.fill(loop[:, 0], loop[:, 1], color=colour, alpha=alpha, label=label)
        for cell in campaign.cells:
            rows = episodes.filter(pa.array(cells == cell.index)).slice(0, FAN_EPISODES)
            ok = rows['success'].to_numpy(zero_copy_only=False)
            states = rows['states'].to_pylist()
            colour = colours[cell.index]
            for i, flat in enumerate(states):
                path = np.asarray(flat).reshape(horizon + 1, n)
                ax.plot(path[:, 0], path[:, j], '-', lw=0.6, alpha=0.35 if ok[i] else 0.9,
                        color=colour if ok[i] else VIOLATION, zorder=2 if ok[i] else 3)
            if len(campaign.cells) > 1:
                ax.plot([], [], color=colour, label=cell.label)
        ax.plot([], [], color=VIOLATION, label='violated a constraint')
        ax.set_xlabel('x (radial) [m]')
        ax.set_ylabel(f'{name} [m]')
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc='lower left')
    fig.suptitle(f'{campaign.name}: flown trajectories (first {FAN_EPISODES} per cell)')
    return _png(fig)


def _fuel(campaign: Campaign, episodes: pa.Table) -> bytes:
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.2))
    cells = episodes['cell'].to_numpy()
    cost = episodes['cost'].to_numpy()
    bins = list(np.histogram_bin_edges(cost, bins=50)) if cost.size else 10
    for cell in campaign.cells:
        ax.hist(cost[cells == cell.index], bins=bins, histtype='step', lw=1.2,
                label=cell.label)
    ax.set(xlabel="cost of the applied inputs (the scenario's cost)", ylabel='episodes',
           title=f'{campaign.name}: fuel')
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _png(fig)


def _satisfaction(summary: dict[str, Any]) -> bytes:
    import matplotlib.pyplot as plt
    cells = summary['cells']
    fig, ax = plt.subplots(figsize=(max(5.0, 1.2 * len(cells) + 3), 4.2))
    x = np.arange(len(cells))
    sat = np.array([c['satisfaction'] for c in cells], dtype=float)
    err = np.array([[s - c['ci_low'], c['ci_high'] - s] for s, c in zip(sat, cells)]).T
    ax.errorbar(x, sat, yerr=err, fmt='o', capsize=5, label='satisfaction (95% CI)')
    ax.scatter(x, [c['target'] for c in cells], marker='_', s=400, color='k',
               label='target 1 - alpha')
    ax.set_xticks(x, [c['label'] for c in cells], rotation=20, fontsize=8)
    ax.set(ylabel='fraction of episodes meeting every constraint',
           title=f'{summary["campaign"]}: satisfaction per cell')
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _png(fig)


def _solve_times(timings: pa.Table) -> bytes:
    import matplotlib.pyplot as plt
    import pyarrow.compute as pc
    times = pc.list_flatten(timings['solve_times_ms']).to_numpy()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    positive = times[times > 0]
    if positive.size:
        bins = list(np.geomspace(positive.min(), positive.max() * 1.0001, 60))
        ax.hist(positive, bins=bins, color='tab:purple')
        ax.set_xscale('log')
        ax.axvline(float(np.median(positive)), color='k', ls='--', lw=0.8,
                   label=f'median {np.median(positive):.2f} ms')
        ax.legend(fontsize=8)
    ax.set(xlabel='solve time per step [ms]', ylabel='steps', title='solve times')
    ax.grid(alpha=0.3)
    return _png(fig)


def _deadline(campaign: Campaign, timings: pa.Table) -> bytes:
    """Slowest and 90th-percentile re-plan of each episode, per cell, against its deadline."""
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.2))
    cells = timings['cell'].to_numpy()
    colours = cell_colours(len(campaign.cells))
    any_deadline = False
    for cell in campaign.cells:
        rows = timings.filter(pa.array(cells == cell.index))
        colour = colours[cell.index]
        episode = rows['episode'].to_numpy()
        worst = rows['solve_time_max_ms'].to_numpy(zero_copy_only=False).astype(float)
        p90 = rows['solve_time_p90_ms'].to_numpy(zero_copy_only=False).astype(float)
        ax.plot(episode, worst, 'o', ms=3, color=colour, label=f'{cell.label}: max')
        ax.plot(episode, p90, '.', ms=3, color=colour, alpha=0.5, label=f'{cell.label}: p90')
        deadlines = rows['solve_deadline_ms'].drop_null().to_numpy()
        if deadlines.size:
            any_deadline = True
            misses = int(np.sum(rows['deadline_misses'].to_numpy()))
            plans = sum(len(t) for t in rows['solve_times_ms'].to_pylist())
            ax.axhline(float(deadlines[0]), color=colour, ls='--', lw=1.0,
                       label=f'{cell.label}: deadline {deadlines[0]:g} ms '
                       f'({misses} of {plans} re-plans missed it)')
    ax.set_yscale('log')
    ax.set(xlabel='episode', ylabel='solve time per re-plan [ms]',
           title=f'{campaign.name}: slowest re-plans against the deadline'
           + ('' if any_deadline else ' (no solve_deadline set)'))
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return _png(fig)


def render(campaign: Campaign, episodes: pa.Table, timings: pa.Table,
           summary: dict[str, Any]) -> dict[str, bytes]:
    """
    Render the campaign's figures.

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    episodes, timings : pyarrow.Table
        The saved tables.
    summary : dict
        :func:`~ccoc_ros.campaign.summary.summarize`'s result.

    Returns
    -------
    dict
        File name -> PNG bytes: ``trajectories.png`` (fan in x-y and x-z with the target
        sets), ``fuel.png``, ``satisfaction.png``, ``solve_times.png`` and ``deadline.png``
        (each episode's slowest and 90th-percentile re-plan against its cell's deadline).

    """
    import matplotlib
    matplotlib.use('Agg')
    return {'trajectories.png': _fan(campaign, episodes),
            'fuel.png': _fuel(campaign, episodes),
            'satisfaction.png': _satisfaction(summary),
            'solve_times.png': _solve_times(timings),
            'deadline.png': _deadline(campaign, timings)}
