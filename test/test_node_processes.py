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

"""The nodes as separate processes over DDS: demo, restart, signals, colcon and ros2 run."""

import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import pytest
from support.kernel_cache import seed
from support.processes import ROOT, start, stop, wait_for_line

pytest.importorskip('rclpy')


def test_demo_two_processes(demo_run):
    out, summary, _ = demo_run              # the suite's one demo run (conftest)
    assert summary['success'] and summary['all_certified'] and summary['steps'] == 5
    assert summary['exit_codes'] == {'sim': 0, 'planner': 0}
    for key in ('cost', 'constraints_held', 'solve_time_ms', 'latency_ms'):
        assert key in summary
    assert summary['latency_ms']['max'] < 5000 and summary['timed_out_steps'] == 0
    saved = json.loads((out / 'summary.json').read_text())
    assert saved['success'] is True


@pytest.mark.parametrize('module,ready', [('planner_node', 'planner ready'),
                                          ('sim_node', 'sim ready')])
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signals_exit_cleanly(module, ready, sig):
    proc = start(module, *(['startup_timeout:=600.0', 'log_file:=none'] if module == 'sim_node'
                           else ['alpha:=0.0']))
    wait_for_line(proc, ready)
    assert stop(proc, sig) == 0


@pytest.mark.parametrize('signals', [[signal.SIGINT], [signal.SIGTERM],
                                     [signal.SIGINT, signal.SIGTERM]],
                         ids=['SIGINT', 'SIGTERM', 'SIGINT-then-SIGTERM'])
