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
The ``ccoc`` command: JSON output, one-line errors, paper report files.

The console script runs in a fresh interpreter for its JSON and one of its refusals; the other
commands run its ``main`` in this process (``support.command``): the same status and output,
without ~2.5 s of imports each.
"""

import json
import os
from pathlib import Path
import subprocess
import sys

import pytest
from support.command import cli_run

ROOT = Path(__file__).resolve().parents[1]


def ccoc_process(*args, timeout=300):
    """Run the console script in a fresh interpreter."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, '-m', 'ccoc_ros.tools.cli', *args], capture_output=True,
                          text=True, timeout=timeout, env=env, cwd=ROOT)


def ccoc(*args):
    """Run the command in this process."""
    return cli_run(*args)


def test_solve_json_has_every_field():
    run = ccoc_process('solve', 'paper_gamma', '--json', '--mc', '20000', '--seed', '3')
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    for key in ('status', 'certified', 'cost', 'inputs', 'lambdas', 'risk_bound', 'iterations',
                'solve_time_s', 'mc'):
        assert key in out
    assert out['status'] == 'solved' and out['certified'] is True
    assert len(out['inputs']) == 5 and len(out['inputs'][0]) == 3 and len(out['lambdas']) == 32
    assert set(out['mc']) == {'samples', 'satisfaction', 'ci_low', 'ci_high'}
    assert out['mc']['samples'] == 20000 and out['mc']['satisfaction'] >= 0.85
    # the default lower bound, time-boxed at 2 s: its figures, and whether the box ended it
    assert 0.0 <= out['gap'] < 0.1 and isinstance(out['lower_bound_stopped'], bool)


def test_solve_says_when_the_time_box_stopped_the_bound():
    # the default bound takes ~35 ms (3 programs of ~10 ms): a 2 ms box stops its first
    run = ccoc('solve', 'paper_gamma', '--lower-bound-time', '0.002')
    assert run.returncode == 0, run.stderr
    line = next(x for x in run.stdout.splitlines() if x.startswith('lower bound'))
    assert 'stopped by the --lower-bound-time box' in line


@pytest.mark.parametrize('method,allocation', [('cantelli', 'paper'), ('scenario', 'improved'),
                                               ('uniform', 'improved')])
def test_solve_other_methods(method, allocation):
    name = 'paper_beta' if method == 'scenario' else 'paper_gamma'
    run = ccoc('solve', name, '--method', method, '--allocation', allocation, '--json')
    out = json.loads(run.stdout)
    if method == 'uniform':   # spreading 0.15 evenly over 32 half-spaces is infeasible here
        assert run.returncode == 1 and out['status'] == 'no_certified_plan'
        assert out['inputs'] is None
        assert 'not a proof' in out['reason'] and out['least_risk'] > 0.15
    else:
        assert run.returncode == 0 and out['certified']


@pytest.mark.parametrize('args,match', [
    (['solve', 'paper_gamma', '--alpha', '1.2'], '--alpha: expected a number in (0, 1), got 1.2'),
    (['solve', 'no_such_file.yaml'], "no scenario file 'no_such_file.yaml'"),
    (['solve', 'paper_gamma', '--method', 'magic'], 'invalid choice'),
    (['solve', 'paper_gamma', '--mc', '0'], 'expected a positive integer'),
    (['solve', 'paper_gamma', '--alpha', 'nan'], 'expected a number in (0, 1)'),
    (['bench', '--repeats', 'x'], 'expected a positive integer'),
    (['closed-loop', 'paper_gamma', '--dispersion', 'uniform'], '--spread: --dispersion uniform '
     'needs --spread with 6 values'),
    (['closed-loop', 'paper_gamma', '--spread', '1'], '--spread: needs --dispersion'),
    (['closed-loop', 'paper_gamma', '--dispersion', 'normal', '--spread', '1', '2'],
     'dispersion.width: expected 6 values'),
    (['closed-loop', 'paper_gamma', '--dispersion', 'normal', '--spread', '1', '2', '3', '4',
      '5', '-6'], 'dispersion.width[5]: expected a number >= 0'),
    (['closed-loop', 'paper_gamma', '--solve-deadline', '-1'],
     'argument --solve-deadline: expected a number in (0, 3600], got -1'),
    (['closed-loop', 'paper_gamma', '--solve-deadline', 'soon'],
     "argument --solve-deadline: expected a number in (0, 3600], got 'soon'"),
    (['solve', 'paper_gamma', '--lower-bound-time', '0'], 'expected a positive number of sec'),
    ([], 'required'),
])
def test_bad_input_is_one_line_without_traceback(args, match):
    run = (ccoc_process if args[-1:] == ['1.2'] else ccoc)(*args)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0] and 'Traceback' not in run.stderr


