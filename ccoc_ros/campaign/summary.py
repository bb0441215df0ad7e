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
What a campaign found: ``summary.json`` and ``summary.md`` from the episode table.

Everything here is computed from the saved tables (``episodes.parquet``, ``timings.parquet``),
so a resumed campaign's summary is the uninterrupted one's (but for the times). The times come
from ``runs.json``: one entry per run that flew chunks.
"""

from __future__ import annotations

from typing import Any

from ccoc_ros.analysis.stats import clopper_pearson
from ccoc_ros.campaign.config import Campaign
from ccoc_ros.closed_loop.episode import verdict_counts
import numpy as np
import pyarrow as pa
import pyarrow.compute as pc


def _books(episodes: pa.Table, alpha: float, beta: float) -> dict[str, Any]:
    """
    Give the closed-loop bound of the books, next to what was measured.

    ``books_bound = E[B] + E[T] beta`` (mean booked risk plus the sampled bounds' error
    probability, :mod:`ccoc_ros.closed_loop.books`) bounds the probability of missing a target;
    ``books_void`` episodes flew a step the books do not cover (the bound then says nothing).
    """
    count = episodes.num_rows
    if not count:
        return {'books_bound': None, 'mean_booked_risk': None,
                'episodes_books_exceeded': 0, 'episodes_books_void': 0, 'certified_by': {}}
    spent = episodes['risk_spent'].to_numpy()
    sampled = episodes['sampled_steps'].to_numpy()
    void = int(pc.sum(episodes['books_void']).as_py() or 0)
    by: dict[str, int] = {}
    for text in episodes['certificates'].to_pylist():
        for item in filter(None, (text or '').split(',')):
            name, _, value = item.partition('=')
            by[name] = by.get(name, 0) + int(value)
    mean = float(np.mean(spent))
    return {'books_bound': None if void else min(1.0, mean + float(np.mean(sampled)) * beta),
            'mean_booked_risk': mean,
            'episodes_books_exceeded': int(np.count_nonzero(spent > alpha)),
            'episodes_books_void': void, 'certified_by': dict(sorted(by.items()))}


def _model(episodes: pa.Table) -> dict[str, Any]:
    """
    Give what the model check said of the episodes (each checked afresh).

    ``episodes_model_checked``: episodes with a verdict other than ``off`` (parts saved
    before the check have none); ``episodes_model_rejected`` and ``episodes_model_suspect``;
    ``model_rejected_after``: median and 95th percentile of the transitions flown at the
    rejection, over the rejected episodes; ``model_causes``: rejected episodes by cause
    (its first words: ``mean low``, ``dynamics``, ...).
    """
    has = 'model_check' in episodes.column_names
    counts = verdict_counts(
        [v or 'off' for v in episodes['model_check'].to_pylist()] if has else [],
        [a or 0 for a in episodes['model_rejected_after'].to_pylist()] if has else [],
        [c or '' for c in episodes['model_cause'].to_pylist()] if has else [])
    return {'episodes_model_checked': counts['checked'],
            'episodes_model_rejected': counts['rejected'],
            'episodes_model_suspect': counts['suspect'],
            'model_rejected_after': counts['rejected_after'],
            'model_causes': counts['causes']}


def _stats(episodes: pa.Table, timings: pa.Table) -> dict[str, Any]:
    count = episodes.num_rows
    ok = int(pc.sum(episodes['success']).as_py() or 0) if count else 0
    low, high = clopper_pearson(ok, count, 0.95) if count else (float('nan'), float('nan'))
    cost = episodes['cost'].to_numpy()
    fallback = episodes['fallback_steps'].to_numpy()
    times = (pc.list_flatten(timings['solve_times_ms']).to_numpy()
             if timings.num_rows else np.zeros(0))
    # Deadline misses over the re-plans of the episodes that had a deadline.
    timed = timings.filter(pc.is_valid(timings['solve_deadline_ms']))
    timed_plans = int(pc.sum(pc.list_value_length(timed['solve_times_ms'])).as_py() or 0)
    misses = int(pc.sum(timings['deadline_misses']).as_py() or 0) if timings.num_rows else 0
    return {
        'episodes': count, 'successes': ok, 'satisfaction': ok / count if count else None,
        'ci_low': low, 'ci_high': high,
        'mean_cost': float(np.mean(cost)) if count else None,
        'median_cost': float(np.median(cost)) if count else None,
        'docked': int(pc.sum(episodes['docked']).as_py() or 0) if count else 0,
        'certified_steps': int(episodes['certified_steps'].to_numpy().sum()),
        'fallback_steps': int(fallback.sum()),
        'fallback_proven': int(episodes['fallback_proven'].to_numpy().sum()),
        'episodes_with_fallback': int((fallback > 0).sum()),
        'min_margin': pc.min(episodes['min_margin']).as_py() if count else None,
        'solve_time_ms': ({'median': float(np.median(times)),
                           'p90': float(np.percentile(times, 90)),
                           'p99': float(np.percentile(times, 99)), 'max': float(np.max(times))}
                          if times.size else None),
        'deadline_misses': misses,
        'deadline_miss_rate': misses / timed_plans if timed_plans else None,
        'step_time_ms': _median_p99(timings, 'step_times_ms'),
        **_model(episodes),
    }


def _median_p99(table: pa.Table, column: str) -> dict[str, float] | None:
    if column not in table.column_names or not table.num_rows:
        return None
    values = pc.list_flatten(table[column]).to_numpy()
    return ({'median': float(np.median(values)), 'p99': float(np.percentile(values, 99)),
             'max': float(np.max(values))} if values.size else None)


def _final_states(episodes: pa.Table, n: int) -> np.ndarray:
    return np.stack([episodes[f'xf_{i}'].to_numpy() for i in range(n)], axis=1)


def _terminal(episodes: pa.Table, scenario: Any) -> dict[str, Any]:
    """Set the final states against the last step's targets: the excess ``max(G x_N - h)``."""
    g, h = scenario.g[-1], scenario.h[-1]
    if not episodes.num_rows or not g.shape[0]:
        return {'terminal_excess': None}
    excess = np.max(_final_states(episodes, scenario.n) @ g.T - h, axis=1)
    return {'terminal_excess': {'median': float(np.median(excess)),
                                'p99': float(np.percentile(excess, 99)),
                                'max': float(np.max(excess))}}


