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
Input files: the safe YAML reader, YAML's own types, ranges and budgets (issue 10, items 3, 7).

Every malformed class goes through ``ccoc solve`` and must exit 2 with one line on stderr, no
traceback, in under 2 s of CPU: in this process (what the command's ``main`` returns and prints),
and for one class as a subprocess, the console script itself; both nodes get the same through
their ``scenario`` parameter.
"""

import os
from pathlib import Path
import resource
import subprocess
import sys
import time

from ccoc_ros import load_scenario
from ccoc_ros.analysis.montecarlo import check_samples, monte_carlo
from ccoc_ros.errors import ConfigError
from ccoc_ros.model.moments import estimated_bytes, Moments
from ccoc_ros.model.random_model import Distribution
from ccoc_ros.tools.paper import paper_config
from ccoc_ros.validation import finite_number, Limits
from ccoc_ros.yaml_reader import load_yaml_file, parse_yaml
import numpy as np
import pytest
from support.command import cli_here
import yaml

ROOT = Path(__file__).resolve().parents[1]
GAMMA = (ROOT / 'config' / 'scenarios' / 'paper_gamma.yaml').read_text()
X0 = '[11.0, -4.0, 6.0, 0.0, 0.0, 0.0]'


def _bomb(width=9, levels=9):
    s = '&a0 [' + ', '.join(['1.0'] * width) + ']'
    for i in range(1, levels):
        s = f'&a{i} [' + s + ', ' + ', '.join([f'*a{i - 1}'] * (width - 1)) + ']'
    return GAMMA.replace(X0, s)


def _nested_lines(depth=1500):
    return GAMMA + 'extra:\n' + ' [\n' * depth + ' ]\n' * depth


# Malformed class -> (file content, extra arguments, text the one line must contain).
CASES = {
    'binary file': (bytes(range(256)) * 64, (), 'not UTF-8 text: byte 0x80'),
    'UTF-16 text': (GAMMA.encode('utf-16'), (), '1:1: UTF-16 text'),
    'invalid UTF-8': (GAMMA.replace('# Priore', '# Pri\udcffore', 1).encode(
        'utf-8', 'surrogateescape'), (), ':1:6: not UTF-8 text: byte 0xff'),
    'NUL byte': (GAMMA.replace('horizon: 5', 'horizon: 5\x00'), (), 'U+0000 is not allowed'),
    'nesting 3,000 deep': (GAMMA + 'extra: ' + '[' * 3000 + ']' * 3000 + '\n', (),
                           'nested deeper than 24 levels'),
    'nesting over 3,000 lines': (_nested_lines(), (), 'nested deeper than 24 levels'),
    'YAML syntax error': (GAMMA.replace('horizon: 5', 'horizon: [5'), (),
                          ":13:14: not valid YAML: did not find expected ',' or ']'"),
    'tab indentation': (GAMMA.replace('  model: cwh', '\tmodel: cwh'), (), ':6:1: not valid YAML'),
    'duplicate key': (GAMMA.replace('horizon: 5', 'horizon: 5\nhorizon: 6'), (),
                      ":13:1: duplicate key 'horizon'"),
    'python tag': (GAMMA.replace('horizon: 5', 'horizon: !!python/name:os.system'), (),
                   'tag !!python/name:os.system is not accepted'),
    'alias bomb': (_bomb(), (), 'more than 1000000 nodes once aliases are expanded'),
    'recursive alias': (GAMMA.replace(X0, '&r [*r]'), (), 'alias *r is inside its own anchor'),
    '50 MB file': (GAMMA + ('#' * 79 + '\n') * ((50 << 20) // 80), (),
                   'over the limit of 1048576'),
    'not a mapping': ('- 1\n- 2\n', (), 'expected a mapping at the top level, got a list'),
    'empty file': ('', (), 'expected a mapping at the top level, got nothing'),
    'radius 1e-300': (GAMMA.replace('radius: 42164000.0', 'radius: 1.0e-300'), (),
                      'dynamics.radius: mu = 3.96857e+14 and R0 = 1e-300'),
    'period 1e300': (GAMMA.replace('period: 60.0', 'period: 1.0e+300'), (),
                     'dynamics: the state-transition products'),
    'horizon 10000': (GAMMA.replace('horizon: 5', 'horizon: 10000'), (),
                      'horizon: 10000 steps with n=6 and m=3 need at least 29.1 GiB'),
    'horizon 10**30': (GAMMA.replace('horizon: 5', 'horizon: ' + '1' + '0' * 30), (),
                       'for the moment maps, over the limit of 1 GiB'),
    'studentized_range': (GAMMA.replace('{family: gamma, a: 1000.0, scale: 0.001}',
                                        '{family: studentized_range, k: 3, df: 10}'), (),
                          'family: studentized_range is refused'),
    'numeric strings': (GAMMA.replace(X0, "['11', '-4', '6', '0', '0', '0']"), (),
                        "initial_state[0]: expected a number, got '11' (a string)"),
    '--mc 10**12': (GAMMA, ('--mc', '1000000000000'), '--mc: 1000000000000 trajectories'),
}


def ccoc(*args, timeout=60):
    """
    Run ``ccoc``; return the run and its CPU time (user + system, s).

    CPU time, not wall time: a loaded machine stretches the wall time of a refusal, not the
    work it does (the timeout still bounds the wall time).
    """
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    run = subprocess.run([sys.executable, '-m', 'ccoc_ros.tools.cli', *args],
                         capture_output=True, text=True, timeout=timeout, env=env, cwd=ROOT)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return run, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


@pytest.fixture(scope='module')
def startup():
    """CPU time of a ``ccoc solve`` that fails at once (interpreter and import cost, s)."""
    return min(ccoc('solve', 'no_such_file.yaml')[1] for _ in range(2))


def _bad_file(tmp_path, case):
    content, extra, match = CASES[case]
    path = tmp_path / 'bad.yaml'
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return (path, *extra), match


def _one_line(status, out, err, match):
    lines = err.splitlines()
    assert status == 2, err[-2000:]
    assert len(lines) == 1 and 'Traceback' not in err and out == ''
    assert match in lines[0] and lines[0].startswith('ccoc: error: ')


@pytest.mark.parametrize('case', CASES)
def test_ccoc_solve_refuses_in_one_line_under_two_seconds(tmp_path, case):
    args, match = _bad_file(tmp_path, case)
    status, out, err, cpu = cli_here('solve', *args)
    _one_line(status, out, err, match)
    assert cpu < 2.0, cpu           # the refusal's own work: the package is imported already


@pytest.mark.parametrize('case', ['alias bomb'])
def test_the_console_script_refuses_as_main_does(tmp_path, case, startup):
    args, match = _bad_file(tmp_path, case)
    run, cpu = ccoc('solve', *args)
    _one_line(run.returncode, run.stdout, run.stderr, match)
    # Under 2 s of CPU beyond what starting the interpreter takes.
    assert cpu - startup < 2.0, (cpu, startup)


@pytest.mark.parametrize('node', ['planner_node', 'sim_node'])
def test_a_node_refuses_a_bad_scenario_parameter_in_one_line(tmp_path, node):
    pytest.importorskip('rclpy')
    path = tmp_path / 'bad.yaml'
    path.write_text(GAMMA.replace('horizon: 5', 'horizon: [5'))
    proc = subprocess.run([sys.executable, '-m', f'ccoc_ros.ros.{node}', '--ros-args', '-p',
                           f'scenario:={path}'], capture_output=True, text=True, timeout=60,
                          cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [
        f"{path}:13:14: not valid YAML: did not find expected ',' or ']' (while parsing a flow "
        'sequence started at 12:10)']


# -- the reader ---------------------------------------------------------------------------------

def test_the_shipped_files_read_as_pyyaml_reads_them():
    for path in sorted((ROOT / 'config').rglob('*.yaml')):
        assert load_yaml_file(path) == yaml.safe_load(path.read_text()), path


def test_yaml_1_2_floats_are_floats_and_the_rest_is_pyyaml():
    text = ('a: [1e5, 5.9472e24, 1E-3, -.5, +.5e3, 1., .5, 1.5e+3, 1_0.5, 1:30.0, .inf, .NaN, '
            '5, -0, 017, 0x1F, 0b101, 1:30, 1_000, 0o17, 1e, e5, "1e5", yes, off, ~, 2026-01-01]')
    got = parse_yaml(text)['a']
    expected = [1e5, 5.9472e24, 1e-3, -0.5, 500.0, 1.0, 0.5, 1500.0, 10.5, 90.0, np.inf]
    assert got[:11] == expected and np.isnan(got[11])
    assert got[12:] == [5, 0, 15, 31, 5, 90, 1000, '0o17', '1e', 'e5', '1e5', True, False, None,
                        yaml.safe_load('d: 2026-01-01')['d']]
    assert all(type(v) is float for v in got[:12])


def test_merge_keys_and_anchors_work_as_in_pyyaml():
    text = 'base: &b {family: gamma, a: 2}\nuse:\n  <<: *b\n  a: 3\nboth: [*b, *b]\n'
    assert parse_yaml(text) == yaml.safe_load(text)


@pytest.mark.parametrize('text,match', [
    ('a: 1\n---\nb: 2\n', '2:1: more than one YAML document'),
    ('a: *x\n', '1:4: alias *x has no anchor before it'),
    ('? [1]\n: 2\n', '1:3: a mapping key must be a scalar'),
    ('a: !!binary aGVsbG8=\n', '1:4: tag !!binary is not accepted'),
    ('a: !!set {x}\n', '1:4: tag !!set is not accepted'),
    ('a: !!int x\n', "1:4: 'x' is not an int"),
    ('a: <<\n', 'the merge key) is only a mapping key'),
    ('a: 1' + '0' * 5000 + '\n', '1:4: '),
    ('a: "\x1b"\n', '1:5: character U+001B is not allowed'),
])
def test_the_reader_refuses_in_one_line(text, match):
    with pytest.raises(ConfigError, match=None) as info:
        parse_yaml(text, 'f.yaml')
    message = str(info.value)
    assert message.startswith('f.yaml:') and match in message and '\n' not in message


def test_a_utf8_byte_order_mark_is_accepted():
    assert parse_yaml(b'\xef\xbb\xbfa: 1\n') == {'a': 1}


def test_limits_are_configurable(tmp_path, monkeypatch):
    path = tmp_path / 's.yaml'
    path.write_text(GAMMA)
    monkeypatch.setenv('CCOC_MAX_FILE_BYTES', '1000')
    with pytest.raises(ConfigError, match=r'bytes, over the limit of 1000 bytes'):
        load_yaml_file(path)
    monkeypatch.setenv('CCOC_MAX_FILE_BYTES', '1e6')
    assert load_yaml_file(path)['horizon'] == 5
    monkeypatch.setenv('CCOC_MAX_DEPTH', 'lots')
    with pytest.raises(ConfigError, match="CCOC_MAX_DEPTH: expected a positive integer, got 'lo"):
        load_yaml_file(path)
    monkeypatch.delenv('CCOC_MAX_DEPTH')
    assert parse_yaml('a: [[[1]]]', limits=Limits(depth=4)) == {'a': [[[1]]]}
    with pytest.raises(ConfigError, match='nested deeper than 3 levels'):
        parse_yaml('a: [[[1]]]', limits=Limits(depth=3))
    assert len(parse_yaml(_bomb(3, 4), limits=Limits(nodes=500))['initial_state']) == 3
    with pytest.raises(ConfigError, match='more than 100 nodes'):
        parse_yaml(_bomb(3, 4), limits=Limits(nodes=100))


def test_only_regular_files_are_read_and_a_fifo_does_not_block(tmp_path):
    with pytest.raises(ConfigError, match='not a regular file'):
        load_yaml_file(tmp_path)
    fifo = tmp_path / 'pipe.yaml'
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match='not a regular file'):
        load_yaml_file(fifo)
    with pytest.raises(ConfigError, match='cannot open'):
        load_yaml_file(tmp_path / 'missing.yaml')


# -- YAML's own types, strictly (item 7) ------------------------------------------------------

@pytest.mark.parametrize('field,value', [
    ('horizon', "'5'"), ('initial_state', "['11', '-4', '6', '0', '0', '0']"),
    ('alpha', "'0.1'"), ('alpha', 'true'), ('horizon', '5.0'), ('horizon', 'true'),
    ('initial_state', '[true, 0, 0, 0, 0, 0]'),
])
def test_a_number_is_a_yaml_number(field, value):
    cfg = parse_yaml(GAMMA)
    cfg[field] = yaml.safe_load(value)
    with pytest.raises(ConfigError, match=field.split('.')[0]):
        load_scenario(cfg)


def test_numbers_everywhere_refuse_strings():
    for path, value in [(('dynamics', 'radius'), '42164000'),
                        (('inputs', 'box', 'lower'), ['-0.1', -0.1, -0.1]),
                        (('random_model', 'distribution', 'a'), '1000'),
                        (('targets', 0, 'h'), [0, 0, 0, 0, '10'])]:
        cfg = parse_yaml(GAMMA)
        node = cfg
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
        with pytest.raises(ConfigError, match='got .* \\(a string\\)'):
            load_scenario(cfg)
    with pytest.raises(ConfigError, match="got '5' \\(a string\\)"):
        finite_number('5', 'x')


def test_a_scenario_name_that_is_no_path_is_one_line():
    with pytest.raises(ConfigError, match="no scenario file 'xxx"):
        load_scenario('x' * 5000)


def test_arrays_from_python_are_accepted():
    cfg = parse_yaml(GAMMA)
    cfg['initial_state'] = np.array([11, -4, 6, 0, 0, 0])
    cfg['inputs']['box']['lower'] = (-0.1, -0.1, -0.1)
    np.testing.assert_array_equal(load_scenario(cfg).x0, [11, -4, 6, 0, 0, 0])
    cfg['initial_state'] = np.array(['11'] * 6)
    with pytest.raises(ConfigError, match='initial_state'):
        load_scenario(cfg)


# -- ranges and budgets -------------------------------------------------------------------------

@pytest.mark.parametrize('changes,match', [
    ({'radius': 1e-300}, 'mean motion sqrt'), ({'radius': 1e300}, 'mean motion sqrt'),
    ({'radius': 1e-90}, 'state-transition products'),
    ({'gravitational_constant': 1e300, 'central_mass': 1e300}, 'out of the floating-point'),
    ({'period': 1e300}, 'state-transition products'),
])
def test_dynamics_that_cannot_be_computed_are_refused(changes, match):
    cfg = paper_config('gamma')
    cfg['dynamics'].update(changes)
    with pytest.raises(ConfigError, match=match):
        load_scenario(cfg)


def test_a_linear_model_that_blows_up_is_refused():
    cfg = {'horizon': 40, 'dynamics': {'model': 'linear', 'A': [[1e10]], 'B': [[1.0]]},
           'initial_state': [0.0], 'inputs': {'box': {'lower': [-1.0], 'upper': [1.0]}},
           'random_model': {'type': 'covariance', 'covariance': [[0.01]]},
           'targets': [{'steps': [40], 'box': {'lower': [-1.0], 'upper': [1.0]}}], 'alpha': 0.1}
    with pytest.raises(ConfigError, match='dynamics: the state-transition products'):
        load_scenario(cfg)
    cfg['dynamics']['A'] = [[[1e10]]] * 40       # time-varying: Phi(k, 0) is checked too
    with pytest.raises(ConfigError, match='dynamics: the state-transition products'):
        load_scenario(cfg)
    cfg['dynamics']['A'] = [[[0.0]]] + [[[1e10]]] * 39     # Phi(k, 0) = 0, Phi(40, 1) = 1e390
    with pytest.raises(ConfigError, match='scenario: the moment maps reach'):
        Moments.of(load_scenario(cfg))


def test_the_memory_estimate_covers_the_moment_maps(gamma):
    mo = Moments.of(gamma)
    held = sum(x.nbytes for x in (mo.e_x0, mo.e_u, mo.w, mo.f, mo.noise_map))
    estimate = estimated_bytes(gamma.horizon, gamma.n, gamma.m, gamma.model.dims[2],
                               gamma.num_halfspaces)
    assert held <= estimate <= 3 * held + 8 * 36 * 36


def test_the_memory_limit_is_configurable():
    cfg = paper_config('gamma')
    cfg['horizon'] = 200
    with pytest.raises(ConfigError, match='200 steps with n=6 and m=3 need at least'):
        load_scenario(cfg, limits=Limits(memory_bytes=1 << 20))
    cfg['targets'][1]['steps'] = list(range(1, 201))
    with pytest.raises(ConfigError, match=r'scenario: 200 steps with n=6, m=3, p=3 and 2420 '):
        load_scenario(cfg)
    assert load_scenario(cfg, limits=Limits(memory_bytes=8 << 30)).horizon == 200


def test_a_long_horizon_is_refused_at_once_or_loaded_in_linear_time():
    cfg = paper_config('gamma')
    cfg['horizon'] = 3000
    start = time.process_time()
    with pytest.raises(ConfigError, match='3000 steps with n=6 and m=3 need at least'):
        load_scenario(cfg)
    assert time.process_time() - start < 0.1
    # One state, few half-spaces: 3000 steps fit the budget and load quickly.
    one = {'horizon': 3000, 'dynamics': {'model': 'linear', 'A': [[1.0]], 'B': [[1.0]]},
           'initial_state': [0.0], 'inputs': {'box': {'lower': [-1.0], 'upper': [1.0]}},
           'random_model': {'type': 'column_multipliers',
                            'per_step': [{'family': 'gamma', 'a': 100, 'scale': 0.01}] * 3000},
           'targets': [{'steps': [3000], 'box': {'lower': [-5.0], 'upper': [5.0]}}]}
    start = time.process_time()
    assert load_scenario(one).horizon == 3000
    assert time.process_time() - start < 2.0


@pytest.mark.parametrize('family,params', [
    ('studentized_range', {'k': 3, 'df': 10}), ('vonmises', {'kappa': 4}),
    ('ksone', {'n': 1000}), ('gausshyper', {'a': 1, 'b': 1, 'c': 1, 'z': 1}),
    ('kappa4', {'h': 0.1, 'k': 0.0}),
])
def test_families_scipy_integrates_slowly_are_refused_by_name(family, params):
    start = time.process_time()
    with pytest.raises(ConfigError, match=f'd.family: {family} is refused: scipy has no closed '):
        Distribution.from_config({'family': family, **params}, 'd')
    assert time.process_time() - start < 0.2


def test_closed_form_families_and_their_parameters_are_checked():
    for cfg in ({'family': 'gamma', 'a': 1000.0, 'scale': 0.001}, {'family': 't', 'df': 2.5},
                {'family': 'truncexpon', 'b': 3.0}, {'family': 'loguniform', 'a': 1, 'b': 2}):
        Distribution.from_config(cfg, 'd')
    with pytest.raises(ConfigError, match=r'bad parameters for gamma \(a, loc, scale\)'):
        Distribution.from_config({'family': 'gamma', 'df': 2}, 'd')
    with pytest.raises(ConfigError, match='d.family: expected the name'):
        Distribution.from_config({'family': ['gamma']}, 'd')
    for cfg in ({'family': 'gamma', 'a': 1e300, 'scale': 1e300},
                {'family': 'kappa4', 'h': -0.1, 'k': 0.1}):
        with pytest.raises(ConfigError, match='a finite mean and a finite non-negative variance'):
            Distribution.from_config(cfg, 'd')


def test_the_monte_carlo_budget(gamma):
    with pytest.raises(ConfigError, match=r'samples: 1000000000000 trajectories of paper_gamma '
                                          r'are 4.95e\+14 multiply-adds'):
        check_samples(gamma, 10 ** 12)
    assert check_samples(gamma, 202_020_202) == 202_020_202
    with pytest.raises(ConfigError, match=r'at most 2020 \(CCOC_MAX_MC_WORK'):
        check_samples(gamma, 10 ** 6, limits=Limits(mc_work=10 ** 6))
    start = time.process_time()
    with pytest.raises(ConfigError, match='samples: 1000000000000 trajectories'):
        monte_carlo(gamma, np.zeros((5, 3)), samples=10 ** 12)
    assert time.process_time() - start < 0.1


def test_every_yaml_read_of_the_package_goes_through_the_safe_reader():
    import ast
    readers = {'load', 'safe_load', 'full_load', 'unsafe_load', 'load_all', 'safe_load_all',
               'full_load_all', 'unsafe_load_all'}
    calls = []
    for path in sorted((ROOT / 'ccoc_ros').rglob('*.py')):
        if path == ROOT / 'ccoc_ros' / 'yaml_reader.py':
            continue                  # the safe reader itself
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if (isinstance(node, ast.Attribute) and node.attr in readers
                    and isinstance(node.value, ast.Name) and node.value.id == 'yaml'):
                calls.append(f'{path.relative_to(ROOT)}:{node.lineno}')
            if isinstance(node, ast.ImportFrom) and node.module == 'yaml':
                calls += [f'{path.relative_to(ROOT)}:{node.lineno}' for a in node.names
                          if a.name in readers]
    assert calls == []


def test_the_paper_scenarios_are_read_with_the_package_limits(monkeypatch):
    path = ROOT / 'config' / 'scenarios' / 'paper_gamma.yaml'
    assert paper_config('gamma') == load_yaml_file(path)
    monkeypatch.setenv('CCOC_MAX_FILE_BYTES', '100')
    with pytest.raises(ConfigError, match='over the limit of 100 bytes'):
        paper_config('gamma')
