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
Chunks: the unit of work, of saving and of resuming of a campaign.

A chunk is a run of consecutive episodes of one cell. :func:`run_chunk` is the task a dask
worker executes: it flies the chunk's episodes with
:func:`~ccoc_ros.closed_loop.episode.fly_episode` and returns two Arrow tables, the episodes
(deterministic: the same for any worker, any order, any resume) and their timings (wall
clock). A worker process keeps its compiled planners between chunks (:data:`_WORKER_CACHE`),
so the compile cost is paid once per process and cell, not per chunk.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
import os
import socket
from typing import Any

from ccoc_ros.campaign.config import Campaign, Cell
from ccoc_ros.closed_loop.episode import EpisodeRecord, fly_episode
from ccoc_ros.closed_loop.planner import RecedingHorizonPlanner
from ccoc_ros.closed_loop.simulator import Simulator
from ccoc_ros.model.problem import Scenario
from ccoc_ros.model.scenario_file import load_scenario
import numpy as np
import pyarrow as pa


@dataclass(frozen=True)
class Chunk:
    """
    Episodes ``start .. stop - 1`` of one cell.

    Attributes
    ----------
    cell : int
        Cell index.
    index : int
        Chunk index within the cell.
    start, stop : int
        Episode range.

    """

    cell: int
    index: int
    start: int
    stop: int

    @property
    def name(self) -> str:
        """File stem of the chunk's parts, e.g. ``cell0000-chunk000012``."""
        return f'cell{self.cell:04d}-chunk{self.index:06d}'

    @property
    def size(self) -> int:
        """Count the episodes."""
        return self.stop - self.start


def plan_chunks(campaign: Campaign) -> list[Chunk]:
    """
    Split every cell's episodes into chunks of ``campaign.chunk_size``.

    Parameters
    ----------
    campaign : Campaign
        The campaign.

    Returns
    -------
    list of Chunk
        Cell by cell, in episode order.

    """
    size, episodes = campaign.chunk_size, campaign.episodes
    return [Chunk(cell.index, i, start, min(start + size, episodes))
            for cell in campaign.cells
            for i, start in enumerate(range(0, episodes, size))]


@dataclass(frozen=True)
class CampaignContext:
    """
    What a worker needs to fly any chunk of a campaign: plain data only (no file, no handle).

    Sent once to the cluster (``scatter``) and shared by every chunk's task.

    Attributes
    ----------
    scenario_config : dict
        The scenario file's content.
    scenario_digest : str
        Its SHA-256 (the key of the worker's cache).
    cells : tuple of Cell
        Settings of every cell.
    seed : int
        Campaign seed.
    model_check_life : int
        Episodes the model check carries over (a life starts at every multiple).

    """

    scenario_config: dict[str, Any]
    scenario_digest: str
    cells: tuple[Cell, ...]
    seed: int
    model_check_life: int = 1


def context_of(campaign: Campaign) -> CampaignContext:
    """Build the worker context of ``campaign``: its scenario, cells and seed."""
    return CampaignContext(campaign.scenario_config, campaign.scenario_digest(), campaign.cells,
                           campaign.seed, campaign.model_check_life)


@dataclass(frozen=True)
class ChunkResult:
    """
    A flown chunk: its tables of episodes and timings.

    Attributes
    ----------
    chunk : Chunk
        Which one.
    episodes : pyarrow.Table
        One row per episode (:func:`episode_schema`).
    timings : pyarrow.Table
        One row per episode (:func:`timing_schema`).

    """

    chunk: Chunk
    episodes: pa.Table
    timings: pa.Table


def episode_schema(n: int, m: int) -> pa.Schema:
    """
    Columns of ``episodes.parquet``.

    Parameters
    ----------
    n, m : int
        State and input dimensions.

    Returns
    -------
    pyarrow.Schema
        ``cell, episode, seed, success, docked, cost, certified_steps, fallback_steps,
        fallback_proven, violated_step, min_margin, risk_spent, open_loop_cost,
        open_loop_lower_bound, open_loop_gap, fallback_reason, books_exceeded_step,
        sampled_steps, certificates, books_void, x0_0 .. x0_{n-1}, xf_0 .. xf_{n-1}, states,
        inputs, model_check, model_rejected_after, model_cause, model_statistic`` (the
        books' and the model check's fields: :class:`~ccoc_ros.closed_loop.episode.EpisodeRecord`;
        ``states``: the flown trajectory, ``(N + 1) * n`` values
        row by row; ``inputs``: ``N * m``). ``open_loop_cost`` is null when the first solve
        failed, the lower bound and gap unless the cell's planner has ``lower_bound: first``
        (or ``every``), ``min_margin`` when the scenario has no constraint; no column holds
        ``nan``.

    """
    fields = [('cell', pa.int32()), ('episode', pa.int64()), ('seed', pa.int64()),
              ('success', pa.bool_()), ('docked', pa.bool_()), ('cost', pa.float64()),
              ('certified_steps', pa.int32()), ('fallback_steps', pa.int32()),
              ('fallback_proven', pa.int32()), ('violated_step', pa.int32()),
              ('min_margin', pa.float64()), ('risk_spent', pa.float64()),
              ('open_loop_cost', pa.float64()), ('open_loop_lower_bound', pa.float64()),
              ('open_loop_gap', pa.float64()), ('fallback_reason', pa.string()),
              ('books_exceeded_step', pa.int32()), ('sampled_steps', pa.int32()),
              ('certificates', pa.string()), ('books_void', pa.bool_())]
    fields += [(f'x0_{i}', pa.float64()) for i in range(n)]
    fields += [(f'xf_{i}', pa.float64()) for i in range(n)]
    fields += [('states', pa.list_(pa.float64())), ('inputs', pa.list_(pa.float64()))]
    return pa.schema(fields + MODEL_FIELDS)