def _final_gap(episodes: pa.Table, first: pa.Table, n: int) -> dict[str, float] | None:
    """Distance of each final position from cell 0's on the same episode, m."""
    mine = dict(zip(episodes['episode'].to_numpy().tolist(),
                    _final_states(episodes, n)[:, :3]))
    theirs = dict(zip(first['episode'].to_numpy().tolist(), _final_states(first, n)[:, :3]))
    gaps = np.array([np.linalg.norm(mine[e] - theirs[e]) for e in sorted(set(mine) & set(theirs))])
    return ({'median': float(np.median(gaps)), 'max': float(np.max(gaps))} if gaps.size
            else None)


def summarize(campaign: Campaign, episodes: pa.Table, timings: pa.Table, *,
              runs: list[dict[str, Any]], chunks: int,
              chunks_resumed: int) -> dict[str, Any]:
    """
    Compute the campaign's figures, overall and per cell.

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    episodes, timings : pyarrow.Table
        The saved tables (:func:`~ccoc_ros.campaign.store.read_episodes`).
    runs : list of dict
        The runs that flew chunks, first to last: ``wall_time_s`` (flying time), ``workers``,
        ``episodes`` and ``chunks`` each.
    chunks, chunks_resumed : int
        Chunks in all, and those found done in the folder at the start.

    Returns
    -------
    dict
        ``episodes, successes, satisfaction, ci_low, ci_high`` (Clopper-Pearson 95%),
        ``mean_cost``, ``wall_time_s`` (flying time summed over the runs), ``runs``, and
        ``workers`` and ``episodes_per_s`` of the last run that flew chunks (its episodes over
        its time), step and solve-time counts, ``deadline_misses`` and ``deadline_miss_rate``
        (the misses over the re-plans of the episodes that had a deadline; null without one),
        and ``cells``: the same per cell with its ``settings``, ``alpha``, ``target``
        (``1 - alpha``), ``solve_deadline_ms``, ``fuel_vs_cell0`` (its total cost over cell
        0's on the same episodes, less 1), ``plant``, ``terminal_excess`` (median, p99, max
        over episodes of ``max(G x_N - h)`` of the last step's targets: <= 0 inside),
        ``final_position_vs_cell0_m`` (median and max distance of the final position from
        cell 0's on the same episode), ``step_time_ms`` (the simulator's step, median, p99,
        max) and the books (:func:`_books`): ``books_bound``
        (the closed-loop bound on the violation probability, next to ``1 - satisfaction``;
        a bound only on the plant it rests on, ``cwh``),
        ``mean_booked_risk``, ``episodes_books_exceeded`` (books past alpha: a fallback's
        bound), ``episodes_books_void`` and ``certified_by`` (certified steps by
        certificate); overall and per cell, the model check's (:func:`_model`):
        ``episodes_model_checked``, ``episodes_model_rejected``, ``episodes_model_suspect``,
        ``model_rejected_after`` and ``model_causes``.

    """
    def number(run: dict[str, Any], key: str) -> float:
        value = run.get(key)
        return float(value) if isinstance(value, (int, float)) and value >= 0 else 0.0

    last = runs[-1] if runs else {}
    last_time = number(last, 'wall_time_s')
    out: dict[str, Any] = {
        'campaign': campaign.name, 'scenario': campaign.scenario.name,
        'seed': campaign.seed, 'episodes_per_cell': campaign.episodes,
        'model_check_life': campaign.model_check_life, **_stats(episodes, timings),
        'wall_time_s': sum(number(r, 'wall_time_s') for r in runs), 'runs': len(runs),
        'workers': int(number(last, 'workers')),
        'episodes_per_s': number(last, 'episodes') / last_time if last_time > 0 else None,
        'chunks': chunks, 'chunks_resumed': chunks_resumed, 'cells': []}
    cell_col = episodes['cell'].to_numpy()
    tcell_col = timings['cell'].to_numpy()
    first = _costs(episodes, cell_col, campaign.cells[0].index) if campaign.cells else {}
    first_rows = (episodes.filter(pa.array(cell_col == campaign.cells[0].index))
                  if campaign.cells else episodes)
    for cell in campaign.cells:
        alpha = (campaign.scenario.alpha if cell.planner.alpha is None
                 else float(cell.planner.alpha))
        stats = _stats(episodes.filter(pa.array(cell_col == cell.index)),
                       timings.filter(pa.array(tcell_col == cell.index)))
        own = _costs(episodes, cell_col, cell.index)
        common = sorted(set(own) & set(first))
        vs_first = (float(np.sum([own[e] for e in common]) / np.sum([first[e] for e in common])
                          - 1.0) if common else None)
        deadline = cell.planner.solve_deadline
        books = _books(episodes.filter(pa.array(cell_col == cell.index)), alpha,
                       1.0 - float(cell.planner.confidence))
        rows = episodes.filter(pa.array(cell_col == cell.index))
        out['cells'].append({'cell': cell.index, 'label': cell.label,
                             'settings': cell.settings, 'alpha': alpha, 'target': 1.0 - alpha,
                             'solve_deadline_ms': None if deadline is None else deadline * 1e3,
                             'plant': cell.plant.value, 'fault': cell.fault.describe(),
                             **stats, 'fuel_vs_cell0': vs_first,
                             **_terminal(rows, campaign.scenario),
                             'final_position_vs_cell0_m': _final_gap(rows, first_rows,
                                                                     campaign.scenario.n),
                             **books})
    return out


