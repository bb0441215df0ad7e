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
Campaign faults made for real: SIGINT and SIGKILL of the client, a killed worker, a full disk.

Signals and a full disk also strike outside the chunk loop: while the LocalCluster starts, and
while the summary and figures are written.

Each run flies a campaign long enough to be hit mid-way (20 chunks of 3 episodes), in a fresh
``ccoc campaign`` process; the test waits until some chunks are saved, strikes, and then checks
that every saved chunk is intact and that the same campaign finishes in the folder with the table
of an uninterrupted run (computed in this process, chunk by chunk). The runs that do not test a
LocalCluster of their own (its start, its workers, its scratch folder) fly on the module's
running cluster (``--scheduler``), and the finishing runs are made in this process.
"""

import json
import os
import signal
import subprocess
import sys
import time

from ccoc_ros.campaign.config import load_campaign
from ccoc_ros.campaign.runner import run_campaign
from ccoc_ros.campaign.store import read_episodes
import psutil
import pyarrow.parquet as pq
import pytest
from support.campaigns import reference_table, write_campaign
from support.dask_cluster import shared_cluster
from support.disk import tmpfs_or_skip

LONG = {'episodes': 30, 'chunk_size': 3}        # 2 cells x 10 chunks
CHUNKS = 20


@pytest.fixture(scope='module')
def long_campaign(tmp_path_factory):
    base = tmp_path_factory.mktemp('long')
    path = write_campaign(base, **LONG)
    return path, reference_table(load_campaign(path))


@pytest.fixture(scope='module')
def scheduler():
    """Return the address of the module's running cluster (two worker processes)."""
    with shared_cluster() as address:
        yield address


SHORT = {'episodes': 6, 'chunk_size': 3}         # 2 cells x 2 chunks: for the summary stage


@pytest.fixture(scope='module')
def short_campaign(tmp_path_factory):
    base = tmp_path_factory.mktemp('short')
    path = write_campaign(base, **SHORT)
    return path, reference_table(load_campaign(path))


