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

"""Scenario files: the paper's data exactly, and every bad field named."""

import copy

from ccoc_ros import load_scenario
from ccoc_ros.bounds import get_bound
from ccoc_ros.errors import BoundError, ConfigError, DimensionError
from ccoc_ros.model.problem import Cost, InputSetKind
from ccoc_ros.tools.paper import paper_config
import numpy as np
import pytest


def test_paper_gamma_is_the_spec(gamma):
    assert gamma.horizon == 5 and gamma.n == 6 and gamma.m == 3
    assert gamma.num_halfspaces == 32 and gamma.alpha == 0.15 and gamma.bound is get_bound('vp')
    np.testing.assert_allclose(gamma.x0, [11, -4, 6, 0, 0, 0])
    c = 2.0  # the tables' cone coefficient (the text misprints 1)
    cone = np.array([[-1, 0, c, 0, 0, 0], [-1, c, 0, 0, 0, 0], [-1, 0, -c, 0, 0, 0],
                     [-1, -c, 0, 0, 0, 0], [1, 0, 0, 0, 0, 0]])
    for k in range(4):
        np.testing.assert_array_equal(gamma.g[k], cone)
        np.testing.assert_array_equal(gamma.h[k], [0, 0, 0, 0, 10])
    np.testing.assert_array_equal(gamma.g[4], np.kron(np.eye(6), [[1], [-1]]))
    np.testing.assert_array_equal(gamma.h[4], [2, 0] + [0.5] * 4 + [0.1] * 6)
    np.testing.assert_allclose(gamma.model.mean[0], 1.0)
    np.testing.assert_allclose(np.diag(gamma.model.cov[0]), 1e-3)
    # Only position rows are random in the gamma case.
    assert np.all(gamma.model.basis[:, :, 3:, :] == 0) and np.any(gamma.model.offset[:, 3:] != 0)
    assert gamma.inputs.kind is InputSetKind.BOX and gamma.cost is Cost.QUADRATIC
    assert gamma.acs.tolerance == 1e-5


def test_paper_beta_is_the_spec(beta):
    np.testing.assert_allclose(beta.model.mean[0], 0.95)
    np.testing.assert_allclose(np.diag(beta.model.cov[0]), 2.95031e-4, rtol=1e-5)
    assert np.all(beta.model.offset == 0)
    assert beta.acs.tolerance == 1e-6


def cfg_with(**changes):
    cfg = copy.deepcopy(paper_config('gamma'))
    for path, value in changes.items():
        node = cfg
        keys = path.split('__')
        for key in keys[:-1]:
            node = node[int(key)] if isinstance(node, list) else node[key]
        if value is KeyError:
            del node[keys[-1]]
        else:
            node[keys[-1]] = value
    return cfg


