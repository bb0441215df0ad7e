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
Property: any mutation of a shipped scenario is either a scenario or refused in one line.

Hypothesis mutates ``config/scenarios/*.yaml`` (values swapped for hostile ones, keys dropped or
added, lists cut or grown, text and bytes damaged, re-encoded, nested, aliased; and scenarios of
the general linear form) and loads the result in this process. A refusal must be a
:class:`ConfigError` of one line, raised without a warning or any output within 0.8 s of CPU
time (the subprocess tests of ``test_input_files.py`` add the interpreter's start-up, to stay
under 2 s), and ``ccoc solve``
must print exactly that line and exit 2. Anything accepted must give its moment maps (or a
one-line refusal of their overflow), silently. The examples are derandomised (the same every run);
``CCOC_FUZZ_EXAMPLES`` sets how many, ``CCOC_FUZZ_RANDOM=1`` draws new ones.
"""

import contextlib
import copy
import io
import math
import os
from pathlib import Path
import time
import warnings

from ccoc_ros import load_scenario
from ccoc_ros.errors import ConfigError
from ccoc_ros.model.moments import Moments
from ccoc_ros.tools import cli
from ccoc_ros.yaml_reader import parse_yaml
from hypothesis import event, given, HealthCheck, settings
from hypothesis import strategies as st
import pytest
import scipy.stats
import yaml

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / 'config' / 'scenarios').glob('*.yaml'))
TEXTS = {p.name: p.read_text() for p in SHIPPED}
TREES = {name: parse_yaml(text) for name, text in TEXTS.items()}
EXAMPLES = int(os.environ.get('CCOC_FUZZ_EXAMPLES', '500'))
# In-process CPU time of a refusal: the ~1 s of interpreter and imports of a real `ccoc solve`
# come on top, and the whole must stay under 2 s (CPU time: other suites may share the cores).
REFUSAL_S = 0.8

FAMILIES = sorted(n for n in dir(scipy.stats)
                  if isinstance(getattr(scipy.stats, n), scipy.stats.rv_continuous))
HOSTILE = [0, -1, 1, 2, 7, 10 ** 6, 10 ** 12, 10 ** 400, 0.0, -0.0, 1e-300, 5e-324, 1e300,
           -1e300, math.nan, math.inf, -math.inf, True, False, None, '', '5', '1e5', '-4',
           'inf', 'paper_gamma', [], {}, [1, 2], [[1]], {'a': 1}, [0.0] * 6, [1e300] * 6,
           ['11', '-4', '6', '0', '0', '0'], list(range(1, 60)), [True] * 3, 'linear',
           'covariance', 'column_multipliers', 'zoh', 'cantelli', 'gaussian', 'fuel_l1', 'norm',
           {'norm': {'bound': 0.1, 'order': 'inf'}}, {'covariance': [[0.0] * 6] * 6}]
KEYS = ['extra', 'horizon', 'name', 'alpha', 'bound', 'cost', 'acs', 'process_noise', 'rows',
        'per_step', 'mean', 'covariance', 'type', 'model', 'mu', 'A', 'B', 'norm', 'box', 'order',
        'G', 'h', 'steps', 'tolerance', 'max_iterations', 'delta', 1, None, True]
values = st.one_of(
    st.sampled_from(HOSTILE),
    st.integers(-10 ** 7, 10 ** 7),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.lists(st.floats(-1e6, 1e6), max_size=8),
    st.builds(lambda family, params: {'family': family, **params},
              st.sampled_from(FAMILIES + ['normal', 'no_such_family']),
              st.dictionaries(st.sampled_from(['a', 'b', 'c', 'k', 'df', 'loc', 'scale', 's']),
                              st.floats(-10, 1e4), max_size=3))).map(copy.deepcopy)   # unshared


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, prefix + (key,))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _paths(value, prefix + (i,))


def _get(node, path):
    for key in path:
        node = node[key]
    return node


@st.composite
def tree_mutation(draw):
    """Change the parsed file: one to three edits at random places."""
    tree = parse_yaml(TEXTS[draw(st.sampled_from(sorted(TEXTS)))])
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(tree))
        path = draw(st.sampled_from(paths[1:]))
        parent, key = _get(tree, path[:-1]), path[-1]
        action = draw(st.sampled_from(['replace', 'replace', 'replace', 'delete', 'add',
                                       'grow', 'shrink', 'wrap']))
        if action == 'replace':
            parent[key] = draw(values)
        elif action == 'delete':
            del parent[key]
        elif action == 'add':
            if isinstance(parent, dict):
                parent[draw(st.sampled_from(KEYS))] = draw(values)
            else:
                parent.insert(key, draw(values))
        elif action == 'grow' and isinstance(parent[key], list):
            parent[key] = parent[key] * draw(st.integers(2, 40))
        elif action == 'shrink' and isinstance(parent[key], list):
            parent[key] = parent[key][:draw(st.integers(0, max(len(parent[key]) - 1, 0)))]
        elif action == 'wrap':
            parent[key] = [parent[key]] * draw(st.integers(1, 3))
        if not isinstance(tree, dict) or not tree:
            break
    return yaml.safe_dump(tree, sort_keys=False).encode()


@st.composite
def text_mutation(draw):
    """Damage the text or the bytes of a file."""
    data = TEXTS[draw(st.sampled_from(sorted(TEXTS)))].encode()
    for _ in range(draw(st.integers(1, 3))):
        at = draw(st.integers(0, len(data)))
        action = draw(st.sampled_from(['insert', 'delete', 'bytes', 'truncate', 'line',
                                       'utf16', 'replace']))
        if action == 'insert':
            data = data[:at] + draw(st.sampled_from(
                ['[', ']', '{', '}', ':', '- ', '\t', '&a ', '*a', '!!binary ', '!!python/name:'
                 'os.system ', '---\n', '"', "'", '#', '\n', '\x00', '\x1b', '<<: ', '? '])
            ).encode() + data[at:]
        elif action == 'delete':
            data = data[:at] + data[at + draw(st.integers(1, 40)):]
        elif action == 'bytes':
            data = data[:at] + draw(st.binary(min_size=1, max_size=8)) + data[at:]
        elif action == 'truncate':
            data = data[:at]
        elif action == 'line':
            lines = data.split(b'\n')
            i = draw(st.integers(0, len(lines) - 1))
            lines.insert(i, lines[i] * draw(st.integers(1, 2)))
            data = b'\n'.join(lines)
        elif action == 'utf16':
            data = data.decode('utf-8', 'replace').encode(draw(st.sampled_from(
                ['utf-16', 'utf-16-le', 'utf-32', 'latin-1'])), 'replace')
        else:
            data = data.replace(*draw(st.sampled_from([
                (b'5', b'5000000'), (b'60.0', b'1e-300'), (b'42164000.0', b'1e300'),
                (b'gamma', b'studentized_range'), (b'beta', b'vonmises'), (b'0.15', b'0.9'),
                (b'11.0', b"'11'"), (b'[', b'[['), (b'impulsive', b'zoh')])), 1)
    return data


@st.composite
def structure(draw):
    """Hostile structures: deep nesting, alias expansion, huge sizes and sample counts."""
    text = TEXTS[draw(st.sampled_from(sorted(TEXTS)))]
    kind = draw(st.sampled_from(['nest', 'bomb', 'horizon', 'big', 'anchors']))
    if kind == 'nest':
        depth = draw(st.integers(20, 3000))
        inner = '[' * depth + ']' * depth
        return (text + f'extra: {inner}\n').encode()
    if kind == 'bomb':
        width, levels = draw(st.integers(2, 12)), draw(st.integers(3, 12))
        s = '&a0 [' + ', '.join(['1.0'] * width) + ']'
        for i in range(1, levels):
            s = f'&a{i} [' + s + ', ' + ', '.join([f'*a{i - 1}'] * (width - 1)) + ']'
        return text.replace('[11.0, -4.0, 6.0, 0.0, 0.0, 0.0]', s, 1).encode()
    if kind == 'horizon':
        return text.replace('horizon: 5', f'horizon: {draw(st.integers(6, 10 ** 30))}',
                            1).encode()
    if kind == 'big':
        return (text + '#' * draw(st.integers(1 << 20, 3 << 20))).encode()
    # One distribution per step, all aliases of the first.
    steps = draw(st.integers(1, 40))
    start = text.index('  distribution: {')
    end = text.index('}', start) + 1
    dist = text[start + len('  distribution: '):end]
    return (text[:start] + '  per_step: [' + ', '.join([f'&d [{dist}, {dist}, {dist}]']
                                                       + ['*d'] * (steps - 1)) + ']'
            + text[end:]).replace('horizon: 5', f'horizon: {steps}', 1).encode()


@st.composite
def linear_scenario(draw):
    """Write a scenario of the general form: linear dynamics, Gaussian vec(B), noise."""
    n, m = draw(st.integers(1, 4)), draw(st.integers(1, 3))
    horizon = draw(st.integers(1, 12))
    hostile = draw(st.integers(0, 3)) == 0      # a quarter of the cases: extreme entries
    extreme = [1e150, 1e-300, 1e300] * hostile
    entry = st.one_of(st.floats(-2, 2), st.sampled_from([0.0, 1.0] + extreme))

    def matrix(rows, cols):
        return draw(st.lists(st.lists(entry, min_size=cols, max_size=cols), min_size=rows,
                             max_size=rows))

    def per_step(rows, cols):
        if draw(st.booleans()):
            return matrix(rows, cols)
        count = draw(st.sampled_from([horizon] * 3 + [horizon + 1]))
        return [matrix(rows, cols) for _ in range(count)]

    p = n * m
    root = [[draw(st.floats(0, 0.1)) if i == j else 0.0 for j in range(p)] for i in range(p)]
    cfg = {'name': 'fuzz', 'horizon': horizon,
           'dynamics': {'model': 'linear', 'A': per_step(n, n), 'B': per_step(n, m),
                        'period': draw(st.sampled_from([1.0, 0.1] + [1e-300, 1e300] * hostile))},
           'initial_state': [draw(entry) for _ in range(n)],
           'inputs': {'box': {'lower': [-1.0] * m, 'upper': [1.0] * m}},
           'random_model': {'type': 'covariance', 'covariance': root},
           'targets': [{'steps': [horizon], 'box': {'lower': [-10.0] * n, 'upper': [10.0] * n}}],
           'alpha': 0.1}
    if draw(st.booleans()):
        cfg['process_noise'] = {'covariance': per_step(n, n)}
    if draw(st.booleans()):
        cfg['random_model'] = {'type': 'column_multipliers', 'rows': list(range(n)),
                               'distribution': draw(values)}
    return yaml.safe_dump(cfg).encode()


def _quiet(function, *args):
    """Run a function; return its value or ConfigError, its output, CPU time and warnings."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), \
            warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        start = time.process_time()
        try:
            value = function(*args)
        except ConfigError as exc:
            value = exc
        elapsed = time.process_time() - start
    return value, out.getvalue() + err.getvalue(), elapsed, caught


@pytest.fixture(scope='module')
def scratch(tmp_path_factory):
    return tmp_path_factory.mktemp('fuzz') / 'mutated.yaml'


@settings(max_examples=EXAMPLES, derandomize=not os.environ.get('CCOC_FUZZ_RANDOM'),
          deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                 HealthCheck.function_scoped_fixture])
@given(data=st.one_of(tree_mutation(), text_mutation(), structure(), linear_scenario()))
def test_a_mutated_scenario_is_loaded_or_refused_in_one_line(scratch, data):
    scratch.write_bytes(data)
    scenario, printed, elapsed, caught = _quiet(load_scenario, scratch)
    assert not caught and not printed, ([str(w.message) for w in caught], printed)
    if isinstance(scenario, ConfigError):
        event('refused')
        assert '\n' not in str(scenario) and elapsed < REFUSAL_S, (elapsed, str(scenario))
        # The command line says the same, in one line, with status 2.
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            assert cli.main(['solve', str(scratch)]) == 2
        assert err.getvalue() == f'ccoc: error: {scenario}\n'
    else:
        # Accepted: its moment maps are computed, or refused in one line (overflow).
        moments, printed, elapsed, caught = _quiet(Moments.of, scenario)
        assert not caught and not printed, ([str(w.message) for w in caught], printed)
        event('accepted' if isinstance(moments, Moments) else 'refused by the moment maps')
