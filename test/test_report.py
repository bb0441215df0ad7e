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

"""ccoc report and ccoc replan on a recorded demo: numbers match the simulator's own result."""

import json
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from support.command import cli_run

ROOT = Path(__file__).resolve().parents[1]


def ccoc_process(*args):
    """Run the console script in a fresh interpreter."""
    return subprocess.run([sys.executable, '-m', 'ccoc_ros.tools.cli', *args], capture_output=True,
                          text=True, timeout=300, cwd=ROOT)


def ccoc(*args):
    """Run the command in this process (``support.command``)."""
    return cli_run(*args)


def test_report_matches_the_episode(demo_run, tmp_path):
    out, summary, episode = demo_run
    run = ccoc_process('report', str(out / 'log.mcap'), '--out', str(tmp_path))
    assert run.returncode == 0, run.stderr
    data = json.loads((tmp_path / 'report.json').read_text())
    assert data['steps'] == episode['steps'] == 5
    assert data['success'] == episode['success'] and data['docked'] == episode['docked']
    assert data['constraints_held'] == episode['constraints_held']
    assert data['cost'] == pytest.approx(episode['cost'], rel=1e-12)
    np.testing.assert_allclose(data['final_state'], episode['per_step'][-1]['next_state'],
                               atol=1e-12)
    assert data['audit_error'] < 1e-9
    assert data['certified_steps'] == 5
    assert data['model_check'] == 'ok' and data['model_steps'] == 5   # the logged world
    applied = np.array([s['applied'] for s in episode['per_step']])
    np.testing.assert_allclose(data['delta_v_per_axis'], np.abs(applied).sum(axis=0))
    for name in ('trajectory.png', 'steps.png'):
        png = (tmp_path / name).read_bytes()
        assert png[:8] == b'\x89PNG\r\n\x1a\n' and len(png) > 20_000
    assert '| 5 | yes |' in (tmp_path / 'report.md').read_text()
    # The demo already wrote the same report next to its log.
    assert json.loads((out / 'report.json').read_text())['cost'] == data['cost']
    assert summary['report']['trajectory_png'].endswith('trajectory.png')


def test_replan_reproduces_the_logged_commands(demo_run):
    out, _, _ = demo_run
    run = ccoc('replan', str(out / 'log.mcap'), '--json')
    assert run.returncode == 0, run.stdout + run.stderr
    rows = json.loads(run.stdout)
    assert len(rows) == 5 and all(r['match'] and r['certified'] for r in rows)
    assert [r['model_steps'] for r in rows] == [0, 1, 2, 3, 4]
    assert all(r['model_check'] == 'ok' for r in rows)
    text = ccoc('replan', str(out / 'log.mcap'))
    assert 'logged world:  model ok (5 steps' in text.stdout


def test_replan_detects_other_settings(demo_run):
    out, _, _ = demo_run
    run = ccoc('replan', str(out / 'log.mcap'), '--allocation', 'paper', '--json')
    assert run.returncode == 1
    assert not all(r['match'] for r in json.loads(run.stdout))


def test_report_of_a_foreign_file_is_a_clear_error(tmp_path):
    from support.ros import shared_fixture
    fixture = shared_fixture('fixtures', 'rosbag2', 'talker', 'talker.mcap')
    run = ccoc('report', str(fixture), '--out', str(tmp_path))
    assert run.returncode == 2 and 'not a sim_node log' in run.stderr


def test_report_of_a_run_cut_by_sigterm_counts_applied_steps_only(tmp_path):
    # Real time: the planner's decision for a step is logged at once, its command is applied one
    # period later. A SIGTERM in between leaves a decision that was never flown (finding 5).
    from ccoc_ros.tools.report import load_run, summary, write_report
    from support.processes import start, stop
    log, decisions = tmp_path / 'log.mcap', tmp_path / 'planner.jsonl'
    planner = start('planner_node', 'use_sim_time:=true', f'report_file:={decisions}')
    sim = start('sim_node', 'mode:=realtime', 'real_time_factor:=30.0', f'log_file:={log}')
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end and not (
                decisions.exists() and len(decisions.read_text().splitlines()) >= 3):
            time.sleep(0.02)
        time.sleep(0.3)                  # step 2 decided and logged, not applied (2 s period)
        assert stop(sim, signal.SIGTERM) == 0
    finally:
        for proc in (sim, planner):
            if proc is not None and proc.poll() is None:
                stop(proc)
    run = load_run(log)
    assert run.steps == 2 and max(run.diagnostics) == 2    # a decision of a step not flown
    data = summary(run)
    assert data['certified_steps'] == 2 and data['steps'] == 2
    write_report(run, tmp_path / 'report')
    assert '- certified steps: 2 of 2' in (tmp_path / 'report' / 'report.md').read_text()
