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

Configuration enters the package here only. Files are read by
:func:`ccoc_ros.yaml_reader.load_yaml_file` (size, encoding, nesting, aliases, syntax: one line
``file:line:column: what``). Every field is checked, with YAML's own types (a number is never a
quoted string); an error names the dotted field and what is accepted. Unknown keys are errors.
Before anything proportional to the horizon is allocated, the size of the moment maps is
estimated against :attr:`~ccoc_ros.validation.Limits.memory_bytes`. See
``config/scenarios/paper_gamma.yaml`` for a complete, commented example.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

from ccoc_ros.bounds import parse_bound
from ccoc_ros.errors import ConfigError, DimensionError
from ccoc_ros.model.dynamics import cwh_discrete, growth, InputModel, Orbit
from ccoc_ros.model.moments import estimated_bytes, MAGNITUDE_LIMIT
from ccoc_ros.model.problem import AcsOptions, Cost, InputSet, InputSetKind, Scenario
from ccoc_ros.model.random_model import (
    check_covariance, column_multipliers, covariance_model, Distribution)
from ccoc_ros.validation import (
    finite_number, integer, kind_of, LIMIT_VARIABLES, Limits, mapping)
from ccoc_ros.yaml_reader import load_yaml_file
import numpy as np
from scipy.optimize import linprog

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
    try:
        path = Path(name)
        if path.is_file():
            return path
        shipped = config_dir() / 'scenarios' / f'{path.stem}.yaml'
        if path.suffix in ('', '.yaml', '.yml') and shipped.is_file() and not path.parent.name:
            return shipped
        known = ', '.join(sorted(p.stem for p in (config_dir() / 'scenarios').glob('*.yaml')))
    except (OSError, ValueError, TypeError) as exc:   # a name too long, a NUL byte, not a path
        raise ConfigError('scenario', f'no scenario file {str(name)[:200]!r}: {exc}') from None
    raise ConfigError('scenario', f'no scenario file {str(name)[:200]!r}; give a path or one of: '
                      f'{known}')


def load_scenario(source: str | os.PathLike[str] | Mapping[str, Any], *,
                  limits: Limits | None = None) -> Scenario:
    """
    Load and validate a scenario.

    Parameters
    ----------
    source : path, shipped scenario name, or mapping
        YAML file, a name such as ``'paper_gamma'``, or the already-parsed mapping.
    limits : Limits, optional
        File and memory limits (default: :meth:`Limits.from_env`).

    Returns
    -------
    Scenario

    Raises
    ------
    ConfigError
        Naming the bad field (or ``file:line:column`` for a file that is not valid YAML).

    """
    limits = Limits.from_env() if limits is None else limits
    if isinstance(source, Mapping):
        cfg: Any = source
    else:
        cfg = load_yaml_file(resolve_scenario_path(source), limits=limits)
    if not isinstance(cfg, Mapping):
        raise ConfigError('scenario', 'expected a mapping at the top level, got '
                          f'{kind_of(cfg)}')
    return _build(cfg, limits)


def _keys(cfg: Mapping[str, Any], allowed: set[str], where: str) -> None:
    for key in cfg:
        if not isinstance(key, str):
            raise ConfigError(f'{where}.{key}' if where else str(key),
                              f'a key must be a name (a string), got {kind_of(key)}')
    unknown = sorted(set(cfg) - allowed)
    if unknown:
        raise ConfigError(f'{where}.{unknown[0]}' if where else str(unknown[0]),
                          f'unknown key; expected one of {", ".join(sorted(allowed))}')


