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

"""Campaign files: the shipped one loads, every bad field is named, the sweep makes cells."""

import datetime
from pathlib import Path
import subprocess
import sys

from ccoc_ros.campaign.chunks import plan_chunks
from ccoc_ros.campaign.config import load_campaign, parse_campaign
from ccoc_ros.errors import ConfigError
import numpy as np
import pytest
from support.command import cli_here
import yaml

BASE = {'scenario': 'paper_beta', 'episodes': 10, 'seed': 0,
        'dispersion': {'initial_state': {'distribution': 'uniform',
                                         'half_width': [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3]}},
        'planner': {'method': 'vp', 'allocation': 'joint', 'risk_mode': 'carry'}}


def with_(path, value):
    """Return BASE with one entry (dotted path) replaced, or removed when value is ...."""
    cfg = yaml.safe_load(yaml.safe_dump(BASE))
    *parents, last = path.split('.')
    node = cfg
    for p in parents:
        node = node.setdefault(p, {})
    if value is ...:
        node.pop(last, None)
    else:
        node[last] = value
    return cfg


def test_the_shipped_campaign_loads():
    c = load_campaign('paper_beta_dispersed')
    assert (c.name, c.scenario.name, c.episodes, c.seed) == (
        'paper_beta_dispersed', 'paper_beta', 10000, 0)
    assert c.dispersion.distribution.value == 'uniform'
    np.testing.assert_array_equal(c.dispersion.width, [0.5, 0.5, 0.5, 0.001, 0.001, 0.001])
    assert len(c.cells) == 1 and c.cells[0].label == 'all'
    assert c.cells[0].planner.allocation.value == 'joint'


def test_the_shipped_sweep_is_a_grid_of_six_cells():
    c = load_campaign('paper_gamma_alpha_sweep')
    assert (c.scenario.name, c.episodes, c.total_episodes) == ('paper_gamma', 2000, 12000)
    assert [(cell.planner.alpha, cell.dispersion.width[0]) for cell in c.cells] == [
        (alpha, 0.25 * scale) for alpha in (0.05, 0.1, 0.15) for scale in (1, 2)]
    assert c.cells[3].label == 'alpha=0.1, dispersion_scale=2'


def test_overrides_and_chunks():
    c = parse_campaign(with_('chunk_size', 4), episodes=10, seed=7)
    assert (c.episodes, c.seed) == (10, 7)
    chunks = plan_chunks(c)
    assert [(k.start, k.stop) for k in chunks] == [(0, 4), (4, 8), (8, 10)]
    assert len({k.name for k in chunks}) == 3


def test_the_sweep_is_a_grid_in_the_order_written():
    cfg = with_('sweep', {'alpha': [0.05, 0.1], 'dispersion_scale': [0.5, 1, 2]})
    c = parse_campaign(cfg)
    assert [cell.settings for cell in c.cells][:4] == [
        {'alpha': 0.05, 'dispersion_scale': 0.5}, {'alpha': 0.05, 'dispersion_scale': 1},
        {'alpha': 0.05, 'dispersion_scale': 2}, {'alpha': 0.1, 'dispersion_scale': 0.5}]
    assert len(c.cells) == 6 and c.total_episodes == 60
    assert c.cells[3].planner.alpha == 0.1
    np.testing.assert_allclose(c.cells[2].dispersion.width, 2 * c.dispersion.width)
    assert len(plan_chunks(c)) == 6


def test_normal_dispersion_and_a_scenario_path_relative_to_the_file(tmp_path):
    from ccoc_ros.model.scenario_file import config_dir
    (tmp_path / 'sub').mkdir()
    (tmp_path / 'sub' / 'mine.yaml').write_text(
        (config_dir() / 'scenarios' / 'paper_beta.yaml').read_text())
    cfg = with_('scenario', 'sub/mine.yaml')
    cfg['dispersion'] = {'initial_state': {'distribution': 'normal', 'std': [0.1] * 6}}
    path = tmp_path / 'c.yaml'
    path.write_text(yaml.safe_dump(cfg))
    c = load_campaign(path)
    assert c.dispersion.distribution.value == 'normal' and c.name == 'c'