def start(path, out, *extra, env=None):
    return subprocess.Popen([sys.executable, '-m', 'ccoc_ros.tools.cli', 'campaign', str(path),
                             '--out', str(out), '--quiet', *map(str, extra)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env=env)


def wait_for_chunks(out, count, proc, timeout=120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        parts = list((out / 'episodes.parquet').glob('*.parquet')) if out.exists() else []
        if len(parts) >= count:
            return len(parts)
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError(f'fewer than {count} chunks saved in {timeout} s')


def saved_parts_are_intact(out):
    for part in (out / 'episodes.parquet').glob('*.parquet'):
        assert pq.read_table(part).num_rows == 3, part


def finish(path, out, reference, scheduler):
    """Finish the campaign in ``out`` on the running cluster; return its summary."""
    run = run_campaign(load_campaign(path), out, scheduler=scheduler, quiet=True)
    assert read_episodes(out).equals(reference)
    return run.summary


def finish_cli(path, out, reference, workers, env):
    """Finish the campaign with the command that was struck, on a LocalCluster of its own."""
    proc = subprocess.run([sys.executable, '-m', 'ccoc_ros.tools.cli', 'campaign', str(path),
                           '--out', str(out), '--quiet', '--workers', str(workers), '--json'],
                          capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr
    assert read_episodes(out).equals(reference)
    return json.loads(proc.stdout)


def scratch_env(tmp_path):
    """Return an environment whose temporary folder is a fresh ``tmp_path/scratch``."""
    scratch = tmp_path / 'scratch'
    scratch.mkdir()
    return scratch, dict(os.environ, TMPDIR=str(scratch))


def gone(pids, timeout=30.0):
    """Wait until none of the processes is alive (zombies count as gone)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        alive = [p for p in pids if psutil.pid_exists(p)
                 and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
        if not alive:
            return True
        time.sleep(0.2)
    return False


@pytest.mark.parametrize('sig,cluster', [(signal.SIGINT, 'local'), (signal.SIGTERM, 'running')])
def test_a_signal_keeps_every_completed_chunk_and_the_same_command_resumes(
        long_campaign, scheduler, tmp_path, sig, cluster):
    path, reference = long_campaign
    out = tmp_path / 'out'
    proc = start(path, out, *(['--workers', 1] if cluster == 'local'
                              else ['--scheduler', scheduler]))
    wait_for_chunks(out, 3, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == [err.strip()], err       # one line
    saved = len(list((out / 'episodes.parquet').glob('*.parquet')))
    assert err == (f'ccoc: interrupted ({sig.name}): {saved} of {CHUNKS} chunks saved in {out}; '
                   'run the same command to resume\n')
    assert 3 <= saved < CHUNKS
    saved_parts_are_intact(out)
    summary = finish(path, out, reference, scheduler)
    assert summary['chunks_resumed'] == saved


def test_a_killed_client_loses_nothing_saved_and_leaves_no_worker(long_campaign, tmp_path):
    path, reference = long_campaign
    out = tmp_path / 'out'
    scratch, env = scratch_env(tmp_path)
    proc = start(path, out, '--workers', 2, env=env)
    wait_for_chunks(out, 3, proc)
    family = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
    assert family, 'the LocalCluster runs worker processes'
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=30)
    saved_parts_are_intact(out)
    assert gone(family), 'worker processes outlived their client'
    assert (out / '.tmp').exists()          # what was half-written stays out of the dataset
    assert len(list(scratch.glob('ccoc-dask-*'))) == 1     # the killed run's scratch folder
    summary = finish_cli(path, out, reference, workers=1, env=env)
    assert 3 <= summary['chunks_resumed'] < CHUNKS
    assert list(scratch.iterdir()) == []    # the next run removed it (its process is gone)


def test_a_killed_worker_has_its_chunk_flown_elsewhere(long_campaign, tmp_path):
    path, reference = long_campaign
    out = tmp_path / 'out'
    proc = start(path, out, '--workers', 2, '--json')
    wait_for_chunks(out, 2, proc)
    workers = [c for c in psutil.Process(proc.pid).children(recursive=True)
               if 'spawn_main' in ' '.join(c.cmdline())]
    assert len(workers) == 2, [c.cmdline() for c in workers]
    workers[0].kill()
    stdout, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert read_episodes(out).equals(reference)
    assert json.loads(stdout)['chunks_resumed'] == 0


def on_tmpfs(path, size, tmp_path, scheduler):
    """
    Run the campaign once with ``--out`` on a tmpfs of ``size`` in a private mount namespace.

    It flies on the running cluster at ``scheduler`` (the workers write nothing, the client
    does).

    Return its exit status (text), its stderr and a copy of what it left, ``tmp_path/kept``.
    """
    disk = tmp_path / 'disk'
    disk.mkdir()
    script = (f'mount -t tmpfs -o size={size} tmpfs {disk} && '
              f'{sys.executable} -m ccoc_ros.tools.cli campaign {path} --out {disk}/out '
              f'--quiet --scheduler {scheduler} 2> {tmp_path}/err; echo $? > {tmp_path}/rc; '
              f'cp -r {disk}/out {tmp_path}/kept; umount {disk}')
    subprocess.run(['unshare', '-m', '--propagation', 'private', 'sh', '-c', script],
                   check=True, timeout=300)
    return ((tmp_path / 'rc').read_text().strip(), (tmp_path / 'err').read_text(),
            tmp_path / 'kept')


def test_a_full_disk_stops_with_one_line_and_keeps_the_saved_chunks(
        long_campaign, scheduler, tmp_path):
    path, reference = long_campaign
    tmpfs_or_skip(tmp_path)
    # ~10 chunk parts fit (a part is ~8 KiB, its timings ~5 KiB): the disk fills mid-campaign.
    rc, err, kept = on_tmpfs(path, '160k', tmp_path, scheduler)
    assert rc == '1', err
    assert err.strip().splitlines() == [err.strip()], err
    assert 'No space left on device' in err and 'run the same command to resume' in err
    saved = len(list((kept / 'episodes.parquet').glob('*.parquet')))
    assert 1 <= saved < CHUNKS
    saved_parts_are_intact(kept)
    summary = finish(path, kept, reference, scheduler)
    assert summary['chunks_resumed'] == saved


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_the_cluster_starts_is_one_line_and_leaves_nothing(
        long_campaign, tmp_path, sig):
    path, _ = long_campaign
    scratch, env = scratch_env(tmp_path)
    proc = subprocess.Popen([sys.executable, '-m', 'ccoc_ros.tools.cli', 'campaign', str(path),
                             '--out', str(tmp_path / 'out'), '--quiet', '--workers', '2'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env=env)
    deadline = time.monotonic() + 120
    while not list(scratch.glob('ccoc-dask-*')):        # made just before the LocalCluster
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.01)
    family = [proc.pid]
    proc.send_signal(sig)
    try:
        family += [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        pass
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == [err.strip()], err
    assert err.startswith(f'ccoc: interrupted ({sig.name})'), err
    assert gone(family), 'worker processes outlived their client'
    assert list(scratch.iterdir()) == []


def test_a_signal_while_the_summary_is_written_keeps_the_chunks(short_campaign, scheduler,
                                                                tmp_path):
    path, reference = short_campaign
    out = tmp_path / 'out'
    proc = start(path, out, '--scheduler', scheduler)
    wait_for_chunks(out, 4, proc, timeout=300)
    proc.send_signal(signal.SIGTERM)            # all chunks saved: summary and figures now
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.skip('the run ended before the signal came')
    assert proc.returncode == 130, err
    assert err == (f'ccoc: interrupted (SIGTERM): 4 of 4 chunks saved in {out}; run the '
                   'same command to resume\n')
    assert not (out / 'summary.json').exists()
    summary = finish(path, out, reference, scheduler)
    assert summary['chunks_resumed'] == 4 and (out / 'trajectories.png').exists()


def test_a_full_disk_while_the_figures_are_written_is_exit_1(short_campaign, scheduler, tmp_path):
    path, reference = short_campaign
    tmpfs_or_skip(tmp_path)
    # what the chunks take on a tmpfs (whole pages), and 8 KiB more: no figure fits
    measured = tmp_path / 'measured'
    finish(path, measured, reference, scheduler)
    pages = sum(-(-p.stat().st_size // 4096) * 4096 for p in measured.rglob('*') if p.is_file()
                if p.suffix != '.png' and p.name not in ('summary.json', 'summary.md'))
    size = pages + 8 * 1024
    assert min(p.stat().st_size for p in measured.glob('*.png')) > 12 * 1024
    rc, err, kept = on_tmpfs(path, size, tmp_path, scheduler)
    assert rc == '1', err
    assert err.strip().splitlines() == [err.strip()], err
    assert 'No space left on device' in err and '4 of 4 chunks saved' in err, err
    saved_parts_are_intact(kept)
    assert not (kept / 'summary.json').exists()
    summary = finish(path, kept, reference, scheduler)     # room now: summary and figures written
    assert summary['chunks_resumed'] == 4
    assert (kept / 'summary.json').exists() and (kept / 'trajectories.png').exists()


FAILING = """
import dataclasses, sys
from ccoc_ros.campaign.config import load_campaign
from ccoc_ros.campaign.runner import run_campaign
from ccoc_ros.errors import CampaignError
campaign = load_campaign(sys.argv[1])
# a seed past 64 bits (what the file check refuses): every chunk raises on the worker
campaign = dataclasses.replace(campaign, seed=2 ** 64)
try:
    run_campaign(campaign, sys.argv[2], workers=1, quiet=True)
except CampaignError as exc:
    print(exc)
"""


def test_a_failed_chunk_is_reported_without_dask_logs(tmp_path):
    path = write_campaign(tmp_path, episodes=3, sweep={'alpha': [0.1]})
    proc = subprocess.run([sys.executable, '-c', FAILING, str(path), str(tmp_path / 'out')],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith('1 of 1 chunks failed (cell0000-chunk000000: '), proc.stdout
    assert proc.stderr == ''        # no 'Compute Failed' worker log