#: The model check's columns of the episode table (issue 27): a part saved before them is
#: kept on a resume and read with nulls there, as the timing table's of issue 26.
MODEL_FIELDS = [('model_check', pa.string()), ('model_rejected_after', pa.int32()),
                ('model_cause', pa.string()), ('model_statistic', pa.float64())]


#: Columns the timing table gained after folders were flown without them (issue 26): a part
#: saved before has all the others and is kept on a resume, read with these as nulls.
TIMING_COLUMNS_ADDED = ('step_time_median_ms', 'step_times_ms')
#: Columns the episode table gained the same way (issue 27).
EPISODE_COLUMNS_ADDED = tuple(name for name, _ in MODEL_FIELDS)


def timing_schema() -> pa.Schema:
    """
    Columns of ``timings.parquet``: what depends on the machine, not on the seed.

    Returns
    -------
    pyarrow.Schema
        ``cell, episode, solve_time_median_ms, solve_time_p90_ms, solve_time_max_ms,
        solve_times_ms`` (per step: the wall time of each re-plan), ``solve_deadline_ms``
        (the cell's ``solve_deadline``, null without one), ``deadline_misses`` (re-plans of
        the episode longer than the deadline, as the planner counted them; 0 without one),
        ``worker`` (``host:pid``), and ``step_time_median_ms``, ``step_times_ms`` (the
        simulator's step: the draw of ``B(k)`` and the plant). All times in ms.

    """
    return pa.schema([('cell', pa.int32()), ('episode', pa.int64()),
                      ('solve_time_median_ms', pa.float64()),
                      ('solve_time_p90_ms', pa.float64()),
                      ('solve_time_max_ms', pa.float64()),
                      ('solve_times_ms', pa.list_(pa.float64())),
                      ('solve_deadline_ms', pa.float64()), ('deadline_misses', pa.int32()),
                      ('worker', pa.string()), ('step_time_median_ms', pa.float64()),
                      ('step_times_ms', pa.list_(pa.float64()))])


def _or_null(value: float) -> float | None:
    """Store a missing number (``nan``, or ``inf`` for no constraint at all) as null."""
    return float(value) if np.isfinite(value) else None


def episode_table(cell: int, seed: int, records: list[EpisodeRecord], n: int,
                  m: int) -> pa.Table:
    """
    Arrow table of flown episodes.

    Parameters
    ----------
    cell : int
        Their cell.
    seed : int
        Campaign seed.
    records : list of EpisodeRecord
        The episodes.
    n, m : int
        State and input dimensions.

    Returns
    -------
    pyarrow.Table
        With :func:`episode_schema`.

    """
    x0 = np.array([r.states[0] for r in records]).reshape(-1, n)
    xf = np.array([r.states[-1] for r in records]).reshape(-1, n)
    columns: dict[str, Any] = {
        'cell': [cell] * len(records), 'episode': [r.episode for r in records],
        'seed': [seed] * len(records), 'success': [r.success for r in records],
        'docked': [r.docked for r in records], 'cost': [r.cost for r in records],
        'certified_steps': [r.certified_steps for r in records],
        'fallback_steps': [r.fallback_steps for r in records],
        'fallback_proven': [r.fallback_proven for r in records],
        'violated_step': [r.violated_step for r in records],
        'min_margin': [_or_null(r.min_margin) for r in records],
        'risk_spent': [r.risk_spent for r in records],
        'open_loop_cost': [_or_null(r.open_loop_cost) for r in records],
        'open_loop_lower_bound': [_or_null(r.open_loop_lower_bound) for r in records],
        'open_loop_gap': [_or_null(r.open_loop_gap) for r in records],
        'fallback_reason': [r.fallback_reasons[0] if r.fallback_reasons else ''
                            for r in records],
        'books_exceeded_step': [r.books_exceeded_step for r in records],
        'sampled_steps': [r.sampled_steps for r in records],
        'certificates': [r.certificates for r in records],
        'books_void': [r.books_void for r in records]}
    for i in range(n):
        columns[f'x0_{i}'] = x0[:, i]
        columns[f'xf_{i}'] = xf[:, i]
    columns['states'] = [r.states.ravel() for r in records]
    columns['inputs'] = [r.inputs.ravel() for r in records]
    columns['model_check'] = [r.model_check for r in records]
    columns['model_rejected_after'] = [r.model_rejected_after for r in records]
    columns['model_cause'] = [r.model_cause for r in records]
    columns['model_statistic'] = [r.model_statistic for r in records]
    return pa.Table.from_pydict(columns, schema=episode_schema(n, m))