@pytest.mark.parametrize('path, value, field, words', [
    ('colour', 'red', 'campaign.colour', 'unknown key'),
    ('episodes', ..., 'campaign.episodes', 'missing'),
    ('episodes', 0, 'campaign.episodes', 'integer >= 1'),
    ('episodes', '100', 'campaign.episodes', 'integer >= 1'),
    ('episodes', 10**9 + 1, 'campaign.episodes', 'more than'),
    ('seed', -1, 'campaign.seed', 'integer in [0, 2^63)'),
    ('seed', 2**63, 'campaign.seed', 'integer in [0, 2^63)'),
    ('seed', 99999999999999999999, 'campaign.seed', 'integer in [0, 2^63)'),
    ('seed', None, 'campaign.seed', 'integer in [0, 2^63)'),
    ('episodes', 10**30, 'campaign.episodes', 'more than'),
    ('seed', 1.5, 'campaign.seed', 'integer'),
    ('chunk_size', 0, 'campaign.chunk_size', 'integer >= 1'),
    ('model_check_life', 0, 'campaign.model_check_life', 'integer >= 1'),
    ('model_check_life', 7, 'campaign.model_check_life', 'divisor of chunk_size'),
    ('scenario', 'no_such', 'campaign.scenario', 'no scenario file'),
    ('scenario', 12, 'campaign.scenario', 'shipped name or a path'),
    ('planner.metod', 'vp', 'campaign.planner.metod', 'unknown key'),
    ('planner.method', 'vpp', 'campaign.planner.method', 'unknown method'),
    ('planner.allocation', 'best', 'campaign.planner.allocation', 'expected one of'),
    ('planner.risk_mode', 'later', 'campaign.planner.risk_mode', 'one of carry, fresh'),
    ('planner.alpha', 1.2, 'campaign.planner.alpha', 'expected a number in (0, 1)'),
    ('planner.alpha', 'x', 'campaign.planner.alpha', 'finite number'),
    ('planner.method', 'gaussian', 'campaign.planner.method', 'Gaussian model'),
    ('planner', [1], 'campaign.planner', 'expected a mapping'),
    ('planner.solve_deadline', -1, 'campaign.planner.solve_deadline', 'number in (0, 3600]'),
    ('planner.solve_deadline', 0, 'campaign.planner.solve_deadline', 'got 0'),
    ('planner.solve_deadline', 'soon', 'campaign.planner.solve_deadline', 'finite number'),
    ('sweep.solve_deadline', [0.1, -2], 'campaign.sweep.solve_deadline[1]', 'got -2'),
    ('dispersion.initial_state.distribution', 'cauchy',
     'campaign.dispersion.initial_state.distribution', 'uniform or normal'),
    ('dispersion.initial_state.half_width', [1, 2], 'campaign.dispersion.initial_state.half_width',
     'expected 6 values'),
    ('dispersion.initial_state.half_width', [1, 2, 3, 4, 5, -6],
     'campaign.dispersion.initial_state.half_width[5]', '>= 0'),
    ('dispersion.initial_state.std', [1] * 6, 'campaign.dispersion.initial_state.std',
     'takes half_width'),
    ('dispersion.initial_state.half_width', ..., 'campaign.dispersion.initial_state.half_width',
     'missing'),
    ('dispersion.spin', 1, 'campaign.dispersion.spin', 'unknown key'),
    ('sweep.alpha', 0.1, 'campaign.sweep.alpha', 'non-empty list'),
    ('sweep.alpha', [], 'campaign.sweep.alpha', 'non-empty list'),
    ('sweep.alpha', [0.1, 0.1], 'campaign.sweep.alpha[1]', 'listed twice'),
    ('sweep.dispersion_scale', [1, 1.0], 'campaign.sweep.dispersion_scale[1]', 'listed twice'),
    ('sweep.method', ['vp', 'VP'], 'campaign.sweep.method[1]', 'same value as'),
    ('sweep.allocation', ['joint', 'Joint'], 'campaign.sweep.allocation[1]', 'listed twice'),
    ('sweep.method', [datetime.date(2026, 1, 1)], 'campaign.sweep.method[0]', 'expected a name'),
    ('sweep.alpha', [0.1, datetime.date(2026, 1, 1)], 'campaign.sweep.alpha[1]',
     'finite number'),
    ('sweep.max_iterations', [5, True], 'campaign.sweep.max_iterations[1]',
     'integer in [1, 10000]'),
    ('sweep.alpha', [0.1, 2.0], 'campaign.sweep.alpha[1]', 'number in (0, 1)'),
    ('planner', [], 'campaign.planner', 'expected a mapping'),
    ('planner', False, 'campaign.planner', 'expected a mapping, got False (a boolean)'),
    ('planner', 0, 'campaign.planner', 'expected a mapping'),
    ('planner', '', 'campaign.planner', 'expected a mapping'),
    ('planner.method', None, 'campaign.planner.method', 'expected a name'),
    ('dispersion', [], 'campaign.dispersion', 'expected a mapping'),
    ('dispersion', False, 'campaign.dispersion', 'expected a mapping, got False (a boolean)'),
    ('sweep', [], 'campaign.sweep', 'expected a mapping'),
    ('sweep', 0, 'campaign.sweep', 'expected a mapping'),
    ('dispersion.initial_state.half_width', [1e300, 0, 0, 0, 0, 0],
     'campaign.dispersion.initial_state.half_width[0]', "planner's state envelope"),
    ('dispersion.initial_state.half_width', [0, 0, 0, 0, 0, 1e9],
     'campaign.dispersion.initial_state.half_width[5]', 'm/s'),
    ('sweep.dispersion_scale', [1, 1e308], 'campaign.sweep.dispersion_scale[1]',
     "beyond the planner's state envelope"),
    ('sweep.alpha', [0.1, 1.3], 'campaign.sweep.alpha[1]', 'expected a number in (0, 1)'),
    ('sweep.alpha', [[0.1]], 'campaign.sweep.alpha[0]', 'single value'),
    ('sweep.horizon', [3, 4], 'campaign.sweep.horizon', 'unknown key'),
    ('sweep.method', ['vp', 'nope'], 'campaign.sweep.method[1]', 'unknown method'),
    ('sweep.dispersion_scale', [-1], 'campaign.sweep.dispersion_scale[0]', '>= 0'),
    ('plant', 'mujoco', 'campaign.plant', 'expected cwh or basilisk'),
    ('plant', 3, 'campaign.plant', 'expected a name'),
    ('sweep.plant', ['cwh', 'nope'], 'campaign.sweep.plant[1]', 'unknown plant'),
    ('sweep.plant', ['cwh', 'CWH'], 'campaign.sweep.plant[1]', 'listed twice'),
])
def test_a_bad_field_is_named(path, value, field, words):
    with pytest.raises(ConfigError) as err:
        parse_campaign(with_(path, value))
    assert err.value.field == field, str(err.value)
    assert words in str(err.value)


