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
Campaign runs: identical tables for any worker count and in one process, resume, summaries.

A small seeded campaign (two cells of a dispersed ``paper_beta``) is flown in one process
chunk by chunk in reverse order (the reference), on LocalClusters of one and two workers, and
resumed from a folder with chunks missing: every table is the reference, column by column.
The Parquet files are read back with pyarrow and with duckdb and checked against
``summary.json``.
"""

import fcntl
import json
import subprocess
import time

from ccoc_ros.campaign.chunks import context_of, plan_chunks, run_chunk
from ccoc_ros.campaign.config import load_campaign
from ccoc_ros.campaign.runner import check_address, run_campaign
from ccoc_ros.campaign.store import read_episodes, read_timings
from ccoc_ros.campaign.summary import summarize
from ccoc_ros.closed_loop.dispersion import Dispersion
from ccoc_ros.closed_loop.episode import closed_loop
from ccoc_ros.errors import ConfigError
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from support.campaigns import cli, free_port, reference_table, write_campaign
from support.command import cli_run


@pytest.fixture(scope='module')
def flown(tmp_path_factory):
    """Fly the small campaign: its reference table and runs on 1 and 2 LocalCluster workers."""
    base = tmp_path_factory.mktemp('campaign')
    campaign = load_campaign(write_campaign(base))
    runs = {w: run_campaign(campaign, base / f'w{w}', workers=w, quiet=True) for w in (1, 2)}
    return campaign, reference_table(campaign), runs, base


def test_tables_are_identical_for_any_worker_count_and_order(flown):
    campaign, reference, runs, base = flown
    assert reference.num_rows == campaign.total_episodes == 24
    for workers, run in runs.items():
        table = read_episodes(base / f'w{workers}')
        assert table.schema.equals(reference.schema)
        assert table.equals(reference), f'--workers {workers}'
        assert run.summary['workers'] == workers and run.flown == 8 and run.resumed == 0
    # the columns the issue asks for, with the dispersed initial states
    names = set(reference.column_names)
    assert {'cell', 'episode', 'seed', 'success', 'cost', 'certified_steps', 'fallback_steps',
            *(f'x0_{i}' for i in range(6))} <= names
    x0 = np.column_stack([reference[f'x0_{i}'].to_numpy() for i in range(6)])
    offset = x0 - campaign.scenario.x0
    assert np.all(np.abs(offset[:, :3]) <= 0.5) and np.all(np.abs(offset[:, 3:]) <= 1e-3)
    assert len(np.unique(offset[:, 0])) == 12               # 12 episodes, 12 initial states
    # common random numbers: episode e starts from the same state in both cells
    np.testing.assert_array_equal(x0[:12], x0[12:])


def test_the_episode_loop_is_the_one_closed_loop_flies(flown):
    campaign, reference, _, _ = flown
    cell = campaign.cells[1]                 # alpha 0.15: the scenario's own
    res = closed_loop(campaign.scenario, episodes=12, seed=5, config=cell.planner,
                      dispersion=Dispersion('uniform', campaign.dispersion.width))
    rows = reference.filter(pa.array(reference['cell'].to_numpy() == 1))
    assert res.satisfaction == pytest.approx(np.mean(rows['success'].to_numpy()))
    assert res.mean_cost == pytest.approx(np.mean(rows['cost'].to_numpy()), rel=1e-12)
    assert res.certified_steps == int(np.sum(rows['certified_steps'].to_numpy()))


def test_parquet_opens_with_pyarrow_and_duckdb_and_matches_the_summary(flown):
    duckdb = pytest.importorskip('duckdb')
    _, reference, _, base = flown
    out = base / 'w2'
    summary = json.loads((out / 'summary.json').read_text())
    table = pq.read_table(out / 'episodes.parquet')          # the dataset directory
    assert table.num_rows == summary['episodes'] == 24
    con = duckdb.connect()
    avg, count, cost = con.execute(
        f"SELECT avg(success::INT), count(*), avg(cost) FROM '{out}/episodes.parquet'").fetchone()
    assert count == summary['episodes']
    assert avg == pytest.approx(summary['satisfaction'], abs=1e-12)
    assert cost == pytest.approx(summary['mean_cost'], rel=1e-12)
    query = ('SELECT cell, sum(success::INT), count(*) FROM '
             f"'{out}/episodes.parquet' GROUP BY cell ORDER BY cell")
    rows = con.execute(query).fetchall()
    assert [(c['cell'], c['successes'], c['episodes']) for c in summary['cells']] == rows
    for key in ('episodes', 'successes', 'satisfaction', 'ci_low', 'ci_high', 'mean_cost',
                'wall_time_s', 'workers'):
        assert key in summary and all(key in c or key in ('wall_time_s', 'workers')
                                      for c in summary['cells'])
    assert 0 <= summary['ci_low'] <= summary['satisfaction'] <= summary['ci_high'] <= 1
    assert summary['cells'][0]['target'] == pytest.approx(0.9)
    timings = read_timings(out)
    assert timings.num_rows == 24 and timings['solve_times_ms'][0].as_py()
    assert all(len(t) == 5 for t in timings['solve_times_ms'].to_pylist())


def _check_solve_time_columns(timings):
    """Check the per-episode solve-time columns against the recorded per-plan times."""
    for row in timings.to_pylist():
        times = np.asarray(row['solve_times_ms'])
        assert row['solve_time_median_ms'] == pytest.approx(np.median(times))
        assert row['solve_time_p90_ms'] == pytest.approx(np.percentile(times, 90))
        assert row['solve_time_max_ms'] == pytest.approx(times.max())
        deadline = row['solve_deadline_ms']
        expected = 0 if deadline is None else int(np.sum(times > deadline))
        assert row['deadline_misses'] == expected, row


def test_the_timing_table_has_the_columns_of_a_deadline_plot(flown):
    _, _, _, base = flown
    timings = read_timings(base / 'w1')
    assert {'solve_time_median_ms', 'solve_time_p90_ms', 'solve_time_max_ms', 'solve_times_ms',
            'solve_deadline_ms', 'deadline_misses'} <= set(timings.column_names)
    _check_solve_time_columns(timings)
    # No deadline in this campaign: null, nothing missed, no miss rate.
    assert timings['solve_deadline_ms'].null_count == timings.num_rows
    summary = json.loads((base / 'w1' / 'summary.json').read_text())
    assert summary['deadline_misses'] == 0 and summary['deadline_miss_rate'] is None
    assert all(c['solve_deadline_ms'] is None for c in summary['cells'])


@pytest.fixture(scope='module')
def deadlines(tmp_path_factory):
    """Fly (in this process) two episodes per cell with a 1e-6 s and a 3600 s deadline."""
    base = tmp_path_factory.mktemp('deadline')
    campaign = load_campaign(write_campaign(base, episodes=2, chunk_size=1,
                                            sweep={'solve_deadline': [1e-6, 3600.0]}))
    context = context_of(campaign)
    results = [run_chunk(context, chunk) for chunk in plan_chunks(campaign)]
    return (campaign, pa.concat_tables([r.episodes for r in results]),
            pa.concat_tables([r.timings for r in results]))


def test_the_deadline_columns_count_the_plans_above_the_deadline(deadlines):
    campaign, episodes, timings = deadlines
    _check_solve_time_columns(timings)
    horizon = campaign.scenario.horizon
    by_cell = {c: timings.filter(pa.array(timings['cell'].to_numpy() == c)) for c in (0, 1)}
    assert by_cell[0]['solve_deadline_ms'].to_pylist() == [1e-3, 1e-3]
    assert by_cell[0]['deadline_misses'].to_pylist() == [horizon, horizon]     # every plan
    assert by_cell[1]['solve_deadline_ms'].to_pylist() == [3.6e6, 3.6e6]
    assert by_cell[1]['deadline_misses'].to_pylist() == [0, 0]                 # none
    # A miss changes no plan: both cells fly the same episodes.
    rows = [episodes.filter(pa.array(episodes['cell'].to_numpy() == c)) for c in (0, 1)]
    assert rows[0]['cost'].to_pylist() == rows[1]['cost'].to_pylist()
    summary = summarize(campaign, episodes, timings, runs=[], chunks=4, chunks_resumed=0)
    cells = summary['cells']
    assert [c['solve_deadline_ms'] for c in cells] == [1e-3, 3.6e6]
    assert [c['deadline_misses'] for c in cells] == [2 * horizon, 0]
    assert [c['deadline_miss_rate'] for c in cells] == [1.0, 0.0]
    assert summary['deadline_miss_rate'] == 0.5


def test_a_lower_bound_cell_fills_the_open_loop_gap_columns(tmp_path):
    """``lower_bound: first`` against ``off``: the same episodes, the bound only in the first."""
    campaign = load_campaign(write_campaign(tmp_path, episodes=2, chunk_size=2,
                                            sweep={'lower_bound': ['first', 'off']}))
    context = context_of(campaign)
    table = pa.concat_tables([run_chunk(context, c).episodes for c in plan_chunks(campaign)])
    rows = [table.filter(pa.array(table['cell'].to_numpy() == c)).to_pylist() for c in (0, 1)]
    for bounded, plain in zip(*rows):
        assert 0.0 < bounded['open_loop_lower_bound'] <= bounded['open_loop_cost']
        assert bounded['open_loop_gap'] == pytest.approx(
            1.0 - bounded['open_loop_lower_bound'] / bounded['open_loop_cost'])
        assert plain['open_loop_lower_bound'] is None and plain['open_loop_gap'] is None
        assert bounded['cost'] == plain['cost']


def test_a_life_carries_the_check_and_widen_learns_from_it(tmp_path):
    """``model_check_life``: a degraded thruster is widened for within a life, not across."""
    campaign = load_campaign(write_campaign(
        tmp_path, episodes=12, chunk_size=6, model_check_life=6,
        fault={'efficiency': 0.9}, sweep={'on_model_rejected': ['report', 'widen']}))
    assert campaign.identity()['model_check_life'] == 6
    context = context_of(campaign)
    table = pa.concat_tables([run_chunk(context, c).episodes for c in plan_chunks(campaign)])
    rows = {c: sorted(table.filter(pa.array(table['cell'].to_numpy() == c)).to_pylist(),
                      key=lambda r: r['episode']) for c in (0, 1)}
    widened = ['-widened' in r['certificates'] for r in rows[1]]
    assert not any('-widened' in r['certificates'] for r in rows[0])        # report
    assert widened[0] is False and widened[6] is False     # a life's first episode: afresh
    assert all(widened[2:6]) and all(widened[8:])          # once it has seen enough
    assert all(r['model_check'] == 'rejected' for r in rows[0] + rows[1])
    assert sum(r['success'] for r in rows[1]) > sum(r['success'] for r in rows[0])
    # one life in a chunk of its own: the same episodes whatever the order they are flown in
    again = pa.concat_tables([run_chunk(context, c).episodes
                              for c in reversed(plan_chunks(campaign))])
    assert again.sort_by([('cell', 'ascending'), ('episode', 'ascending')]).equals(
        table.sort_by([('cell', 'ascending'), ('episode', 'ascending')]))


def test_the_summary_and_figures_are_written(flown):
    _, _, runs, base = flown
    out = base / 'w1'
    text = (out / 'summary.md').read_text()
    assert '| 0 | alpha=0.1 |' in text and 'Clopper-Pearson' in text
    for name in ('trajectories.png', 'fuel.png', 'satisfaction.png', 'solve_times.png',
                 'deadline.png'):
        data = (out / name).read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 10_000, name
    assert not list((out / '.tmp').iterdir())


def test_a_resume_flies_only_the_missing_chunks(flown, tmp_path):
    campaign, reference, _, base = flown
    out = tmp_path / 'partial'
    subprocess.run(['cp', '-r', str(base / 'w1'), str(out)], check=True)
    parts = sorted((out / 'episodes.parquet').iterdir())
    for part in parts[1::3]:            # chunks lost (as if never finished)
        part.unlink()
    (out / 'summary.json').unlink()
    run = run_campaign(campaign, out, workers=1, quiet=True)
    assert (run.flown, run.resumed) == (3, 5)
    assert read_episodes(out).equals(reference)
    assert run.summary['chunks_resumed'] == 5
    # the times are the runs' own: summed, and this run's rate from its 9 episodes
    runs = json.loads((out / 'runs.json').read_text())
    assert [(r['chunks'], r['episodes'], r['workers']) for r in runs] == [(8, 24, 1), (3, 9, 1)]
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['runs'] == 2 and summary['workers'] == 1
    assert summary['wall_time_s'] == pytest.approx(sum(r['wall_time_s'] for r in runs))
    assert summary['episodes_per_s'] == pytest.approx(9 / runs[-1]['wall_time_s'])
    # nothing left to fly: no cluster started, the summary is left as it is
    said = []
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    run = run_campaign(campaign, out, workers=1, quiet=True, say=said.append)
    assert (run.flown, run.resumed) == (0, 8) and run.summary == summary
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert said and said[-1].startswith('nothing to do: all 8 chunks')


def test_another_campaign_in_the_folder_is_refused(flown, tmp_path):
    _, _, _, base = flown
    out = base / 'w1'
    before = sorted(p.name for p in (out / 'episodes.parquet').iterdir())
    proc = cli_run('campaign', write_campaign(tmp_path, seed=6), '--out', out, '--workers', 1)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count('\n') == 1 and 'seed (5 there, 6 now)' in proc.stderr
    proc = cli_run('campaign', write_campaign(tmp_path), '--out', out, '--episodes', 13)
    assert proc.returncode == 2 and 'episodes (12 there, 13 now)' in proc.stderr
    assert sorted(p.name for p in (out / 'episodes.parquet').iterdir()) == before


def test_a_folder_in_use_is_refused(flown, tmp_path):
    campaign = flown[0]
    out = tmp_path / 'busy'
    out.mkdir()
    with open(out / '.lock', 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        with pytest.raises(ConfigError, match='another campaign is writing'):
            run_campaign(campaign, out, workers=1, quiet=True)


def test_a_file_as_out_is_refused(flown, tmp_path):
    (tmp_path / 'f').write_text('')
    with pytest.raises(ConfigError, match='not a folder'):
        run_campaign(flown[0], tmp_path / 'f', workers=1, quiet=True)


def test_a_scheduler_that_does_not_answer_is_one_line_exit_2(tmp_path):
    path = write_campaign(tmp_path)
    start = time.monotonic()
    proc = cli('campaign', path, '--out', tmp_path / 'o', '--scheduler',
               f'tcp://127.0.0.1:{free_port()}', timeout=60)
    elapsed = time.monotonic() - start
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert 'no dask scheduler answers at tcp://127.0.0.1:' in proc.stderr
    assert elapsed < 30          # 5 s connect timeout + interpreter start-up on a loaded box
    assert not (tmp_path / 'o').exists()        # a refused run leaves no folder behind


@pytest.mark.parametrize('address', [
    'localhost:8786', 'http://127.0.0.1:8786', '', 'tcp://127.0.0.1:notaport', 'inproc://foo',
    'tcp://[::1', 'tcp://[::1]', 'tcp://[::g]:8786', 'tcp://host:0', 'tcp://host:65536',
    'tcp://999.0.0.1:8786', 'tcp://a b:8786', 'tcp://user@host:8786', 'ucx://host:8786',
    'tcp://host:8786/x'])
def test_a_malformed_scheduler_address_is_refused(address):
    with pytest.raises(ConfigError, match='--scheduler: expected an address'):
        check_address(address)


@pytest.mark.parametrize('address', ['tcp://127.0.0.1:8786', 'tls://node-7.example.org:1',
                                     'tcp://[::1]:65535', 'tcp://localhost:8786'])
def test_a_well_formed_scheduler_address_is_accepted(address):
    assert check_address(address) == address


def test_the_cli_prints_the_summary(flown, tmp_path):
    _, _, _, base = flown
    proc = cli('campaign', write_campaign(tmp_path), '--out', base / 'w2', '--json')
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    # a finished folder: summary.json as the run that finished it wrote it
    assert summary == json.loads((base / 'w2' / 'summary.json').read_text())
    assert summary['episodes'] == 24 and summary['chunks_resumed'] == 0
    assert summary['workers'] == 2 and summary['wall_time_s'] > 0
    proc = cli_run('campaign', write_campaign(tmp_path), '--out', base / 'w2')
    assert proc.returncode == 0 and 'satisfaction' in proc.stdout and 'alpha=0.1' in proc.stdout
    assert 'nothing to do: all 8 chunks' in proc.stderr
    assert '%|' not in proc.stderr            # no progress bar without a terminal
