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
Scenario files (YAML) -> validated :class:`~ccoc_ros.model.problem.Scenario`.

Configuration enters the package here only. Every field is checked; an error names the dotted
field and what is accepted. Unknown keys are errors. See ``config/scenarios/paper_gamma.yaml``
for a complete, commented example.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping, Sequence

from ccoc_ros.bounds import parse_bound
from ccoc_ros.errors import ConfigError, DimensionError
from ccoc_ros.model.dynamics import cwh_discrete, InputModel, Orbit
from ccoc_ros.model.problem import AcsOptions, Cost, InputSet, InputSetKind, Scenario
from ccoc_ros.model.random_model import (
    check_covariance, column_multipliers, covariance_model, Distribution)
from ccoc_ros.validation import finite_number, integer
import numpy as np
from scipy.optimize import linprog
import yaml

_TOP_KEYS = {'name', 'dynamics', 'horizon', 'initial_state', 'inputs', 'random_model',
             'process_noise', 'targets', 'alpha', 'bound', 'cost', 'acs', 'scenario_approach'}
_REQUIRED = ('dynamics', 'horizon', 'initial_state', 'inputs', 'random_model', 'targets')


def config_dir() -> Path:
    """
    Folder of the shipped configuration (``config/`` in the source tree or the install share).

    Works for a source checkout, ``pip install -e .`` (no data files installed) and installs that
    put the data files under ``<prefix>/share/ccoc_ros/config``.
    """
    candidates = [Path(__file__).resolve().parents[2] / 'config']   # <repo>/ccoc_ros/model/
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory('ccoc_ros')) / 'config')
    except Exception:  # not an ament install, or ament_index not importable
        pass
    import sys
    candidates.append(Path(sys.prefix) / 'share' / 'ccoc_ros' / 'config')
    for cand in candidates:
        if (cand / 'scenarios').is_dir():
            return cand
    return candidates[0]


def resolve_scenario_path(name: str | os.PathLike[str]) -> Path:
    """Resolve a path, or the name of a shipped scenario (``paper_gamma`` -> its file)."""
    path = Path(name)
    if path.is_file():
        return path
    shipped = config_dir() / 'scenarios' / f'{path.stem}.yaml'
    if path.suffix in ('', '.yaml', '.yml') and shipped.is_file() and not path.parent.name:
        return shipped
    raise ConfigError(
        'scenario',
        f'no scenario file {str(name)!r}; give a path or one of: ' +
        ', '.join(
            sorted(
                p.stem for p in (
                    config_dir() /
                    'scenarios').glob('*.yaml'))))


def load_scenario(source: str | os.PathLike[str] | Mapping[str, Any]) -> Scenario:
    """
    Load and validate a scenario.

    Parameters
    ----------
    source : path, shipped scenario name, or mapping
        YAML file, a name such as ``'paper_gamma'``, or the already-parsed mapping.

    Returns
    -------
    Scenario

    Raises
    ------
    ConfigError
        Naming the bad field.

    """
    if isinstance(source, Mapping):
        cfg = source
    else:
        path = resolve_scenario_path(source)
        try:
            cfg = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise ConfigError('scenario', f'{path}: not valid YAML: {exc}') from exc
    if not isinstance(cfg, Mapping):
        raise ConfigError('scenario', 'expected a mapping at the top level')
    return _build(cfg)


def _keys(cfg: Mapping[str, Any], allowed: set[str], where: str) -> None:
    unknown = sorted(set(cfg) - allowed)
    if unknown:
        raise ConfigError(f'{where}.{unknown[0]}' if where else str(unknown[0]),
                          f'unknown key; expected one of {", ".join(sorted(allowed))}')


