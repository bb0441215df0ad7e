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
A campaign's dispersion of initial states: ``campaign.dispersion`` read and checked.

The widths are held to the planner's state envelope
(:class:`~ccoc_ros.closed_loop.admission.StateEnvelope`), and so is every
``sweep.dispersion_scale`` of them; errors name the field.
"""

from __future__ import annotations

from typing import Any

from ccoc_ros.closed_loop.admission import StateEnvelope
from ccoc_ros.closed_loop.dispersion import Dispersion
from ccoc_ros.errors import ConfigError
from ccoc_ros.model.problem import Scenario
from ccoc_ros.validation import finite_number, keyed_mapping, kind_of
import numpy as np


def _envelope_widths(scenario: Scenario) -> tuple[np.ndarray, StateEnvelope]:
    """Largest width per state component: the planner's state envelope (m, then m/s)."""
    envelope = StateEnvelope.of(scenario)
    half = scenario.n // 2
    bound = np.full(scenario.n, envelope.max_speed)
    bound[:half] = envelope.max_position
    return bound, envelope


def parse_dispersion(value: Any, scenario: Scenario) -> Dispersion | None:
    """
    Read ``campaign.dispersion``: the initial state's law, within the planner's envelope.

    Raises
    ------
    ConfigError
        Naming the field: an unknown key or law, a width missing, of the wrong size, or
        beyond the planner's state envelope.

    """
    if value is None:
        return None
    n = scenario.n
    cfg = keyed_mapping(value, 'campaign.dispersion', ('initial_state',))
    if 'initial_state' not in cfg:
        raise ConfigError('campaign.dispersion.initial_state', 'missing')
    where = 'campaign.dispersion.initial_state'
    state = keyed_mapping(cfg['initial_state'], where, ('distribution', 'half_width', 'std'))
    kind = state.get('distribution')
    width_key = {'uniform': 'half_width', 'normal': 'std'}.get(kind if isinstance(kind, str)
                                                               else '')
    if width_key is None or not isinstance(kind, str):
        raise ConfigError(f'{where}.distribution', f'expected uniform or normal, got '
                          f'{kind_of(kind)}')
    other = 'std' if width_key == 'half_width' else 'half_width'
    if other in state:
        raise ConfigError(f'{where}.{other}', f'a {kind} dispersion takes {width_key}, not '
                          f'{other}')
    if width_key not in state:
        raise ConfigError(f'{where}.{width_key}', f'missing: {n} values, one per state '
                          'component (m, m/s)')
    width = state[width_key]
    if not isinstance(width, (list, tuple)):
        raise ConfigError(f'{where}.{width_key}', f'expected a list of {n} numbers, got '
                          f'{kind_of(width)}')
    if len(width) != n:
        raise ConfigError(f'{where}.{width_key}', f'expected {n} values (one per state '
                          f'component), got {len(width)}')
    bound, _ = _envelope_widths(scenario)
    for i, w in enumerate(width):
        number = finite_number(w, f'{where}.{width_key}[{i}]', low=0.0)
        if number > bound[i]:
            unit = 'm' if i < n // 2 else 'm/s'
            raise ConfigError(f'{where}.{width_key}[{i}]', f'expected at most {bound[i]:.6g} '
                              f"{unit} (the planner's state envelope of {scenario.name}), got "
                              f'{number:g}')
    return Dispersion(kind, width)


def check_scales(scales: tuple[Any, ...], dispersion: Dispersion, scenario: Scenario) -> None:
    """Refuse a ``dispersion_scale`` that takes a width beyond the state envelope."""
    bound, _ = _envelope_widths(scenario)
    largest = float(np.max(dispersion.width / bound))      # <= 1: checked by parse_dispersion
    for j, scale in enumerate(scales):
        if float(scale) * largest > 1.0:
            i = int(np.argmax(dispersion.width / bound))
            unit = 'm' if i < scenario.n // 2 else 'm/s'
            raise ConfigError(f'campaign.sweep.dispersion_scale[{j}]', f'expected at most '
                              f'{1.0 / largest:.6g}: {float(scale):g} x the widths puts '
                              f"component {i} beyond the planner's state envelope of "
                              f'{scenario.name} ({bound[i]:.6g} {unit})')