def test_a_boolean_is_described_as_the_scenario_reader_does():
    from ccoc_ros.model.scenario_file import config_dir, load_scenario
    from ccoc_ros.yaml_reader import load_yaml_file
    scenario = load_yaml_file(config_dir() / 'scenarios' / 'paper_beta.yaml')
    scenario['inputs'] = True
    with pytest.raises(ConfigError) as in_scenario:
        load_scenario(scenario)
    with pytest.raises(ConfigError) as in_campaign:
        parse_campaign(with_('planner', True))
    assert str(in_scenario.value).endswith('expected a mapping, got True (a boolean)')
    assert str(in_campaign.value).endswith('expected a mapping, got True (a boolean)')


def test_sweeping_the_dispersion_needs_one():
    cfg = with_('dispersion', ...)
    cfg['sweep'] = {'dispersion_scale': [1, 2]}
    with pytest.raises(ConfigError, match='needs a dispersion'):
        parse_campaign(cfg)


def test_too_many_cells():
    cfg = with_('sweep', {'max_iterations': list(range(1, 101)),
                          'dispersion_scale': list(range(101))})
    with pytest.raises(ConfigError, match='cells; at most'):
        parse_campaign(cfg)


@pytest.mark.parametrize('text, words', [
    (b'\xff\xfe\x00\x01garbage', 'UTF-8'),
    (b'scenario: [unclosed', 'c.yaml:'),
    (b'- just\n- a list\n', 'expected a mapping'),
    (b'a: &a [x, x, x, x, x, x, x, x, x, x]\n' + b''.join(
        b'%c: &%c [' % (c, c) + b', '.join([b'*%c' % (c - 1)] * 10) + b']\n'
        for c in range(ord('b'), ord('k'))), 'alias'),
])
def test_a_hostile_file_is_one_line_exit_2(tmp_path, text, words):
    path = tmp_path / 'c.yaml'
    path.write_bytes(text)
    status, _, err, cpu = cli_here('campaign', path, '--out', tmp_path / 'out')
    assert status == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert words in err and 'Traceback' not in err
    assert cpu < 10                                # a refusal, not a hang
    assert not (tmp_path / 'out').exists()         # nothing made before the file is valid