def _name(value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise ConfigError(where, f'expected a name, got {kind_of(value)}')
    return value


def _is_list(value: Any) -> bool:
    return isinstance(value, (list, tuple)) or (isinstance(value, np.ndarray) and value.ndim > 0)


def _array(value: Any, where: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """
    Read numbers of a given shape (``None``: any length): YAML numbers only, all finite.

    The value is walked along the expected shape, so a wrong length is refused before anything
    is expanded (an alias bomb costs nothing here).
    """
    if isinstance(value, np.ndarray) and value.dtype.kind in 'iuf':
        if value.ndim != len(shape) or any(s is not None and a != s
                                           for a, s in zip(value.shape, shape)):
            raise DimensionError(where, f'expected shape {_shape_text(shape)}, got '
                                 f'{value.shape}')
        arr = value.astype(float)
    else:
        _walk(value, where, shape, 0, '', value)
        arr = np.array(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ConfigError(where, 'entries must be finite numbers')
    return arr


def _walk(value: Any, where: str, shape: tuple[int | None, ...], level: int, index: str,
          whole: Any) -> None:
    if level == len(shape):
        if isinstance(value, (bool, np.bool_)) or not isinstance(
                value, (int, float, np.integer, np.floating)):
            if _is_list(value) or isinstance(value, Mapping):
                raise DimensionError(where, f'expected shape {_shape_text(shape)}, got '
                                     f'{_shape_of(whole)}')
            raise ConfigError(where + index, f'expected a number, got {kind_of(value)}')
        try:
            float(value)
        except OverflowError:
            raise ConfigError(where + index, f'{value} is beyond the floating-point '
                              'range') from None
        return
    size = shape[level]
    if not _is_list(value) or (size is not None and len(value) != size):
        raise DimensionError(where, f'expected shape {_shape_text(shape)}, got '
                             f'{_shape_of(whole)}')
    for i, item in enumerate(value):
        _walk(item, where, shape, level + 1, f'{index}[{i}]', whole)


def _shape_of(value: Any, levels: int = 10) -> str:
    """Shape of nested lists along their first entries (a scalar: ``()``)."""
    if isinstance(value, np.ndarray):
        return str(value.shape)
    dims: list[int] = []
    while _is_list(value) and len(dims) < levels:
        dims.append(len(value))
        if not len(value):
            break
        value = value[0]
    if not dims and not isinstance(value, (int, float)):
        return kind_of(value)
    return '(' + ', '.join(map(str, dims)) + (',)' if len(dims) == 1 else ')')


def _shape_text(shape: tuple[int | None, ...]) -> str:
    parts = ['any' if s is None else str(s) for s in shape]
    return '(' + ', '.join(parts) + (',)' if len(parts) == 1 else ')')


def _per_step(value: Any, where: str, shape: tuple[int, ...], horizon: int) -> np.ndarray:
    """Read a single array (used for every step) or a list of one per step."""
    if _depth(value) == len(shape) + 1:
        if len(value) != horizon:
            raise DimensionError(
                where, f'expected one entry per step ({horizon}), got {len(value)}')
        return np.stack([_array(v, f'{where}[{k}]', shape) for k, v in enumerate(value)])
    single = _array(value, where, shape)
    return np.repeat(single[None], horizon, axis=0)


def _depth(value: Any) -> int:
    """Nesting of lists along their first entries."""
    if isinstance(value, np.ndarray):
        return value.ndim
    depth = 0
    while _is_list(value) and len(value) and depth < 10:
        depth += 1
        value = value[0]
    return depth


def _check_size(limits: Limits, horizon: int, n: int, m: int, p: int, halfspaces: int,
                where: str) -> None:
    """Refuse dimensions whose moment maps would not fit :attr:`Limits.memory_bytes`."""
    need = estimated_bytes(horizon, n, m, p, halfspaces)
    if need > limits.memory_bytes:
        sizes = (f'n={n} and m={m} need at least' if where == 'horizon' else
                 f'n={n}, m={m}, p={p} and {halfspaces} half-spaces need about')
        raise ConfigError(where, f'{horizon} steps with {sizes} {_gib(need)} for the moment '
                          f'maps, over the limit of {_gib(limits.memory_bytes)} '
                          f'({LIMIT_VARIABLES["memory_bytes"]} changes it)')


def _gib(size: int) -> str:
    return f'{size / 2 ** 30:.3g} GiB'


#: The chief-orbit keys of a ``cwh`` scenario that only a plant other than the model flies.
_ORBIT_KEYS = ('eccentricity', 'inclination', 'j2', 'equatorial_radius')


def _dynamics(cfg: Mapping[str, Any], horizon: int,
              limits: Limits) -> tuple[np.ndarray, np.ndarray, float, Orbit | None,
                                       InputModel | None]:
    model = cfg.get('model', 'cwh')
    if model == 'cwh':
        _keys(cfg, {'model', 'mu', 'gravitational_constant', 'central_mass', 'radius', 'period',
                    'input', *_ORBIT_KEYS}, 'dynamics')
        if 'mu' in cfg:
            if 'gravitational_constant' in cfg or 'central_mass' in cfg:
                raise ConfigError('dynamics.mu', 'give either mu or gravitational_constant and '
                                  'central_mass, not both')
            mu = finite_number(cfg['mu'], 'dynamics.mu', low=0.0, strict_low=True)
        elif 'gravitational_constant' in cfg and 'central_mass' in cfg:
            mu = (finite_number(cfg['gravitational_constant'], 'dynamics.gravitational_constant',
                                low=0.0, strict_low=True)
                  * finite_number(cfg['central_mass'], 'dynamics.central_mass', low=0.0,
                                  strict_low=True))
            if not (np.isfinite(mu) and mu > 0):
                raise ConfigError('dynamics.central_mass', f'gravitational_constant * '
                                  f'central_mass = {mu:g}: out of the floating-point range')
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
        except (ValueError, TypeError):
            raise ConfigError(
                'dynamics.input',
                f'unknown input model {cfg.get("input")!r}; expected '
                'impulsive or zoh') from None
        orbit = Orbit(mu, radius, **{key: finite_number(cfg.get(key, 0.0), f'dynamics.{key}')
                                     for key in _ORBIT_KEYS})
        a, b = cwh_discrete(orbit.mean_motion, period, input_model)
        _check_size(limits, horizon, 6, 3, 1, 1, 'horizon')
        return (np.repeat(a[None], horizon, 0), np.repeat(b[None], horizon, 0), period, orbit,
                input_model)
    if model == 'linear':
        _keys(cfg, {'model', 'A', 'B', 'period'}, 'dynamics')
        for key in ('A', 'B'):
            if key not in cfg:
                raise ConfigError(f'dynamics.{key}', 'missing; a matrix or a list of one per step')
        firsts = [cfg[key][0] if _depth(cfg[key]) == 3 else cfg[key] for key in ('A', 'B')]
        a_first = _array(firsts[0], 'dynamics.A', (None, None))
        n = a_first.shape[0]
        if n == 0 or a_first.shape != (n, n):
            raise DimensionError('dynamics.A', f'expected a square matrix, got shape '
                                 f'{a_first.shape}')
        b_first = _array(firsts[1], 'dynamics.B', (n, None))
        m = b_first.shape[1]
        if m == 0:
            raise DimensionError('dynamics.B', 'has no columns (no input)')
        period = finite_number(cfg.get('period', 1.0), 'dynamics.period', low=0.0, strict_low=True)
        _check_size(limits, horizon, n, m, 1, 1, 'horizon')
        a = _per_step(cfg['A'], 'dynamics.A', (n, n), horizon)
        b = _per_step(cfg['B'], 'dynamics.B', (n, m), horizon)
        return a, b, period, None, None
    raise ConfigError('dynamics.model', f'unknown model {model!r}; expected cwh or linear')


def _check_growth(a: np.ndarray, b: np.ndarray) -> None:
    """Refuse dynamics whose transition products leave the range the moments can square."""
    size = max(float(np.max(np.abs(b))) if b.size else 0.0, 1.0)
    largest = growth(a, MAGNITUDE_LIMIT / size)
    if not largest * size <= MAGNITUDE_LIMIT:
        raise ConfigError('dynamics', f'the state-transition products Phi(k, 0) B reach '
                          f'{largest * size:g} within the horizon (limit {MAGNITUDE_LIMIT:g}): '
                          'the dynamics blow up; shorten the period or the horizon, or change '
                          'the units')


def _distributions(value: Any, where: str, m: int,
                   cache: dict[Any, Distribution]) -> list[Distribution]:
    if _is_list(value):
        if len(value) != m:
            raise DimensionError(
                where, f'expected one distribution per input column ({m}), got {len(value)}')
        return [_distribution(v, f'{where}[{i}]', cache) for i, v in enumerate(value)]
    dist = _distribution(value, where, cache)
    return [dist] * m


def _distribution(value: Any, where: str, cache: dict[Any, Distribution]) -> Distribution:
    """Validate one distribution, once per distinct entry (per_step repeats them)."""
    if not isinstance(value, Mapping):
        return Distribution.from_config(value, where)
    key = tuple(sorted((repr(k), type(v).__name__, repr(v)) for k, v in value.items()))
    if key not in cache:
        cache[key] = Distribution.from_config(value, where)
    return cache[key]


def _model_dims(cfg: Mapping[str, Any], n: int, m: int) -> int:
    """Random coordinates p of the model (1 for a type that is refused later)."""
    kind = cfg.get('type')
    return m if kind == 'column_multipliers' else n * m if kind == 'covariance' else 1


def _random_model(cfg: Mapping[str, Any], nominal: np.ndarray):
    horizon, n, m = nominal.shape
    kind = cfg.get('type')
    if kind == 'column_multipliers':
        _keys(cfg, {'type', 'rows', 'distribution', 'per_step'}, 'random_model')
        rows = cfg.get('rows', list(range(n)))
        if not isinstance(rows, list) or not all(
                isinstance(r, int) and not isinstance(r, bool) for r in rows):
            raise ConfigError('random_model.rows', f'expected a list of row indices, got '
                              f'{kind_of(rows)}')
        cache: dict[Any, Distribution] = {}
        if 'per_step' in cfg:
            steps = cfg['per_step']
            if not isinstance(steps, list) or len(steps) != horizon:
                raise DimensionError(
                    'random_model.per_step',
                    f'expected a list of {horizon} distributions')
            dists = [_distributions(s, f'random_model.per_step[{k}]', m, cache)
                     for k, s in enumerate(steps)]
        elif 'distribution' in cfg:
            dists = [_distributions(cfg['distribution'], 'random_model.distribution', m,
                                    cache)] * horizon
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
        box = mapping(cfg['box'], 'inputs.box')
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
    norm = mapping(cfg['norm'], 'inputs.norm')
    _keys(norm, {'bound', 'order'}, 'inputs.norm')
    if 'bound' not in norm:
        raise ConfigError('inputs.norm.bound', 'missing; the largest norm of u(k)')
    bound = finite_number(norm['bound'], 'inputs.norm.bound', low=0.0)
    order = norm.get('order', 2)
    orders = {1: 1.0, 2: 2.0, 'inf': np.inf}
    if isinstance(order, bool) or not isinstance(order, (int, str)) or order not in orders:
        raise ConfigError('inputs.norm.order', f'expected 1, 2 or inf, got {kind_of(order)}')
    return InputSet(InputSetKind.NORM, bound=bound, order=orders[order])


def _target_entries(value: Any, horizon: int,
                    n: int) -> list[tuple[list[int], np.ndarray, np.ndarray]]:
    """Read the target entries: (steps, G, h) each, without the emptiness check."""
    if not isinstance(value, list) or not value:
        raise ConfigError('targets', 'expected a non-empty list of {steps, G, h} or {steps, box}')
    entries = []
    for t, entry in enumerate(value):
        where = f'targets[{t}]'
        entry = mapping(entry, where)
        _keys(entry, {'steps', 'G', 'h', 'box'}, where)
        steps = entry.get('steps')
        if not isinstance(steps, list) or not steps or not all(
                isinstance(s, int) and not isinstance(s, bool) and 1 <= s <= horizon
                for s in steps):
            got = repr(steps) if isinstance(steps, list) and len(steps) <= 20 else kind_of(steps)
            raise ConfigError(f'{where}.steps',
                              f'expected a list of steps in 1..{horizon}, got {got}')
        if 'box' in entry:
            if 'G' in entry or 'h' in entry:
                raise ConfigError(where, 'give either box or G and h, not both')
            box = mapping(entry['box'], f'{where}.box')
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
        entries.append((steps, gk, hk))
    return entries


def _targets(entries: list[tuple[list[int], np.ndarray, np.ndarray]], horizon: int,
             n: int) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """Stack the entries per step; refuse a step whose polytope is empty (one LP per kind)."""
    members: list[list[int]] = [[] for _ in range(horizon)]
    for t, (steps, _, _) in enumerate(entries):
        for s in steps:
            members[s - 1].append(t)
    empty_n, empty_h = np.zeros((0, n)), np.zeros(0)
    stacked: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
    g_out, h_out = [], []
    for k in range(horizon):
        key = tuple(members[k])
        if key not in stacked:
            if not key:
                stacked[key] = empty_n, empty_h
            else:
                gk = np.concatenate([entries[t][1] for t in key])
                hk = np.concatenate([entries[t][2] for t in key])
                res = linprog(np.zeros(n), A_ub=gk, b_ub=hk, bounds=[(None, None)] * n,
                              method='highs')
                if res.status == 2:
                    raise ConfigError(
                        'targets',
                        f'empty target set at step {k + 1}: no state satisfies all '
                        'its half-spaces')
                stacked[key] = gk, hk
        g_out.append(stacked[key][0])
        h_out.append(stacked[key][1])
    return tuple(g_out), tuple(h_out)


def _build(cfg: Mapping[str, Any], limits: Limits) -> Scenario:
    _keys(cfg, _TOP_KEYS, '')
    for key in _REQUIRED:
        if key not in cfg:
            raise ConfigError(key, 'missing (required)')
    horizon = integer(cfg['horizon'], 'horizon', low=1)
    random_cfg = mapping(cfg['random_model'], 'random_model')
    a, b_nominal, period, orbit, input_model = _dynamics(mapping(cfg['dynamics'], 'dynamics'),
                                                         horizon, limits)
    n, m = b_nominal.shape[1], b_nominal.shape[2]
    x0 = _array(cfg['initial_state'], 'initial_state', (n,))
    entries = _target_entries(cfg['targets'], horizon, n)
    halfspaces = sum(len(steps) * g.shape[0] for steps, g, _ in entries)
    _check_size(limits, horizon, n, m, _model_dims(random_cfg, n, m), halfspaces, 'scenario')
    _check_growth(a, b_nominal)
    model = _random_model(random_cfg, b_nominal)
    inputs = _inputs(mapping(cfg['inputs'], 'inputs'), m)
    g, h = _targets(entries, horizon, n)
    noise = None
    if 'process_noise' in cfg:
        pn = mapping(cfg['process_noise'], 'process_noise')
        _keys(pn, {'covariance'}, 'process_noise')
        noise = _per_step(pn.get('covariance'), 'process_noise.covariance', (n, n), horizon)
        check_covariance(noise, 'process_noise.covariance')
    bound = parse_bound(_name(cfg.get('bound', 'vp'), 'bound'), tail_only=True)
    alpha = finite_number(cfg.get('alpha', 0.15), 'alpha', low=0.0, strict_low=True, high=1.0)
    try:
        cost = Cost(_name(cfg.get('cost', 'quadratic'), 'cost'))
    except ValueError:
        raise ConfigError('cost', f'unknown cost {cfg.get("cost")!r}; expected one of '
                          + ', '.join(c.value for c in Cost)) from None
    acs_cfg = mapping(cfg.get('acs', {}), 'acs')
    _keys(acs_cfg, {'tolerance', 'max_iterations', 'cost_tolerance'}, 'acs')
    acs = AcsOptions(
        tolerance=finite_number(acs_cfg.get('tolerance', 1e-6), 'acs.tolerance', low=0.0,
                                strict_low=True),
        max_iterations=integer(acs_cfg.get('max_iterations', 100), 'acs.max_iterations', low=1),
        cost_tolerance=finite_number(acs_cfg.get('cost_tolerance', 1e-3), 'acs.cost_tolerance',
                                     low=0.0))
    sa = mapping(cfg.get('scenario_approach', {}), 'scenario_approach')
    _keys(sa, {'delta'}, 'scenario_approach')
    delta = finite_number(sa.get('delta', 1e-8), 'scenario_approach.delta', low=0.0,
                          strict_low=True, high=1.0)
    name = cfg.get('name', 'scenario')
    if not isinstance(name, str) or not name:
        raise ConfigError('name', f'expected a non-empty string, got {kind_of(name)}')
    return Scenario(name=name, a=a, model=model, x0=x0, inputs=inputs, g=g, h=h, alpha=alpha,
                    bound=bound, cost=cost, noise_cov=noise, acs=acs, delta=delta, period=period,
                    orbit=orbit, input_model=input_model)