def test_a_signal_mid_episode_keeps_the_episode_under_unfinished(tmp_path, signals):
    from ccoc_ros.logs.reader import read_messages
    from mcap.reader import make_reader
    log, result = tmp_path / 'log.mcap', tmp_path / 'result.json'
    # No planner: every step coasts after command_timeout, so an episode of 5 steps takes 5 s.
    proc = start('sim_node', 'startup_timeout:=0.0', 'command_timeout:=1.0',
                 f'log_file:={log}', f'result_file:={result}')
    try:
        wait_for_line(proc, 'step 0: no command after')          # step 0 flown
        for i, sig in enumerate(signals):
            if i:
                time.sleep(0.05)        # the second one while the first is being handled
            proc.send_signal(sig)
        assert proc.wait(20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    out = proc.stdout.read()
    assert 'Traceback' not in out, out
    record = json.loads(result.read_text())
    unfinished = record['unfinished']
    assert record['episodes'] == [] and 1 <= unfinished['steps'] < 5, record
    assert [s['step'] for s in unfinished['per_step']] == list(range(unfinished['steps']))
    assert all(s['timed_out'] for s in unfinished['per_step'])
    assert record['log'] == {'file': str(log), 'error': None, 'steps': unfinished['steps']}
    with open(log, 'rb') as f:                       # finalised: summary and statistics
        assert make_reader(f).get_summary() is not None
    applied = [m for m in read_messages(log) if m.topic == '/sim/cmd_applied']
    assert len(applied) == unfinished['steps']


EARLY_SIGNAL = """
import os, signal, sys, time
import rclpy
from ccoc_ros.ros.common import run
from std_msgs.msg import String


def make():
    node = rclpy.create_node('early')
    os.kill(os.getpid(), signal.{sig})        # as if it came just after 'ready'
    time.sleep(0.2)
    if {fail}:
        node.create_publisher(String, 'late', 10)    # fails: the context is shut down
    return node


sys.exit(run(make, []))
"""


@pytest.mark.parametrize('fail', [False, True])
@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
def test_a_signal_while_the_node_is_set_up_exits_cleanly(sig, fail):
    proc = subprocess.run([sys.executable, '-c', EARLY_SIGNAL.format(sig=sig, fail=fail)],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'Traceback' not in proc.stderr and 'Exception' not in proc.stderr


def test_bad_parameter_exits_with_a_one_line_error():
    proc = start('planner_node', 'scenario:=nowhere.yaml')
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert 'no scenario file' in out and 'Traceback' not in out


@pytest.mark.parametrize('value', ['-1.0', 'soon'])
def test_a_bad_solve_deadline_exits_with_a_one_line_error(value):
    proc = start('planner_node', f'solve_deadline:={value}', 'autostart:=false')
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2 and 'Traceback' not in out
    lines = [line for line in out.splitlines() if 'solve_deadline' in line]
    assert len(lines) == 1 and not lines[0].startswith('['), out   # not a log line


def test_planner_restarted_mid_episode_picks_up(tmp_path):
    result = tmp_path / 'episode.json'
    # 6 s a step: the second planner (a new interpreter, a compile, DDS discovery) has the
    # three steps left to come up even on a loaded machine (at 2 s a step it once missed them).
    sim = start('sim_node', 'mode:=realtime', 'real_time_factor:=10.0',
                f'result_file:={result}', f'log_file:={tmp_path / "log.mcap"}')
    first = start('planner_node', 'use_sim_time:=true', f'report_file:={tmp_path / "a.jsonl"}')
    second = None
    try:
        wait_for_line(first, 'planner ready')
        report = tmp_path / 'a.jsonl'
        end = time.monotonic() + 60

        def planned():
            return report.exists() and len(report.read_text().splitlines()) >= 2

        while time.monotonic() < end and not planned():
            time.sleep(0.05)
        assert len(report.read_text().splitlines()) == 2          # steps 0 and 1 planned
        first.send_signal(signal.SIGTERM)
        assert first.wait(20) == 0
        second = start('planner_node', 'use_sim_time:=true',
                       f'report_file:={tmp_path / "b.jsonl"}')
        assert sim.wait(120) == 0
    finally:
        for p in (sim, first, second):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
                p.wait(20)
    # what the second planner said, should an assertion below fail
    said = '' if second is None else second.stdout.read()[-3000:]
    episode = json.loads(result.read_text())['episodes'][0]
    assert episode['steps'] == 5
    later = [json.loads(line) for line in (tmp_path / 'b.jsonl').read_text().splitlines()]
    assert later and later[0]['step'] >= 2 and all(d['certified'] for d in later), (later, said)
    assert later[-1]['step'] == 4, (later, said)


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory):
    colcon = shutil.which('colcon') or str(Path(sys.executable).parent / 'colcon')
    if not Path(colcon).exists():
        pytest.skip('colcon is not installed')
    ws = tmp_path_factory.mktemp('ws')
    src = ws / 'src' / 'ccoc_ros'
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        '.venv', '.git', 'runs', 'build', 'install', 'log', '__pycache__', '*.egg-info'))
    env = dict(os.environ, PATH=f'{Path(sys.executable).parent}:{os.environ["PATH"]}')
    run = subprocess.run([colcon, 'build', '--packages-select', 'ccoc_ros'], cwd=ws, env=env,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    prefix = ws / 'install' / 'ccoc_ros'
    # numba's cache is per source file: the installed copy warms its kernels once, as README
    # says to do after an install (else its first start spends that time configuring); seeded
    # with the checkout's entries (same source, same content hash) it loads them
    site = next((prefix / 'lib').glob('python3*/site-packages'))
    seed(site)
    warm = subprocess.run([sys.executable, '-m', 'ccoc_ros.solvers.joint.kernels'],
                          env=dict(env, PYTHONPATH=f'{site}:{os.environ.get("PYTHONPATH", "")}'),
                          cwd=ws, capture_output=True, text=True, timeout=600)
    assert warm.returncode == 0 and 'kernels ready' in warm.stdout, warm.stdout + warm.stderr
    assert str(site) in subprocess.run(
        [sys.executable, '-c', 'import ccoc_ros.solvers.joint.kernels as k; print(k.__file__)'],
        env=dict(env, PYTHONPATH=f'{site}:{os.environ.get("PYTHONPATH", "")}'), cwd=ws,
        capture_output=True, text=True).stdout
    return prefix


def test_colcon_build_gives_what_ros2_run_needs(colcon_install):
    prefix = colcon_install
    assert (prefix / 'share/ament_index/resource_index/packages/ccoc_ros').is_file()
    assert (prefix / 'share/ccoc_ros/package.xml').is_file()
    assert (prefix / 'share/ccoc_ros/config/planner.yaml').is_file()
    assert (prefix / 'share/ccoc_ros/config/scenarios/paper_gamma.yaml').is_file()
    # What `ros2 run ccoc_ros planner_node` does: find the prefix through the ament index,
    # then exactly one executable file of that name under <prefix>/lib/ccoc_ros.
    env = dict(os.environ, AMENT_PREFIX_PATH=f'{prefix}:{sys.prefix}')
    found = subprocess.run(
        [sys.executable, '-c', 'from ament_index_python.packages import get_package_prefix;'
         'print(get_package_prefix("ccoc_ros"))'], env=env, capture_output=True, text=True)
    assert Path(found.stdout.strip()) == prefix
    for exe in ('planner_node', 'sim_node'):
        matches = [p for p in (prefix / 'lib' / 'ccoc_ros').iterdir()
                   if p.name == exe and os.access(p, os.X_OK) and p.is_file()]
        assert len(matches) == 1, exe


def test_installed_planner_node_starts(colcon_install, tmp_path):
    prefix = colcon_install
    site = next((prefix / 'lib').glob('python3*/site-packages'))
    env = dict(os.environ, AMENT_PREFIX_PATH=f'{prefix}:{sys.prefix}',
               PYTHONPATH=f'{site}:{os.environ.get("PYTHONPATH", "")}')
    proc = subprocess.Popen([str(prefix / 'lib/ccoc_ros/planner_node'), '--ros-args',
                             '--params-file', str(prefix / 'share/ccoc_ros/config/planner.yaml')],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env, cwd=tmp_path)
    wait_for_line(proc, 'planner ready')
    assert stop(proc) == 0


def test_parameter_of_the_wrong_type_is_a_one_line_error():
    proc = start('sim_node', 'seed:=lots')
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2 and 'seed' in out and 'Traceback' not in out


@pytest.mark.parametrize('params,words', [
    (['plant:=mujoco'], 'plant: unknown plant'),
    (['plant:=basilisk', 'scenario:=paper_gamma'], 'random_model: a physical plant'),
    (['fault_efficiency:=3.0', 'scenario:=paper_beta'], 'fault.efficiency: expected'),
    (['fault_stuck_axis:=1'], 'fault: paper_gamma: a fault scales')])
def test_a_plant_the_scenario_cannot_have_exits_with_a_one_line_error(params, words):
    proc = start('sim_node', *params, 'log_file:=none')
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2 and 'Traceback' not in out
    assert len([line for line in out.splitlines() if words in line]) == 1, out
