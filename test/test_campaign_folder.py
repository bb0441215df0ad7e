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
What ``ccoc campaign`` does with its folder and its cluster, checked on real files and sockets.

A folder that is not a campaign is refused and left byte for byte as it was; damaged or foreign
files in the datasets are found on resume; a bad ``--scheduler`` is refused before anything is
written; a LocalCluster listens on loopback only, serves no dashboard on 8787 and leaves
nothing in the temporary folder.
"""

import json
import os
from pathlib import Path
import shutil
import socket
import subprocess
import sys
import threading
import time

from ccoc_ros.campaign.config import load_campaign
from ccoc_ros.campaign.runner import run_campaign
from ccoc_ros.campaign.store import read_episodes
import psutil
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from support.campaigns import cli, reference_table, ROOT, write_campaign
from support.command import cli_run


@pytest.fixture(scope='module')
def finished(tmp_path_factory):
    """Fly the small campaign once: its file, the finished folder and the reference table."""
    base = tmp_path_factory.mktemp('folder')
    path = write_campaign(base)
    campaign = load_campaign(path)
    run_campaign(campaign, base / 'done', workers=1, quiet=True)
    return path, base / 'done', reference_table(campaign)


def tree(folder):
    """Map every path under ``folder`` (hidden ones too) to its bytes (None: a folder)."""
    return {str(p.relative_to(folder)): None if p.is_dir() else p.read_bytes()
            for p in sorted(Path(folder).rglob('*'))}


def one_line(proc):
    err = proc.stderr.strip()
    assert err and err.splitlines() == [err], proc.stderr
    assert 'Traceback' not in proc.stderr
    return err


def test_an_ordinary_folder_is_refused_and_left_as_it_was(finished, tmp_path):
    path = finished[0]
    out = tmp_path / 'mine'
    (out / '.tmp').mkdir(parents=True)
    (out / '.tmp' / 'draft.txt').write_text('mine')
    (out / 'summary.json').write_text('{"mine": 1}\n')
    (out / 'fuel.png').write_bytes(b'my figure')
    before = tree(out)
    proc = cli_run('campaign', path, '--out', out, '--workers', 1)
    assert proc.returncode == 2, proc.stderr
    err = one_line(proc)
    assert err.startswith(f'ccoc: error: --out: {out} is not empty and holds no campaign')
    assert 'give a new or empty folder' in err
    assert tree(out) == before


@pytest.mark.parametrize('args', [['--out', ''], ['--out='], ['--out', ' ']])
def test_an_empty_out_is_refused(finished, tmp_path, args):
    (tmp_path / 'notes.txt').write_text('mine')
    before = tree(tmp_path)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(    # this package, from any folder
        [str(ROOT), *filter(None, os.environ.get('PYTHONPATH', '').split(os.pathsep))]))
    proc = cli('campaign', finished[0], *args, '--workers', 1, cwd=tmp_path, env=env,
               timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert one_line(proc) == 'ccoc: error: --out: expected a folder, got an empty path'
    assert tree(tmp_path) == before


def test_a_bad_scheduler_is_refused_before_anything_is_written(finished, tmp_path):
    path, done, _ = finished
    new = tmp_path / 'new'
    proc = cli_run('campaign', path, '--out', new, '--scheduler', 'tcp://127.0.0.1:notaport')
    assert proc.returncode == 2 and 'expected an address' in one_line(proc)
    assert not new.exists()
    proc = cli_run('campaign', path, '--out', new, '--scheduler', 'tcp://127.0.0.1:8786',
                   '--workers', 2)
    assert proc.returncode == 2, proc.stderr
    assert one_line(proc).startswith('ccoc: error: --workers: ')
    assert not new.exists()
    # a finished folder: the address is checked all the same, and nothing changes
    before = tree(done)
    proc = cli_run('campaign', path, '--out', done, '--scheduler', 'inproc://foo')
    assert proc.returncode == 2 and 'expected an address' in one_line(proc)
    assert tree(done) == before


def test_a_server_that_is_not_dask_is_one_line_exit_2(finished, tmp_path):
    server = socket.socket()
    server.bind(('127.0.0.1', 0))
    server.listen(8)
    stop = threading.Event()

    def answer():
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            with conn:
                try:
                    conn.sendall(b'HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n' * 4)
                except OSError:
                    pass

    thread = threading.Thread(target=answer, daemon=True)
    thread.start()
    try:
        out = tmp_path / 'o'
        proc = cli('campaign', finished[0], '--out', out, '--scheduler',
                   f'tcp://127.0.0.1:{server.getsockname()[1]}')
    finally:
        stop.set()
        thread.join()
        server.close()
    assert proc.returncode == 2, proc.stderr
    assert 'is not a dask scheduler' in one_line(proc)
    assert not out.exists()


def test_damaged_parts_are_flown_again(finished, tmp_path):
    path, done, reference = finished
    out = tmp_path / 'out'
    shutil.copytree(done, out)
    (out / 'summary.json').unlink()
    parts = sorted((out / 'episodes.parquet').iterdir())
    with open(parts[1], 'r+b') as f:           # cut off: no footer
        f.truncate(1000)
    pq.write_table(pq.read_table(parts[3]).slice(0, 2), parts[3])     # rows missing
    timings = out / 'timings.parquet' / parts[5].name
    pq.write_table(pa.table({'x': [1, 2, 3]}), timings)                # not its columns
    proc = cli_run('campaign', path, '--out', out, '--workers', 1, '--json')
    assert proc.returncode == 0, proc.stderr
    assert 'Traceback' not in proc.stderr
    [line] = [x for x in proc.stderr.splitlines() if 'damaged parts' in x]
    assert '3 damaged parts' in line and parts[1].name in line and 'unreadable' in line
    assert read_episodes(out).equals(reference)
    assert json.loads(proc.stdout)['chunks_resumed'] == 5


def test_a_folder_flown_before_the_step_time_columns_resumes_without_flying_again(
        finished, tmp_path):
    """Issue 26 added the simulator's step times to the timing table: older parts are kept."""
    from ccoc_ros.campaign.store import read_timings
    path, done, reference = finished
    out = tmp_path / 'out'
    shutil.copytree(done, out)
    (out / 'summary.json').unlink()
    for part in sorted((out / 'timings.parquet').iterdir())[:3]:
        old = pq.read_table(part).drop_columns(['step_time_median_ms', 'step_times_ms'])
        pq.write_table(old, part)
    proc = cli_run('campaign', path, '--out', out, '--workers', 1, '--json')
    assert proc.returncode == 0 and 'damaged' not in proc.stderr, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary['chunks_resumed'] == summary['chunks']
    assert read_episodes(out).equals(reference)
    steps = read_timings(out)['step_time_median_ms'].to_pylist()
    assert None in steps and any(v is not None for v in steps)