def test_a_missing_file_names_the_shipped_ones(tmp_path):
    with pytest.raises(ConfigError, match='paper_beta_dispersed'):
        load_campaign(tmp_path / 'nope.yaml')
    with pytest.raises(ConfigError, match='no campaign file'):
        load_campaign(Path('nope'))


def test_too_many_chunks_asks_for_a_larger_chunk_size():
    cfg = with_('episodes', 10**6)
    cfg['chunk_size'] = 1
    with pytest.raises(ConfigError) as err:
        parse_campaign(cfg)
    assert err.value.field == 'campaign.chunk_size'
    assert 'at most 100000' in str(err.value) and 'chunk_size of at least 10' in str(err.value)
    cfg['chunk_size'] = 10                         # 10^5 chunks: the limit itself
    assert parse_campaign(cfg).chunk_size == 10


@pytest.mark.parametrize('path, value, overrides, field', [
    ('episodes', -5, {'episodes': 20}, 'campaign.episodes'),
    ('seed', 'abc', {'seed': 1}, 'campaign.seed'),
    ('seed', 2**63, {'seed': 1}, 'campaign.seed'),
    ('seed', 0, {'seed': 2**63}, '--seed'),
    ('seed', 0, {'seed': -1}, '--seed'),
    ('seed', 0, {'episodes': 10**30}, '--episodes'),
])
def test_overrides_do_not_hide_a_bad_file(path, value, overrides, field):
    with pytest.raises(ConfigError) as err:
        parse_campaign(with_(path, value), **overrides)
    assert err.value.field == field, str(err.value)


def test_a_relative_scenario_path_is_taken_from_the_campaign_file_only(tmp_path, monkeypatch):
    from ccoc_ros.model.scenario_file import config_dir
    (tmp_path / 'here').mkdir()
    (tmp_path / 'here' / 'mine.yaml').write_text(
        (config_dir() / 'scenarios' / 'paper_beta.yaml').read_text())
    (tmp_path / 'there').mkdir()
    path = tmp_path / 'there' / 'c.yaml'
    path.write_text(yaml.safe_dump(with_('scenario', 'mine.yaml')))
    monkeypatch.chdir(tmp_path / 'here')           # mine.yaml is in the current folder only
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert err.value.field == 'campaign.scenario'
    assert 'next to the campaign file' in str(err.value)
    path.write_text(yaml.safe_dump(with_('scenario', '../here/mine.yaml')))
    assert load_campaign(path).scenario.name == 'paper_beta'
    path.write_text(yaml.safe_dump(with_('scenario', 'paper_beta')))       # a shipped name
    assert load_campaign(path).scenario.name == 'paper_beta'
    path.write_text(yaml.safe_dump(with_('scenario', str(tmp_path / 'here' / 'mine.yaml'))))
    assert load_campaign(path).scenario.name == 'paper_beta'


def test_a_scenario_error_says_it_is_in_the_scenario_file_and_never_shows_its_content(tmp_path):
    secret = tmp_path / 'passwd'
    secret.write_text('root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1::/usr/sbin:/bin/sh\n')
    path = tmp_path / 'c.yaml'
    path.write_text(yaml.safe_dump(with_('scenario', 'passwd')))
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert err.value.field == 'campaign.scenario'
    assert 'root:' not in str(err.value) and 'daemon' not in str(err.value)
    assert 'passwd' in str(err.value)
    path.write_text(yaml.safe_dump(with_('scenario', 'c.yaml')))    # a campaign, not a scenario
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert err.value.field == 'campaign.scenario'
    assert f'in {str(path)!r}: ' in str(err.value) and 'unknown key' in str(err.value)