def _costs(episodes: pa.Table, cell_col: np.ndarray, cell: int) -> dict[int, float]:
    """Episode -> cost of one cell (cells fly the same episodes: common random numbers)."""
    mask = cell_col == cell
    return dict(zip(episodes['episode'].to_numpy()[mask].tolist(),
                    episodes['cost'].to_numpy()[mask].tolist()))


def _rejected(cell: dict[str, Any]) -> str:
    """Say the rejected episodes of a cell (``-`` when none was checked)."""
    checked = cell.get('episodes_model_checked', 0)
    return f'{cell.get("episodes_model_rejected", 0)} of {checked}' if checked else '-'


def _percent(value: Any) -> float | None:
    return None if value is None else 100.0 * float(value)


def markdown(summary: dict[str, Any]) -> str:
    """
    Format ``summary.md``: the summary as a short report.

    Parameters
    ----------
    summary : dict
        :func:`summarize`'s result.

    Returns
    -------
    str

    """
    def num(v: Any, fmt: str) -> str:
        return '-' if v is None else format(v, fmt)

    s = summary
    lines = [f'# Campaign {s["campaign"]}: {s["scenario"]}', '',
             f'{s["episodes"]} episodes ({len(s["cells"])} cells of {s["episodes_per_cell"]}), '
             f'seed {s["seed"]}; flown in {num(s["wall_time_s"], ".1f")} s by {s["runs"]} '
             f'run(s), the last on {s["workers"]} workers at '
             f'{num(s["episodes_per_s"], ".1f")} episodes/s; '
             f'{s["chunks_resumed"]} of {s["chunks"]} chunks found done at its start.', '',
             f'Satisfaction {num(s["satisfaction"], ".4f")} [{num(s["ci_low"], ".4f")}, '
             f'{num(s["ci_high"], ".4f")}] (Clopper-Pearson 95%); mean cost '
             f'{num(s["mean_cost"], ".4e")}; {s["fallback_steps"]} fallback steps '
             f'({s["fallback_proven"]} proven: no certified plan existed) in '
             f'{s["episodes_with_fallback"]} episodes.', '']
    if s['solve_time_ms']:
        t = s['solve_time_ms']
        lines += [f'Solve time per step: median {t["median"]:.2f} ms, 99th percentile '
                  f'{t["p99"]:.2f} ms, max {t["max"]:.2f} ms.', '']
    timed = [c for c in s['cells'] if c.get('solve_deadline_ms') is not None]
    if timed:
        lines += ['Deadline misses (re-plans longer than solve_deadline; their plans were '
                  'used): ' + '; '.join(
                      f'cell {c["cell"]}: {c["deadline_misses"]} '
                      f'({num(_percent(c["deadline_miss_rate"]), ".2f")}%) over '
                      f'{c["solve_deadline_ms"]:g} ms' for c in timed) + '.', '']
    lines += ['| cell | settings | episodes | satisfaction | 95% CI | target 1-alpha | mean cost '
              '| fuel vs cell 0 (same episodes) | fallback steps | violation rate | bound of '
              'the books | books past alpha |',
              '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for c in s['cells']:
        rate = None if c['satisfaction'] is None else 1.0 - c['satisfaction']
        believed = '' if c.get('plant', 'cwh') == 'cwh' else " (the model's)"
        lines.append(f'| {c["cell"]} | {c["label"]} | {c["episodes"]} | '
                     f'{num(c["satisfaction"], ".4f")} | [{num(c["ci_low"], ".4f")}, '
                     f'{num(c["ci_high"], ".4f")}] | {c["target"]:.4f} | '
                     f'{num(c["mean_cost"], ".4e")} | '
                     f'{num(_percent(c.get("fuel_vs_cell0")), "+.2f")}% | '
                     f'{c["fallback_steps"]} | {num(rate, ".4f")} | '
                     f'{num(c.get("books_bound"), ".4f")}{believed} | '
                     f'{c.get("episodes_books_exceeded", 0)} |')
    lines += ['', '| cell | world (plant, fault) | terminal excess max(G x_N - h): median / p99 '
              '| final position vs cell 0 (same episodes): median / max | simulator step: '
              'median / p99 | model rejected (episodes) | transitions to rejection: median / '
              'p95 | causes |', '|---|---|---|---|---|---|---|---|']
    for c in s['cells']:
        term, gap, step = c.get('terminal_excess'), c.get('final_position_vs_cell0_m'), \
            c.get('step_time_ms')
        world = c.get('plant', 'cwh') + ('' if c.get('fault', 'none') == 'none'
                                         else f', fault: {c["fault"]}')
        lines.append(f'| {c["cell"]} | {world} | '
                     + ('-' if not term else f'{term["median"]:.4g} / {term["p99"]:.4g}')
                     + ' | ' + ('-' if not gap else f'{gap["median"]:.3g} / {gap["max"]:.3g} m')
                     + ' | ' + ('-' if not step else
                                f'{step["median"]:.3f} / {step["p99"]:.3f} ms')
                     + f' | {_rejected(c)} | ' + ('-' if not c.get('model_rejected_after') else
                                                  '{median:g} / {p95:g}'.format(
                                                      **c['model_rejected_after']))
                     + ' | ' + (', '.join(f'{k} {v}' for k, v in c.get('model_causes', {})
                                          .items()) or '-') + ' |')
    lines += ['', 'The bound of the books is E[B] + E[T] beta: the mean over episodes of the risk '
              'each step flown booked given the state it was flown from, plus the error '
              'probability of the sampled bounds (T per episode, each at 1 - beta); it bounds '
              'the violation rate whenever no episode has void books (a step flown that nothing '
              'bounded) and the plant is the model the bounds rest on (plant cwh). On another '
              'plant (basilisk) it is what the planner believed, not a guarantee: the measured '
              'rate says how far the world departs from the model. The model check tests '
              + ('every episode afresh' if s.get('model_check_life', 1) == 1 else
                 f'lives of {s["model_check_life"]} episodes (carried from episode to episode '
                 'within each; transitions counted from its start)')
              + ' against the random model (at most model_check_rate false '
              'alarms per model_check_window transitions); a rejected episode flew plans whose '
              'certificates rest on a model its own innovations refute.']
    return '\n'.join(lines) + '\n'