def _mapping(value: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ConfigError(where, f'expected a mapping, got {value!r}')
    return value


def _array(value: Any, where: str, shape: tuple[int | None, ...]) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(where, f'expected numbers of shape {_shape_text(shape)}') from None
    if arr.ndim != len(shape) or any(s is not None and a != s for a, s in zip(arr.shape, shape)):
        raise DimensionError(where, f'expected shape {_shape_text(shape)}, got {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise ConfigError(where, 'entries must be finite numbers')
    return arr


def _shape_text(shape: tuple[int | None, ...]) -> str:
    parts = ['any' if s is None else str(s) for s in shape]
    return '(' + ', '.join(parts) + (',)' if len(parts) == 1 else ')')


def _per_step(value: Any, where: str, shape: tuple[int, ...], horizon: int) -> np.ndarray:
    """Read a single array (used for every step) or a list of one per step."""
    arr = np.array(value, dtype=object)
    if arr.ndim == len(shape) + 1 or (isinstance(value, list)
                                      and value and _depth(value) == len(shape) + 1):
        if len(value) != horizon:
            raise DimensionError(
                where, f'expected one entry per step ({horizon}), got {len(value)}')
        return np.stack([_array(v, f'{where}[{k}]', shape) for k, v in enumerate(value)])
    single = _array(value, where, shape)
    return np.repeat(single[None], horizon, axis=0)


def _depth(value: Any) -> int:
    depth = 0
    while isinstance(value, list) and value:
        depth += 1
        value = value[0]
    return depth


def _dynamics(cfg: Mapping[str, Any], horizon: int) -> tuple[np.ndarray, np.ndarray, float, str]:
    model = cfg.get('model', 'cwh')
    if model == 'cwh':
        _keys(cfg, {'model', 'mu', 'gravitational_constant', 'central_mass', 'radius', 'period',
                    'input'}, 'dynamics')
        if 'mu' in cfg:
            if 'gravitational_constant' in cfg or 'central_mass' in cfg:
                raise ConfigError('dynamics.mu', 'give either mu or gravitational_constant and '
                                  'central_mass, not both')
            mu = finite_number(cfg['mu'], 'dynamics.mu', low=0.0, strict_low=True)
        elif 'gravitational_constant' in cfg and 'central_mass' in cfg:
            mu = (
                finite_number(
                    cfg['gravitational_constant'],
                    'dynamics.gravitational_constant',
                    low=0.0,
                    strict_low=True) *
                finite_number(
                    cfg['central_mass'],
                    'dynamics.central_mass',
                    low=0.0,
                    strict_low=True))
        else:
            raise ConfigError(
                'dynamics.mu',
                'missing; give mu (m^3/s^2) or gravitational_constant '
                'and central_mass')
        if 'radius' not in cfg:
            raise ConfigError('dynamics.radius', 'missing; the orbital radius R0 in metres')
        radius = finite_number(cfg['radius'], 'dynamics.radius', low=0.0, strict_low=True)
        period = finite_number(cfg.get('period', 60.0), 'dynamics.period', low=0.0,
                               strict_low=True)
        try:
            input_model = InputModel(cfg.get('input', 'impulsive'))
        except ValueError:
            raise ConfigError(
                'dynamics.input',
                f'unknown input model {cfg.get("input")!r}; expected '
                'impulsive or zoh') from None
        a, b = cwh_discrete(Orbit(mu, radius).mean_motion, period, input_model)
        return (np.repeat(a[None], horizon, 0), np.repeat(b[None], horizon, 0), period,
                f'CWH, {input_model.value}')
    if model == 'linear':
        _keys(cfg, {'model', 'A', 'B', 'period'}, 'dynamics')
        for key in ('A', 'B'):
            if key not in cfg:
                raise ConfigError(f'dynamics.{key}', 'missing; a matrix or a list of one per step')
        a_first = np.array(cfg['A'][0] if _depth(cfg['A']) == 3 else cfg['A'], dtype=float)
        n = a_first.shape[0] if a_first.ndim == 2 else 0
        b_first = np.array(cfg['B'][0] if _depth(cfg['B']) == 3 else cfg['B'], dtype=float)
        if b_first.ndim != 2:
            raise DimensionError('dynamics.B', f'expected a matrix, got shape {b_first.shape}')
        a = _per_step(cfg['A'], 'dynamics.A', (n, n), horizon)
        b = _per_step(cfg['B'], 'dynamics.B', (n, b_first.shape[1]), horizon)
        period = finite_number(cfg.get('period', 1.0), 'dynamics.period', low=0.0, strict_low=True)
        return a, b, period, 'linear'
    raise ConfigError('dynamics.model', f'unknown model {model!r}; expected cwh or linear')


def _distributions(value: Any, where: str, m: int) -> list[Distribution]:
    if isinstance(value, Sequence) and not isinstance(value, (str, Mapping)):
        if len(value) != m:
            raise DimensionError(
                where, f'expected one distribution per input column ({m}), got {len(value)}')
        return [Distribution.from_config(v, f'{where}[{i}]') for i, v in enumerate(value)]
    dist = Distribution.from_config(value, where)
    return [dist] * m


def _random_model(cfg: Mapping[str, Any], nominal: np.ndarray):
    horizon, n, m = nominal.shape
    kind = cfg.get('type')
    if kind == 'column_multipliers':
        _keys(cfg, {'type', 'rows', 'distribution', 'per_step'}, 'random_model')
        rows = cfg.get('rows', list(range(n)))
        if not isinstance(
            rows,
            list) or not all(
            isinstance(
                r,
                int) and not isinstance(
                r,
                bool) for r in rows):
            raise ConfigError('random_model.rows', f'expected a list of row indices, got {rows!r}')
        if 'per_step' in cfg:
            steps = cfg['per_step']
            if not isinstance(steps, list) or len(steps) != horizon:
                raise DimensionError(
                    'random_model.per_step',
                    f'expected a list of {horizon} distributions')
            dists = [
                _distributions(
                    s,
                    f'random_model.per_step[{k}]',
                    m) for k,
                s in enumerate(steps)]
        elif 'distribution' in cfg:
            dists = [_distributions(cfg['distribution'], 'random_model.distribution', m)] * horizon
        else:
            raise ConfigError('random_model.distribution',
                              'missing; e.g. {family: gamma, a: 1000, scale: 0.001}')
        return column_multipliers(nominal, rows, dists)
    if kind == 'covariance':
        _keys(cfg, {'type', 'mean', 'covariance'}, 'random_model')
        mean = nominal if 'mean' not in cfg else _per_step(
            cfg['mean'], 'random_model.mean', (n, m), horizon)
        if 'covariance' not in cfg:
            raise ConfigError('random_model.covariance',
                              f'missing; the ({n * m}, {n * m}) covariance of vec(B(k))')
        cov = _per_step(cfg['covariance'], 'random_model.covariance', (n * m, n * m), horizon)
        return covariance_model(mean, cov)
    raise ConfigError(
        'random_model.type',
        f'unknown type {kind!r}; expected column_multipliers or covariance')


def _inputs(cfg: Mapping[str, Any], m: int) -> InputSet:
    _keys(cfg, {'box', 'norm'}, 'inputs')
    if len(cfg) != 1:
        raise ConfigError('inputs', 'expected exactly one of box or norm')
    if 'box' in cfg:
        box = _mapping(cfg['box'], 'inputs.box')
        _keys(box, {'lower', 'upper'}, 'inputs.box')
        for key in ('lower', 'upper'):
            if key not in box:
                raise ConfigError(f'inputs.box.{key}', f'missing; {m} numbers')
        lower = _array(box['lower'], 'inputs.box.lower', (m,))
        upper = _array(box['upper'], 'inputs.box.upper', (m,))
        if np.any(lower > upper):
            raise ConfigError('inputs.box', 'lower must not exceed upper')
        if np.any(lower > 0) or np.any(upper < 0):
            raise ConfigError('inputs.box', 'the box must contain zero input (coasting)')
        return InputSet(InputSetKind.BOX, lower, upper)
    norm = _mapping(cfg['norm'], 'inputs.norm')
    _keys(norm, {'bound', 'order'}, 'inputs.norm')
    if 'bound' not in norm:
        raise ConfigError('inputs.norm.bound', 'missing; the largest norm of u(k)')
    bound = finite_number(norm['bound'], 'inputs.norm.bound', low=0.0)
    order = norm.get('order', 2)
    orders = {1: 1.0, 2: 2.0, 'inf': np.inf}
    if order not in orders:
        raise ConfigError('inputs.norm.order', f'expected 1, 2 or inf, got {order!r}')
    return InputSet(InputSetKind.NORM, bound=bound, order=orders[order])


def _targets(value: Any, horizon: int,
             n: int) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    if not isinstance(value, list) or not value:
        raise ConfigError('targets', 'expected a non-empty list of {steps, G, h} or {steps, box}')
    g: list[list[np.ndarray]] = [[] for _ in range(horizon)]
    h: list[list[np.ndarray]] = [[] for _ in range(horizon)]
    for t, entry in enumerate(value):
        where = f'targets[{t}]'
        entry = _mapping(entry, where)
        _keys(entry, {'steps', 'G', 'h', 'box'}, where)
        steps = entry.get('steps')
        if not isinstance(steps, list) or not steps or not all(
                isinstance(s, int) and not isinstance(s, bool) and 1 <= s <= horizon
                for s in steps):
            raise ConfigError(f'{where}.steps',
                              f'expected a list of steps in 1..{horizon}, got {steps!r}')
        if 'box' in entry:
            if 'G' in entry or 'h' in entry:
                raise ConfigError(where, 'give either box or G and h, not both')
            box = _mapping(entry['box'], f'{where}.box')
            _keys(box, {'lower', 'upper'}, f'{where}.box')
            lower = _array(box.get('lower'), f'{where}.box.lower', (n,))
            upper = _array(box.get('upper'), f'{where}.box.upper', (n,))
            if np.any(lower > upper):
                i = int(np.argmax(lower > upper))
                raise ConfigError(f'{where}.box', f'empty target set: lower[{i}] > upper[{i}]')
            gk = np.kron(np.eye(n), np.array([[1.0], [-1.0]]))
            hk = np.ravel(np.column_stack([upper, -lower]))
        else:
            if 'G' not in entry or 'h' not in entry:
                raise ConfigError(where, 'expected G and h (or box)')
            gk = _array(entry['G'], f'{where}.G', (None, n))
            hk = _array(entry['h'], f'{where}.h', (gk.shape[0],))
            if gk.shape[0] == 0:
                raise ConfigError(f'{where}.G', 'has no rows')
            if np.any(np.all(gk == 0, axis=1)):
                raise ConfigError(f'{where}.G', 'a row is all zeros')
        for s in steps:
            g[s - 1].append(gk)
            h[s - 1].append(hk)
    g_out, h_out = [], []
    for k in range(horizon):
        gk = np.concatenate(g[k]) if g[k] else np.zeros((0, n))
        hk = np.concatenate(h[k]) if h[k] else np.zeros(0)
        if gk.shape[0]:
            res = linprog(np.zeros(n), A_ub=gk, b_ub=hk, bounds=[(None, None)] * n, method='highs')
            if res.status == 2:
                raise ConfigError(
                    'targets',
                    f'empty target set at step {k + 1}: no state satisfies all '
                    'its half-spaces')
        g_out.append(gk)
        h_out.append(hk)
    return tuple(g_out), tuple(h_out)


def _build(cfg: Mapping[str, Any]) -> Scenario:
    _keys(cfg, _TOP_KEYS, '')
    for key in _REQUIRED:
        if key not in cfg:
            raise ConfigError(key, 'missing (required)')
    horizon = integer(cfg['horizon'], 'horizon', low=1)
    a, b_nominal, period, _ = _dynamics(_mapping(cfg['dynamics'], 'dynamics'), horizon)
    n, m = b_nominal.shape[1], b_nominal.shape[2]
    x0 = _array(cfg['initial_state'], 'initial_state', (n,))
    model = _random_model(_mapping(cfg['random_model'], 'random_model'), b_nominal)
    inputs = _inputs(_mapping(cfg['inputs'], 'inputs'), m)
    g, h = _targets(cfg['targets'], horizon, n)
    noise = None
    if 'process_noise' in cfg:
        pn = _mapping(cfg['process_noise'], 'process_noise')
        _keys(pn, {'covariance'}, 'process_noise')
        noise = _per_step(pn.get('covariance'), 'process_noise.covariance', (n, n), horizon)
        check_covariance(noise, 'process_noise.covariance')
    bound = parse_bound(cfg.get('bound', 'vp'))
    alpha = finite_number(cfg.get('alpha', 0.15), 'alpha', low=0.0, strict_low=True, high=1.0)
    try:
        cost = Cost(cfg.get('cost', 'quadratic'))
    except ValueError:
        raise ConfigError('cost', f'unknown cost {cfg.get("cost")!r}; expected one of '
                          + ', '.join(c.value for c in Cost)) from None
    acs_cfg = _mapping(cfg.get('acs', {}), 'acs')
    _keys(acs_cfg, {'tolerance', 'max_iterations', 'cost_tolerance'}, 'acs')
    acs = AcsOptions(
        tolerance=finite_number(acs_cfg.get('tolerance', 1e-6), 'acs.tolerance', low=0.0,
                                strict_low=True),
        max_iterations=integer(acs_cfg.get('max_iterations', 100), 'acs.max_iterations', low=1),
        cost_tolerance=finite_number(acs_cfg.get('cost_tolerance', 1e-3), 'acs.cost_tolerance',
                                     low=0.0))
    sa = _mapping(cfg.get('scenario_approach', {}), 'scenario_approach')
    _keys(sa, {'delta'}, 'scenario_approach')
    delta = finite_number(
        sa.get(
            'delta',
            1e-8),
        'scenario_approach.delta',
        low=0.0,
        strict_low=True,
        high=1.0)
    name = cfg.get('name', 'scenario')
    if not isinstance(name, str) or not name:
        raise ConfigError('name', f'expected a non-empty string, got {name!r}')
    return Scenario(name=name, a=a, model=model, x0=x0, inputs=inputs, g=g, h=h, alpha=alpha,
                    bound=bound, cost=cost, noise_cov=noise, acs=acs, delta=delta, period=period)