def test_the_identity_compares_settings_as_parsed():
    def identity(**entries):
        cfg = with_('planner', {})
        for key, value in entries.items():
            cfg = yaml.safe_load(yaml.safe_dump(cfg))
            *parents, last = key.split('.')
            node = cfg
            for p in parents:
                node = node.setdefault(p, {})
            node[last] = value
        return parse_campaign(cfg).identity()

    default = identity()
    alpha = parse_campaign(BASE).scenario.alpha
    assert identity(**{'planner.method': 'vp'}) == default
    assert identity(**{'planner.method': 'VP', 'planner.allocation': 'JOINT'}) == default
    assert identity(**{'planner.alpha': alpha}) == default
    assert identity(**{'planner.alpha': 0.1}) != identity(**{'planner.alpha': 0.15})
    assert (identity(**{'sweep.method': ['VP', 'cantelli']})
            == identity(**{'sweep.method': ['vp', 'Cantelli']}))
    assert (identity(**{'sweep.dispersion_scale': [1, 2]})
            == identity(**{'sweep.dispersion_scale': [1.0, 2.0]}))
    assert (identity(**{'sweep.dispersion_scale': [1, 2]})
            != identity(**{'sweep.dispersion_scale': [1, 3]}))
    assert identity(seed=1) != default
    # A deadline is listed when set: folders flown without one keep their identity.
    assert 'solve_deadline' not in default['cells']['0']
    assert identity(**{'planner.solve_deadline': 0.5}) != default
    assert identity(**{'planner.solve_deadline': 0.5})['cells']['0']['solve_deadline'] == 0.5


@pytest.mark.parametrize('entries, args, words', [
    ({}, ['--seed', '9223372036854775808'], 'argument --seed: expected an integer in [0, 2^63)'),
    ({}, ['--seed', 'x'], 'argument --seed: expected an integer in [0, 2^63)'),
    ({'seed': 99999999999999999999}, [], 'campaign.seed: expected an integer in [0, 2^63)'),
    ({'sweep': {'method': [datetime.date(2026, 1, 1)]}}, [], 'campaign.sweep.method[0]: '),
    ({'episodes': -5}, ['--episodes', '20', '--seed', '1'], 'campaign.episodes: '),
    ({'scenario': 'passwd'}, [], 'campaign.scenario: '),
    ({'planner': {'solve_deadline': -1}}, [],
     'campaign.planner.solve_deadline: expected a number in (0, 3600], got -1'),
    ({'planner': {'solve_deadline': [1]}}, [], 'campaign.planner.solve_deadline: '),
])
def test_a_bad_value_from_the_command_line_is_one_line_exit_2(tmp_path, entries, args, words):
    (tmp_path / 'passwd').write_text('root:x:0:0:root:/root:/bin/bash\n')
    cfg = yaml.safe_load(yaml.safe_dump(BASE))
    cfg.update(entries)
    path = tmp_path / 'c.yaml'
    path.write_text(yaml.safe_dump(cfg))
    if args == ['--seed', 'x']:         # the console script itself, in a fresh interpreter
        proc = subprocess.run([sys.executable, '-m', 'ccoc_ros.tools.cli', 'campaign',
                               str(path), '--out', str(tmp_path / 'out'), *args],
                              capture_output=True, text=True, timeout=120)
        status, err = proc.returncode, proc.stderr
    else:
        status, _, err, _ = cli_here('campaign', path, '--out', tmp_path / 'out', *args)
    assert status == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert words in err and 'Traceback' not in err and 'root:' not in err
    assert not (tmp_path / 'out').exists()


def test_a_plant_per_cell_flies_the_same_episodes_and_joins_the_identity():
    """``plant`` (issue 26): swept per cell; cwh stays out of the identity (old folders resume)."""
    from ccoc_ros.plants import PlantKind
    campaign = parse_campaign(with_('sweep', {'plant': ['cwh', 'basilisk']}))
    assert [c.plant for c in campaign.cells] == [PlantKind.CWH, PlantKind.BASILISK]
    cells = campaign.identity()['cells']
    assert 'plant' not in cells['0'] and cells['1']['plant'] == 'basilisk'
    assert parse_campaign(with_('plant', 'basilisk')).cells[0].plant is PlantKind.BASILISK
    assert parse_campaign(BASE).identity() == parse_campaign(with_('plant', 'cwh')).identity()


def test_a_scenario_basilisk_cannot_fly_is_refused_at_load():
    cfg = with_('plant', 'basilisk')
    cfg['scenario'] = 'paper_gamma'
    with pytest.raises(ConfigError) as err:
        parse_campaign(cfg)
    assert err.value.field == 'campaign.plant' and 'random_model' in str(err.value)
    assert '\n' not in str(err.value)