def timing_table(cell: int, records: list[EpisodeRecord], deadline: float | None = None,
                 misses: list[int] | None = None) -> pa.Table:
    """
    Arrow table of the episodes' solve times.

    Parameters
    ----------
    cell : int
        Their cell.
    records : list of EpisodeRecord
        The episodes.
    deadline : float, optional
        The cell's ``solve_deadline``, s (default: none).
    misses : list of int, optional
        Deadline misses of each episode, as the planner counted them (default: 0 each).

    Returns
    -------
    pyarrow.Table
        With :func:`timing_schema`.

    """
    worker = f'{socket.gethostname()}:{os.getpid()}'
    times = [r.solve_times_ms for r in records]
    return pa.Table.from_pydict({
        'cell': [cell] * len(records), 'episode': [r.episode for r in records],
        'solve_time_median_ms': [float(np.median(t)) if t.size else None for t in times],
        'solve_time_p90_ms': [float(np.percentile(t, 90)) if t.size else None for t in times],
        'solve_time_max_ms': [float(np.max(t)) if t.size else None for t in times],
        'solve_times_ms': times,
        'solve_deadline_ms': [None if deadline is None else deadline * 1e3] * len(records),
        'deadline_misses': [0] * len(records) if misses is None else misses,
        'worker': [worker] * len(records),
        'step_time_median_ms': [float(np.median(r.step_times_ms)) if r.step_times_ms.size
                                else None for r in records],
        'step_times_ms': [r.step_times_ms for r in records]}, schema=timing_schema())


#: Per worker process: (scenario digest, settings, plant, fault) -> (scenario, planner, simulator).
_Loop = tuple[Scenario, RecedingHorizonPlanner, Simulator]
_WORKER_CACHE: OrderedDict[tuple[str, str, str, str], _Loop] = OrderedDict()
_CACHE_SIZE = 8


def _loop_of(context: CampaignContext,
             cell: Cell) -> tuple[Scenario, RecedingHorizonPlanner, Simulator]:
    key = (context.scenario_digest, repr(cell.planner), cell.plant.value, repr(cell.fault))
    entry = _WORKER_CACHE.get(key)
    if entry is None:
        scenario = load_scenario(context.scenario_config)
        entry = (scenario, RecedingHorizonPlanner(scenario, cell.planner),
                 Simulator(scenario, context.seed, plant=cell.plant, fault=cell.fault))
        _WORKER_CACHE[key] = entry
        while len(_WORKER_CACHE) > _CACHE_SIZE:
            _WORKER_CACHE.popitem(last=False)
    _WORKER_CACHE.move_to_end(key)
    return entry


def run_chunk(context: CampaignContext, chunk: Chunk) -> ChunkResult:
    """
    Fly one chunk (the task a worker runs).

    Parameters
    ----------
    context : CampaignContext
        The campaign's scenario, cells and seed.
    chunk : Chunk
        The episodes to fly.

    Returns
    -------
    ChunkResult

    """
    from threadpoolctl import threadpool_limits
    cell = context.cells[chunk.cell]
    scenario, planner, sim = _loop_of(context, cell)
    records, misses = [], []
    with threadpool_limits(1):      # one core per worker: no BLAS oversubscription
        for e in range(chunk.start, chunk.stop):
            before = planner.deadline.misses          # the planner's book spans its episodes
            records.append(fly_episode(planner, sim, seed=context.seed, episode=e,
                                       dispersion=cell.dispersion,
                                       fresh_check=e % context.model_check_life == 0))
            misses.append(planner.deadline.misses - before)
    return ChunkResult(chunk, episode_table(chunk.cell, context.seed, records, scenario.n,
                                            scenario.m),
                       timing_table(chunk.cell, records, cell.planner.solve_deadline, misses))