def test_a_folder_flown_before_the_model_check_resumes_and_says_so(finished, tmp_path):
    """Issue 27 added the model check's columns to the episode table: older parts are kept."""
    from ccoc_ros.campaign.chunks import EPISODE_COLUMNS_ADDED
    path, done, reference = finished
    out = tmp_path / 'out'
    shutil.copytree(done, out)
    (out / 'summary.json').unlink()
    parts = sorted((out / 'episodes.parquet').iterdir())
    for part in parts[:2]:                      # the first part (the schema's) is an old one
        pq.write_table(pq.read_table(part).drop_columns(list(EPISODE_COLUMNS_ADDED)), part)
    proc = cli_run('campaign', path, '--out', out, '--workers', 1, '--json')
    assert proc.returncode == 0 and 'damaged' not in proc.stderr, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary['chunks_resumed'] == summary['chunks']
    episodes = read_episodes(out)
    assert episodes.drop_columns(list(EPISODE_COLUMNS_ADDED)).equals(
        reference.drop_columns(list(EPISODE_COLUMNS_ADDED)))
    verdicts = episodes['model_check'].to_pylist()
    assert None in verdicts and 'ok' in verdicts
    assert 0 < summary['episodes_model_checked'] < summary['episodes']
    assert summary['episodes_model_rejected'] == 0


def test_a_foreign_file_in_a_dataset_is_named_and_kept(finished, tmp_path):
    path, done, _ = finished
    out = tmp_path / 'out'
    shutil.copytree(done, out)
    (out / 'episodes.parquet' / 'notes.txt').write_text('mine')
    before = tree(out)
    proc = cli_run('campaign', path, '--out', out, '--workers', 1)
    assert proc.returncode == 2, proc.stderr
    err = one_line(proc)
    assert 'episodes.parquet/notes.txt' in err and 'move them out' in err
    assert tree(out) == before


def _listening(pid):
    """Return the TCP addresses a process and its children listen on."""
    found = set()
    try:
        procs = [psutil.Process(pid), *psutil.Process(pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return found
    for proc in procs:
        try:
            found |= {c.laddr for c in proc.net_connections(kind='tcp')
                      if c.status == psutil.CONN_LISTEN}
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            pass
    return found


def test_a_local_cluster_serves_no_dashboard_and_leaves_nothing_behind(finished, tmp_path):
    blocker = socket.socket()
    try:
        blocker.bind(('127.0.0.1', 8787))       # taken: dask would warn and move elsewhere
        blocker.listen(1)
    except OSError:
        pass            # someone else has it: the same for the campaign
    scratch = tmp_path / 'tmp'
    scratch.mkdir()
    env = dict(os.environ, TMPDIR=str(scratch))
    proc = subprocess.Popen([sys.executable, '-m', 'ccoc_ros.tools.cli', 'campaign',
                             str(finished[0]), '--out', str(tmp_path / 'o'), '--workers', '1'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    seen = set()
    try:
        while proc.poll() is None:
            seen |= _listening(proc.pid)
            time.sleep(0.1)
        _, err = proc.communicate(timeout=300)
    finally:
        blocker.close()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert 'Warning' not in err and '8787' not in err, err
    assert seen, 'the scheduler listens on some port'
    assert {addr.ip for addr in seen} == {'127.0.0.1'}, seen
    assert list(scratch.iterdir()) == []        # no dask-scratch-space, no ccoc-dask-*