@pytest.mark.parametrize('changes,error,match', [
    ({'alpha': 1.0}, BoundError, r'alpha: vp bound needs 0 < alpha < 1, got 1'),
    ({'alpha': 'lots'}, ConfigError, r'alpha: expected a finite number'),
    ({'horizon': 0}, ConfigError, r'horizon: expected an integer >= 1'),
    ({'horizon': True}, ConfigError, r'horizon'),
    ({'initial_state': [1, 2, 3]}, DimensionError, r'initial_state: expected shape \(6,\)'),
    ({'initial_state': [1, 2, 3, 4, 5, float('nan')]},
     ConfigError, r'initial_state: entries must be finite'),
    ({'random_model__distribution__family': 'weibull_xx'},
     ConfigError, r'random_model.distribution.family'),
    ({'random_model__distribution': {'family': 't', 'df': 1.5}}, ConfigError, r'variance'),
    ({'random_model__type': 'magic'}, ConfigError, r'random_model.type: unknown type'),
    ({'random_model__rows': [0, 9]}, ConfigError, r'random_model.rows'),
    ({'random_model__distribution': [{'family': 'norm'}]},
     DimensionError, r'one distribution per input'),
    ({'targets__1__box__lower': [3, -0.5, -0.5, -0.1, -0.1, -0.1]},
     ConfigError, r'empty target set'),
    ({'targets__0__G': [[1, 0, 0, 0, 0]]}, DimensionError, r'targets\[0\].G'),
    ({'targets__0__h': [0, 0, 0]}, DimensionError, r'targets\[0\].h'),
    ({'targets__0__steps': [0, 1]}, ConfigError, r'targets\[0\].steps'),
    ({'targets': []}, ConfigError, r'targets: expected a non-empty list'),
    ({'inputs__box__lower': [-0.1, -0.1]}, DimensionError, r'inputs.box.lower'),
    ({'inputs__box__lower': [0.2, -0.1, -0.1]}, ConfigError, r'inputs.box'),
    ({'dynamics__radius': -1}, ConfigError, r'dynamics.radius'),
    ({'dynamics__input': 'warp'}, ConfigError, r'dynamics.input: unknown input model'),
    ({'dynamics__model': 'orbit'}, ConfigError, r'dynamics.model'),
    ({'cost': 'cheap'}, ConfigError, r'cost: unknown cost .* quadratic, fuel_l1, fuel_l2'),
    ({'bound': 'markov'}, ConfigError, r'bound: unknown bound'),
    ({'acs__tolerance': -1}, ConfigError, r'acs.tolerance'),
    ({'colour': 'red'}, ConfigError, r'colour: unknown key'),
    ({'dynamics__spin': 1}, ConfigError, r'dynamics.spin: unknown key'),
    ({'random_model': KeyError}, ConfigError, r'random_model: missing'),
])
def test_validation_names_the_field(changes, error, match):
    with pytest.raises(error, match=match):
        load_scenario(cfg_with(**changes))


def test_targets_triggering_a_contradiction_across_entries_are_empty():
    cfg = cfg_with()
    cfg['targets'].append({'steps': [2], 'G': [[-1, 0, 0, 0, 0, 0]],
                          'h': [-20]})  # x >= 20 and x <= 10
    with pytest.raises(ConfigError, match='empty target set at step 2'):
        load_scenario(cfg)


def test_options_beyond_the_paper():
    cfg = cfg_with(cost='fuel_l2', inputs={'norm': {'bound': 0.12, 'order': 2}},
                   dynamics__input='zoh', bound='cantelli')
    cfg['random_model'] = {'type': 'column_multipliers', 'rows': [0, 1, 2],
                           'per_step': [[{'family': 'gamma', 'a': 1000, 'scale': 1e-3},
                                         {'family': 'normal', 'loc': 1, 'scale': 0.03},
                                         {'family': 'uniform', 'loc': 0.95, 'scale': 0.1}]] * 5}
    sc = load_scenario(cfg)
    assert sc.cost is Cost.FUEL_L2 and sc.inputs.kind is InputSetKind.NORM
    assert sc.bound is get_bound('cantelli') and not sc.model.gaussian
    np.testing.assert_allclose(sc.model.mean[0], [1.0, 1.0, 1.0])
    with pytest.raises(ConfigError, match='no box bounds'):
        sc.inputs.box()


def test_box_bounds_of_a_box_input_set(gamma):
    lower, upper = gamma.inputs.box()
    assert lower.shape == upper.shape == (gamma.m,) and np.all(lower < upper)


def test_yaml_exponent_without_sign_is_a_number(tmp_path):
    text = (tmp_path / 's.yaml')
    import yaml
    cfg = paper_config('gamma')
    text.write_text(yaml.safe_dump(cfg).replace('5.9472e+24', '5.9472e24'))
    assert load_scenario(text).horizon == 5


def test_unknown_file_lists_the_shipped_scenarios():
    with pytest.raises(ConfigError, match='paper_beta, paper_gamma'):
        load_scenario('does_not_exist')


def test_tail_shifts_targets_and_model(gamma):
    tail = gamma.tail(2, alpha=0.1)
    assert tail.horizon == 3 and tail.step_offset == 2 and tail.alpha == 0.1
    np.testing.assert_array_equal(tail.g[-1], gamma.g[-1])
    assert tail.num_halfspaces == 5 + 5 + 12
