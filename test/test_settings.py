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


"""The one settings table: ROS parameters, campaign keys and CLI flags all come from it."""

import argparse
from dataclasses import dataclass
from pathlib import Path

from ccoc_ros.campaign.config import campaign_settings, planner_config, PLANNER_KEYS
from ccoc_ros.closed_loop.settings import (
    add_flags, from_args, PlannerConfig, RiskMode, setting, settings_of)
from ccoc_ros.errors import ConfigError
from ccoc_ros.ros.common import config_from_params, setting_params
import pytest
import yaml


@dataclass(frozen=True)
class Extended(PlannerConfig):
    """The settings with one more, declared in one line."""

    knob: float = setting(1.5, 'A new knob', float, unit='m', low=0.0, high=10.0)


def test_a_new_setting_appears_everywhere_from_one_line():
    params = {p.name: p for p in setting_params(Extended)}
    assert params['knob'].default == 1.5 and (params['knob'].low, params['knob'].high) == (0, 10)
    assert 'A new knob (m)' in params['knob'].description
    assert 'knob' in campaign_settings(Extended)
    assert planner_config({'knob': 2.0}, 'campaign.planner', Extended).knob == 2.0
    with pytest.raises(ConfigError, match=r'campaign.planner.knob: expected a number in '
                       r'\[0, 10\], got 11'):
        planner_config({'knob': 11.0}, 'campaign.planner', Extended)
    parser = argparse.ArgumentParser()
    add_flags(parser, Extended)
    assert from_args(parser.parse_args(['--knob', '3']), Extended).knob == 3.0
    assert from_args(parser.parse_args([]), Extended) == Extended()
    values = {p.name: p.default for p in setting_params(Extended)}
    assert config_from_params(Extended, {**values, 'knob': 4.0}).knob == 4.0


def test_every_setting_is_a_parameter_a_flag_and_where_allowed_a_campaign_key():
    specs = settings_of(PlannerConfig)
    names = [s.name for s in specs]
    assert names == ['method', 'allocation', 'alpha', 'risk_mode', 'max_iterations',
                     'time_limit', 'solve_deadline', 'confidence', 'samples', 'sample_seed',
                     'lower_bound', 'model_check', 'model_check_rate', 'model_check_window',
                     'model_check_tolerance', 'on_model_rejected', 'widen_delta']
    assert [p.name for p in setting_params(PlannerConfig)] == [s.parameter for s in specs]
    assert PLANNER_KEYS == tuple(s.name for s in specs if s.campaign)
    assert 'time_limit' not in PLANNER_KEYS       # wall-clock: tables must be reproducible
    assert 'solve_deadline' in PLANNER_KEYS       # it only measures: no plan changes
    parser = argparse.ArgumentParser()
    add_flags(parser)
    flags = {a.dest for a in parser._actions}
    assert set(names) <= flags


def test_the_parameter_file_lists_the_table():
    listed = yaml.safe_load((Path(__file__).parents[1] / 'config/planner.yaml').read_text())
    values = listed['planner']['ros__parameters']
    for p in setting_params(PlannerConfig):
        assert values[p.name] == p.default, p.name


@pytest.mark.parametrize('field, value, match', [
    ('method', 'scenario', "'scenario' is not accepted here; expected one of vp, cantelli"),
    ('risk_mode', 'later', 'unknown risk mode'),
    ('alpha', 1.0, r'expected a number in \(0, 1\), got 1'),
    ('max_iterations', 2.5, r'expected an integer in \[1, 10000\], got 2.5'),
    ('confidence', 1.0, r'expected a number in \[0.5, 1\), got 1'),
    ('samples', 99, r'expected an integer in \[100, 1e\+07\], got 99'),
])
def test_bad_values_name_the_field_and_the_accepted_values(field, value, match):
    with pytest.raises(ConfigError, match=match) as err:
        PlannerConfig(**{field: value})
    assert err.value.field == field


def test_the_solve_deadline_is_none_by_default_and_0_as_a_parameter():
    assert PlannerConfig().solve_deadline is None
    param = {p.name: p for p in setting_params(PlannerConfig)}['solve_deadline']
    assert param.default == 0.0 and (param.low, param.high) == (0.0, 3600.0)
    assert 'unset: none; 0 for unset' in param.description
    values = {p.name: p.default for p in setting_params(PlannerConfig)}
    assert config_from_params(PlannerConfig, values).solve_deadline is None
    assert config_from_params(PlannerConfig, {**values, 'solve_deadline': 0.25}).solve_deadline \
        == 0.25
    assert planner_config({'solve_deadline': None}, 'campaign.planner').solve_deadline is None


@pytest.mark.parametrize('value, match', [
    (-1.0, r'expected a number in \(0, 3600\], got -1'), (0, r'got 0'),
    (3601, r'got 3601'), ('soon', 'finite number'), (True, 'got True'),
    (float('inf'), 'got inf')])
def test_a_bad_solve_deadline_names_the_field(value, match):
    with pytest.raises(ConfigError, match=match) as err:
        PlannerConfig(solve_deadline=value)
    assert err.value.field == 'solve_deadline'
    with pytest.raises(ConfigError) as err:
        planner_config({'solve_deadline': value}, 'campaign.planner')
    assert err.value.field == 'campaign.planner.solve_deadline'


@pytest.mark.parametrize('mode', list(RiskMode))
def test_options_parse_by_name_and_member(mode):
    assert PlannerConfig(risk_mode=mode.value.upper()).risk_mode is mode
    assert PlannerConfig(risk_mode=mode).to_dict()['risk_mode'] == mode.value
