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
A full disk under the simulator's log: a tiny tmpfs at every fill level, in a mount namespace.

Needs root (``unshare -m`` and ``mount -t tmpfs``); skipped with the reason otherwise. The
simulators fly without a planner (real-time mode, zero input), all at once, each a process with
its log on a tmpfs of its own with from 0 pages free to room enough (forked from one that
imported the node once: :mod:`support.forked`). One more simulator, on a disk that
fills mid-flight, has discovery on: this test process listens to its ``/diagnostics`` over DDS.
"""

import json
import os
from pathlib import Path
import subprocess
import sys

from ccoc_ros.logs.reader import decode, read_messages
from ccoc_ros.tools.cli import main
from mcap.reader import make_reader
import pytest
from support.disk import tmpfs_or_skip

pytest.importorskip('rclpy')
ROOT = Path(__file__).resolve().parents[1]
PAGE = 4096
ROOMS = list(range(13)) + [64]          # free pages on the log's filesystem
HEARD_ROOM = 5                          # the simulator heard over DDS: its disk fills mid-flight

# Run inside the namespace: mount the disks, fill them, fly, copy the logs out.
HELPER = r"""
import json, os, shutil, subprocess, sys
from pathlib import Path
sys.path.insert(0, str(Path.cwd() / 'test'))
from support.forked import spawn, wait
from ccoc_ros.ros.sim_node import main        # imported once: every simulator is a fork
cases, base = json.loads(sys.argv[1]), Path(sys.argv[2])
procs = {}
for name, case in cases.items():
    disk = base / name / 'disk'
    disk.mkdir(parents=True)
    subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={(case["room"] + 1) * 4096}',
                    'tmpfs', str(disk)], check=True)
    (disk / 'fill').write_bytes(b'\0' * 4096)          # the one page more: the disk is full
    result = (disk if case['result_on_disk'] else base / name) / 'result.json'
    params = {'mode': 'realtime', 'real_time_factor': '3000.0', 'startup_timeout': '0.0',
              'drain_time': '0.0', 'log_file': disk / 'log.mcap', 'result_file': result,
              **case.get('params', {})}
    procs[name] = spawn(main, ['sim_node', '--ros-args',
                               *(a for k, v in params.items() for a in ('-p', f'{k}:={v}'))],
                        base / name / 'out.txt', case.get('env'))
for name, pid in procs.items():
    rc = wait(pid, 180)
    disk = base / name / 'disk'
    for f in ('log.mcap', 'result.json'):
        if (disk / f).exists():
            shutil.copy(disk / f, base / name / f)
    (base / name / 'rc').write_text(str(rc))
    subprocess.run(['umount', str(disk)], check=True)
"""


class Listener:
    """A node of this process that hears the simulator's log status on /diagnostics."""

    def __init__(self):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from ccoc_ros.ros.common import RELIABLE
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Vector3Stamped
        from nav_msgs.msg import Odometry
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node('listener', context=self.ctx)
        self.statuses = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics,
                                      RELIABLE)
        # What the simulator waits for before its first state: a state reader, a command writer.
        self.node.create_subscription(Odometry, '/deputy/odom', lambda msg: None, RELIABLE)
        self.node.create_publisher(Vector3Stamped, '/deputy/cmd_dv', RELIABLE)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def on_diagnostics(self, msg):
        self.statuses += [{'level': int.from_bytes(st.level, 'little'), 'message': st.message,
                           **{kv.key: kv.value for kv in st.values}}
                          for st in msg.status if st.name == 'sim_node: log']

    def spin_while(self, proc):
        while proc.poll() is None:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()