def test_bad_scenario_file(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('horizon: [1, 2\n')
    run = ccoc('solve', str(bad))
    assert run.returncode == 2 and 'not valid YAML' in run.stderr and 'Traceback' not in run.stderr


def test_paper_writes_table_and_figures(tmp_path):
    run = ccoc('paper', '--out', str(tmp_path), '--mc', '2000', '--repeats', '2', '--draws', '2')
    assert run.returncode == 0, run.stderr
    table = (tmp_path / 'paper_results.md').read_text()
    assert '1.030e-03' in table and '0.969e-03' not in table and '9.690e-04' in table
    rows = json.loads((tmp_path / 'paper_results.json').read_text())
    assert {r['method'] for r in rows} == {'vp', 'cantelli', 'scenario'}
    for name in ('gamma_trajectories.png', 'beta_trajectories.png'):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 20_000


def test_closed_loop_command():
    run = ccoc('closed-loop', 'paper_gamma', '--episodes', '5', '--json', '--solve-deadline',
               '1e-6')
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out['episodes'] == 5 and out['certified_steps'] + out['fallback_steps'] == 25
    assert out['satisfaction'] >= 0.8 and out['mean_cost'] > 0
    # a microsecond deadline: every re-plan misses it (and flies its plan all the same)
    assert out['replans'] == out['deadline_misses'] == 25 and out['worst_overrun_s'] > 0
    run = ccoc('closed-loop', 'paper_beta', '--episodes', '5', '--dispersion', 'uniform',
               '--spread', '0.5', '0.5', '0.5', '0.001', '0.001', '0.001')
    assert run.returncode == 0, run.stderr
    assert '+ uniform [0.5, 0.5, 0.5, 0.001, 0.001, 0.001]' in run.stdout
    assert '25 certified, 0 fallbacks' in run.stdout
    assert 'deadline' not in run.stdout         # none set, none reported


def test_solve_sampled_from_recorded_draws_and_too_few(tmp_path):
    from ccoc_ros import load_scenario
    import numpy as np
    sc = load_scenario('paper_beta')
    np.save(tmp_path / 'draws.npy', sc.model.sample(np.random.default_rng(8), 40_000))
    run = ccoc('solve', 'paper_beta', '--method', 'sampled', '--samples-from',
               str(tmp_path / 'draws.npy'), '--json')
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out['certificate'] == 'sampled' and out['draws_from'] == 'data'
    assert out['samples'] == 30_000 and out['risk_bound'] <= 0.15
    np.save(tmp_path / 'few.npy', sc.model.sample(np.random.default_rng(8), 60))
    run = ccoc('solve', 'paper_beta', '--method', 'sampled', '--samples-from',
               str(tmp_path / 'few.npy'))
    assert run.returncode == 2 and 'needs at least' in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1, run.stderr
    run = ccoc('solve', 'paper_beta', '--method', 'sampled', '--samples-from',
               str(tmp_path / 'missing.npy'))
    assert run.returncode == 2 and 'no such file' in run.stderr


def test_every_command_prints_its_help(capsys):
    """Every help string is %-formatted by argparse: a bare percent sign crashed --help."""
    import argparse
    from ccoc_ros.tools.cli import build_parser
    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert len(commands.choices) > 5
    for name in [None, *commands.choices]:
        with pytest.raises(SystemExit) as exc:
            parser.parse_args(['--help'] if name is None else [name, '--help'])
        assert exc.value.code == 0, name
        assert capsys.readouterr().out.startswith('usage:'), name
