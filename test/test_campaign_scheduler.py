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
The scale path for real: ``dask scheduler`` and two ``dask worker`` processes on loopback.

The cluster is started with dask's own command line, exactly as on a set of machines (the
README says how), and ``ccoc campaign --scheduler tcp://127.0.0.1:PORT`` flies the small
campaign on it: the table is the one of a single process, and both workers took part.
"""

import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time

from ccoc_ros.campaign.config import load_campaign
from ccoc_ros.campaign.store import read_episodes, read_timings
import pytest
from support.campaigns import free_port, reference_table, write_campaign

DASK = Path(sys.executable).with_name('dask')


@pytest.fixture
def cluster(tmp_path):
    """Start a dask scheduler and two single-threaded workers, on 127.0.0.1 only."""
    if not DASK.exists() and shutil.which('dask') is None:
        pytest.skip('the dask command line is not installed')
    dask = str(DASK if DASK.exists() else shutil.which('dask'))
    port = free_port()
    address = f'tcp://127.0.0.1:{port}'
    logs = tmp_path / 'logs'
    logs.mkdir()
    # Every process keeps its scratch space under tmp_path (not the shared
    # /tmp/dask-scratch-space, which the CLI processes left behind before).
    scratch = tmp_path / 'scratch'
    env = {**os.environ, 'DASK_TEMPORARY_DIRECTORY': str(scratch)}
    shared = Path(tempfile.gettempdir()) / 'dask-scratch-space'
    existed = shared.exists()
    procs = [subprocess.Popen([dask, 'scheduler', '--host', '127.0.0.1', '--port', str(port),
                               '--no-dashboard'], stdout=subprocess.DEVNULL,
                              stderr=open(logs / 'scheduler.txt', 'w'), cwd=tmp_path, env=env)]
    try:
        for i in range(2):
            procs.append(subprocess.Popen(
                [dask, 'worker', address, '--host', '127.0.0.1', '--nworkers', '1',
                 '--nthreads', '1', '--no-dashboard', '--local-directory',
                 str(tmp_path / f'w{i}'), '--name', f'w{i}'],
                stdout=subprocess.DEVNULL, stderr=open(logs / f'worker{i}.txt', 'w'),
                cwd=tmp_path, env=env))
        _wait_for_workers(address, 2, procs, logs)
        yield address
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                proc.kill()
    assert existed or not shared.exists(), f'the dask processes left {shared}'


def _wait_for_workers(address, count, procs, logs, timeout=90.0):
    from distributed import Client
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for proc in procs:
            assert proc.poll() is None, [p.read_text() for p in logs.iterdir()]
        try:
            with Client(address, timeout='2s') as client:
                client.wait_for_workers(count, timeout=deadline - time.monotonic())
                return
        except (OSError, TimeoutError):
            time.sleep(0.5)
    raise AssertionError(f'{count} workers did not join {address} in {timeout} s')


def test_a_campaign_on_a_running_scheduler_gives_the_same_table(cluster, tmp_path):
    path = write_campaign(tmp_path)
    out = tmp_path / 'out'
    proc = subprocess.run([sys.executable, '-m', 'ccoc_ros.tools.cli', 'campaign', str(path),
                           '--out', str(out), '--scheduler', cluster, '--json'],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary['workers'] == 2 and summary['episodes'] == 24
    assert read_episodes(out).equals(reference_table(load_campaign(path)))
    # both workers flew chunks: the work was spread, not run by one of them
    assert len(set(read_timings(out)['worker'].to_pylist())) == 2
    assert f'scheduler {cluster}, 2 workers' in proc.stderr