@pytest.fixture(scope='module')
def flown(tmp_path_factory):
    """Fly one simulator per fill level (and one with its result file on the full disk)."""
    base = tmp_path_factory.mktemp('full')
    tmpfs_or_skip(base)
    cases = {f'room{r}': {'room': r, 'result_on_disk': False} for r in ROOMS}
    cases['result_on_disk'] = {'room': 0, 'result_on_disk': True}
    # Discovery on loopback for this one: it waits for the listener, then flies 5 steps in ~1 s.
    cases['heard'] = {'room': HEARD_ROOM, 'result_on_disk': False,
                      'env': {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'},
                      'params': {'real_time_factor': '300.0', 'startup_timeout': '120.0',
                                 'drain_time': '0.5'}}
    # No discovery: the other simulators fly alone, without a planner, and cannot hear each
    # other.
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='OFF')
    listener = Listener()
    try:
        proc = subprocess.Popen(['unshare', '-m', '--', sys.executable, '-c', HELPER,
                                 json.dumps(cases), str(base)], cwd=ROOT, env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            listener.spin_while(proc)
            out, _ = proc.communicate(timeout=600)
        finally:
            if proc.poll() is None:
                proc.kill()
    finally:
        listener.close()
    assert proc.returncode == 0, out
    (base / 'heard' / 'statuses.json').write_text(json.dumps(listener.statuses))
    return base


def _case(base, name):
    d = base / name
    out = (d / 'out.txt').read_text()
    result = json.loads((d / 'result.json').read_text()) if (d / 'result.json').exists() \
        else None
    return d, (d / 'rc').read_text(), out, result


@pytest.mark.parametrize('room', ROOMS)
def test_every_fill_level_flies_every_step_and_keeps_the_complete_ones(flown, room, capsys):
    d, rc, out, result = _case(flown, f'room{room}')
    assert rc == '0' and 'Traceback' not in out, out
    episode = result['episodes'][0]
    assert episode['steps'] == 5 and len(episode['per_step']) == 5
    errors = [line for line in out.splitlines() if '[ERROR]' in line]
    kept = result['log']['steps']
    log = d / 'log.mcap'
    if result['log']['error'] is None:         # room enough: a finalised log
        assert errors == [] and kept == 5 and 'log closed' in out
        with open(log, 'rb') as f:
            assert make_reader(f).get_summary().statistics.message_count > 0
    else:
        assert room != ROOMS[-1]
        assert len(errors) == 1 and 'No space left on device' in errors[0], out
        assert result['log']['error'] in errors[0]
    # The file keeps exactly the steps flushed before the failure, as they were flown.
    messages = list(read_messages(log))
    applied = [decode(m) for m in messages if m.topic == '/sim/cmd_applied']
    states = [decode(m) for m in messages if m.topic == '/deputy/odom']
    assert len(applied) == kept and len(states) >= kept
    for state, step in zip(states, episode['per_step']):
        assert state.pose.pose.position.x == step['state'][0]
    # ccoc report reads it (a log without a complete step: one line, exit 2).
    status = main(['report', str(log), '--out', str(d / 'report')])
    said = capsys.readouterr()
    assert 'Traceback' not in said.err
    if kept:
        assert status == 0 and f'{kept} steps' in said.out
    else:
        assert status == 2 and said.err.startswith('ccoc: error: ') and said.err.count('\n') == 1
    # ... and so does everything else, after `ccoc log recover` onto another filesystem.
    recovered = d / 'recovered.mcap'
    assert main(['log', 'recover', str(log), str(recovered)]) == 0
    assert f'{kept} complete steps' in capsys.readouterr().out or not log.stat().st_size
    assert len(list(read_messages(recovered))) == len(messages)


def test_the_levels_cover_every_way_a_disk_fills(flown):
    outcomes = set()
    for room in ROOMS:
        _, _, out, result = _case(flown, f'room{room}')
        kept, error = result['log']['steps'], result['log']['error'] or ''
        outcomes.add('no header' if 'writing the header' in error else
                     'no step' if kept == 0 else
                     'some steps' if kept < 5 else
                     'no summary' if 'finalising' in error else 'complete')
    assert outcomes == {'no header', 'no step', 'some steps', 'no summary', 'complete'}


def test_a_result_file_on_the_full_disk_is_one_error_and_a_clean_exit(flown):
    d, rc, out, result = _case(flown, 'result_on_disk')
    assert rc == '1' and result is None and 'Traceback' not in out, out
    errors = [line for line in out.splitlines() if '[ERROR]' in line]
    assert len(errors) == 2, out              # the log, then the result file: once each
    assert 'writing the header failed: No space left on device' in errors[0]
    assert 'cannot write the result file' in errors[1] and 'No space left' in errors[1]
    assert 'episode 0: success=' in out        # the episode was flown to its end


def test_the_failure_is_heard_on_diagnostics(flown):
    d, rc, out, result = _case(flown, 'heard')
    assert rc == '0' and 'Traceback' not in out, out
    statuses = json.loads((d / 'statuses.json').read_text())
    kept, error = result['log']['steps'], result['log']['error']
    assert error and 'No space left on device' in error and kept < 5    # failed mid-flight
    # Heard after every step (at least), ERROR from the failure on, with the steps kept.
    assert len(statuses) >= 5, statuses
    last = statuses[-1]
    assert last['level'] == 2 and last['error'] == error and last['steps_kept'] == str(kept)
    assert last['message'].startswith(f'logging failed: {error}; {kept} step')
    assert last['file'].endswith('log.mcap') and last['step'] == '5'
    levels = [s['level'] for s in statuses]
    assert levels == sorted(levels) and set(levels) <= {0, 2}      # OK until it fails
