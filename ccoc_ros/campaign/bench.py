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
Campaign throughput benchmark: episodes per second in one process, on 1 and on 2 workers.

Every figure is measured after warm-up (the cluster started, each worker's planner compiled by
a one-episode chunk), over ``repeats`` runs of the same chunks, and the median is reported. The
in-process figure runs :func:`~ccoc_ros.campaign.chunks.run_chunk` in this process, one chunk
after another; the cluster figures submit the same chunks to a LocalCluster and wait for every
result to arrive in this process (serialisation and transfer included, saving excluded). An
end-to-end figure times :func:`~ccoc_ros.campaign.runner.run_campaign` into a fresh folder,
cluster start, saving, summary and figures included.
"""

from __future__ import annotations

from dataclasses import replace
import os
import tempfile
import time
from typing import Any
import uuid

from ccoc_ros.analysis.stats import spread
from ccoc_ros.campaign.chunks import CampaignContext, Chunk, context_of, plan_chunks, run_chunk
from ccoc_ros.campaign.config import Campaign, load_campaign
from ccoc_ros.validation import integer


def _warm(context: CampaignContext) -> None:
    """Fly one episode of every cell (compiles and caches the planners of this process)."""
    for cell in context.cells:
        run_chunk(context, Chunk(cell.index, 0, 0, 1))


def _rate(episodes: int, seconds: list[float]) -> dict[str, Any]:
    rates = spread([episodes / s for s in seconds])
    return {'episodes': episodes, 'median_eps': rates['median'], 'min_eps': rates['min'],
            'max_eps': rates['max'], 'repeats': rates['n'],
            'median_s': spread(seconds)['median']}


def _in_process(context: CampaignContext, chunks: list[Chunk], repeats: int) -> list[float]:
    _warm(context)
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        for chunk in chunks:
            run_chunk(context, chunk)
        seconds.append(time.perf_counter() - start)
    return seconds


def _on_cluster(context: CampaignContext, chunks: list[Chunk], workers: int,
                repeats: int) -> list[float]:
    from ccoc_ros.campaign.runner import _Cluster
    cluster = _Cluster(workers, None)
    try:
        client = cluster.client
        client.wait_for_workers(workers, timeout=60)
        client.run(_warm, context)
        [shared] = client.scatter([context], broadcast=True, hash=False)
        seconds = []
        for _ in range(repeats):
            token = uuid.uuid4().hex[:8]
            start = time.perf_counter()
            futures = [client.submit(run_chunk, shared, chunk, key=f'bench-{token}-{chunk.name}',
                                     pure=False) for chunk in chunks]
            client.gather(futures)
            seconds.append(time.perf_counter() - start)
            for future in futures:
                future.release()
        return seconds
    finally:
        cluster.close()


def campaign_throughput(campaign: Campaign | str = 'paper_beta_dispersed', *,
                        episodes: int = 400, workers: tuple[int, ...] = (1, 2),
                        repeats: int = 3, end_to_end: bool = True) -> dict[str, Any]:
    """
    Measure episodes per second of a campaign in one process and on LocalClusters.

    Parameters
    ----------
    campaign : Campaign or str
        The campaign, or a campaign file or shipped name; only its first cell is flown.
    episodes : int
        Episodes per measurement (the first ``episodes`` of the cell, in its chunks).
    workers : tuple of int
        LocalCluster sizes to measure.
    repeats : int
        Timed runs per configuration; the median is reported.
    end_to_end : bool
        Also time one :func:`~ccoc_ros.campaign.runner.run_campaign` on the largest cluster.

    Returns
    -------
    dict
        ``in_process`` and ``workers`` (one entry per size, with ``speedup`` against in
        process): ``median_eps`` (episodes/s), ``min_eps``, ``max_eps``, ``median_s``;
        ``end_to_end``: wall time (s) and episodes/s of the complete run; ``chunks``, ``cores``.

    """
    from ccoc_ros.campaign.runner import default_workers, run_campaign
    count = integer(episodes, 'episodes', low=1)
    repeats = integer(repeats, 'repeats', low=1)
    if not isinstance(campaign, Campaign):
        campaign = load_campaign(campaign, episodes=count)
    campaign = replace(campaign, episodes=count, cells=campaign.cells[:1])
    context = context_of(campaign)
    chunks = plan_chunks(campaign)
    base = _rate(count, _in_process(context, chunks, repeats))
    out: dict[str, Any] = {'campaign': campaign.name, 'chunks': len(chunks),
                           'chunk_size': campaign.chunk_size, 'cores': default_workers(),
                           'in_process': base, 'workers': []}
    for size in workers:
        rate = _rate(count, _on_cluster(context, chunks, integer(size, 'workers', low=1),
                                        repeats))
        rate.update(workers=size, speedup=rate['median_eps'] / base['median_eps'])
        out['workers'].append(rate)
    if end_to_end and workers:
        size = max(workers)
        with tempfile.TemporaryDirectory(prefix='ccoc-bench-') as folder:
            start = time.perf_counter()
            run_campaign(campaign, folder, workers=size, quiet=True)
            wall = time.perf_counter() - start
        out['end_to_end'] = {'workers': size, 'episodes': count, 'wall_s': wall,
                             'eps': count / wall}
    return out


def format_throughput(result: dict[str, Any]) -> str:
    """Plain-text table of :func:`campaign_throughput` output."""
    base = result['in_process']
    lines = [f'Campaign throughput, {result["campaign"]}: {base["episodes"]} episodes in '
             f'{result["chunks"]} chunks of {result["chunk_size"]}, {result["cores"]} cores; '
             f'median of {base["repeats"]} after warm-up (episodes/s)',
             f'{"where":12} {"median":>8} {"min":>8} {"max":>8} {"speedup":>8}',
             f'{"in process":12} {base["median_eps"]:8.1f} {base["min_eps"]:8.1f} '
             f'{base["max_eps"]:8.1f} {1.0:8.2f}']
    for r in result['workers']:
        lines.append(f'{str(r["workers"]) + " worker" + "s" * (r["workers"] > 1):12} '
                     f'{r["median_eps"]:8.1f} {r["min_eps"]:8.1f} {r["max_eps"]:8.1f} '
                     f'{r["speedup"]:8.2f}')
    end = result.get('end_to_end')
    if end:
        lines.append(f'End to end (ccoc campaign, {end["workers"]} workers, cluster start, '
                     f'saving, summary and figures included): {end["wall_s"]:.1f} s, '
                     f'{end["eps"]:.1f} episodes/s')
    return '\n'.join(lines)


def campaign_comparison(campaign: Campaign | str = 'paper_beta_sampled_vs_vp', *,
                        episodes: int = 200, workers: int = 2) -> dict[str, Any]:
    """
    Fly every cell of a campaign on the same episodes and compare each with the first cell.

    The figure behind the README's campaign line (sampled against VP): satisfaction with its
    95% interval, mean fuel, and the paired fuel of every episode against the first cell's
    (common random numbers: same initial state, same ``B(k)`` draws).

    Parameters
    ----------
    campaign : Campaign or str
        The campaign, or a campaign file or shipped name (every cell is flown).
    episodes : int
        Episodes per cell (the first ``episodes`` of the campaign's seed).
    workers : int
        LocalCluster worker processes.

    Returns
    -------
    dict
        ``campaign``, ``episodes``, ``workers``, ``wall_s`` and ``cells``: per cell ``label``,
        ``satisfaction``, ``ci_low``, ``ci_high``, ``target``, ``mean_cost`` (m^2/s^2),
        ``fuel_vs_first`` (relative mean fuel), ``cheaper_share`` (episodes no costlier than
        the first cell's), ``worst_vs_first`` (largest relative excess of one episode),
        ``fallback_steps``, ``solve_median_ms``.

    """
    import numpy as np
    import pyarrow.parquet as pq
    from ccoc_ros.campaign.runner import run_campaign
    count = integer(episodes, 'episodes', low=1)
    size = integer(workers, 'workers', low=1)
    if not isinstance(campaign, Campaign):
        campaign = load_campaign(campaign, episodes=count)
    campaign = replace(campaign, episodes=count)
    with tempfile.TemporaryDirectory(prefix='ccoc-bench-') as folder:
        start = time.perf_counter()
        run = run_campaign(campaign, folder, workers=size, quiet=True)
        wall = time.perf_counter() - start
        table = pq.read_table(os.path.join(folder, 'episodes.parquet'),
                              columns=['cell', 'episode', 'cost'])
    cell, episode, cost = (table.column(c).to_numpy() for c in ('cell', 'episode', 'cost'))

    def fuel_of(index: int) -> np.ndarray:
        mine = cell == index
        return cost[mine][np.argsort(episode[mine])]

    first = fuel_of(0)
    rows = []
    for summary in run.summary['cells']:
        fuel = fuel_of(summary['cell'])
        excess = fuel / first - 1.0
        rows.append({'label': summary['label'], 'satisfaction': summary['satisfaction'],
                     'ci_low': summary['ci_low'], 'ci_high': summary['ci_high'],
                     'target': summary['target'], 'mean_cost': summary['mean_cost'],
                     'fuel_vs_first': float(np.mean(fuel) / np.mean(first) - 1.0),
                     'cheaper_share': float(np.mean(fuel <= first)),
                     'worst_vs_first': float(np.max(excess)),
                     'fallback_steps': summary['fallback_steps'],
                     'solve_median_ms': summary['solve_time_ms']['median']})
    return {'campaign': campaign.name, 'episodes': count, 'workers': size, 'wall_s': wall,
            'cells': rows}


def format_comparison(result: dict[str, Any]) -> str:
    """Plain-text table of :func:`campaign_comparison` output."""
    lines = [f'Campaign comparison, {result["campaign"]}: {result["episodes"]} episodes per '
             f'cell, the same in every cell, {result["workers"]} workers, '
             f'{result["wall_s"]:.0f} s; fuel against the first cell, episode by episode',
             f'{"cell":16} {"satisfaction [95%]":>24} {"target":>6} {"mean fuel":>10} '
             f'{"vs first":>8} {"no costlier":>11} {"worst":>7} {"fallback":>8} '
             f'{"solve ms":>8}']
    for r in result['cells']:
        lines.append(f'{r["label"]:16} {r["satisfaction"]:8.4f} [{r["ci_low"]:.4f}, '
                     f'{r["ci_high"]:.4f}] {r["target"]:6.3f} {r["mean_cost"]:10.4e} '
                     f'{100 * r["fuel_vs_first"]:7.1f}% {100 * r["cheaper_share"]:10.1f}% '
                     f'{100 * r["worst_vs_first"]:6.1f}% {r["fallback_steps"]:8d} '
                     f'{r["solve_median_ms"]:8.2f}')
    return '\n'.join(lines)
