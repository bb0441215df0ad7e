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
Campaign files: what to fly, how many times, over which grid of settings.

A campaign file is YAML read by the package's one safe reader
(:func:`~ccoc_ros.yaml_reader.load_yaml_file`); unknown keys are errors naming the field::

    scenario: paper_beta            # shipped name, or a path (relative to this file)
    episodes: 10000                 # per cell
    seed: 0
    chunk_size: 50                  # episodes per chunk: the unit of work, of saving, of resuming
    model_check_life: 1             # episodes the model check carries over (divides the chunk)
    dispersion:
      initial_state: {distribution: uniform, half_width: [0.5, 0.5, 0.5, 0.001, 0.001, 0.001]}
      # or {distribution: normal, std: [...]}
    planner: {method: vp, allocation: joint, risk_mode: carry}
    plant: cwh                      # what the simulator flies: cwh (the model) or basilisk
    fault: {efficiency: 0.9, step: 1}   # optional: the world's B(k) departs from the model
    sweep: {alpha: [0.05, 0.1, 0.15]}    # optional grid of cells

The sweep is the Cartesian product of its lists, in the order written (the last key varies
fastest); its keys are the planner's settings (those of
:class:`~ccoc_ros.closed_loop.settings.PlannerConfig` a campaign may set: ``method``,
``allocation``, ``alpha``, ``risk_mode``, ``max_iterations``, ``confidence``, ``samples``),
``dispersion_scale``, a factor on the dispersion's widths, and ``plant`` (``[cwh, basilisk]``:
the same episodes on the model and on Basilisk).
Every cell flies the same episodes: episode ``e`` of every cell draws from the same random
streams (common random numbers), so cells differ by their settings only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import hashlib
import itertools
import json
import math
import os
from pathlib import Path
from typing import Any, Mapping

from ccoc_ros.campaign.dispersion_config import check_scales, parse_dispersion
from ccoc_ros.closed_loop.admission import check_config
from ccoc_ros.closed_loop.dispersion import Dispersion
from ccoc_ros.closed_loop.settings import PlannerConfig, settings_of
from ccoc_ros.closed_loop.world import WorldFault
from ccoc_ros.errors import ConfigError
from ccoc_ros.model.problem import Scenario
from ccoc_ros.model.scenario_file import config_dir, load_scenario, resolve_scenario_path
from ccoc_ros.plants.base import impulse_reading, parse_plant, PlantKind
from ccoc_ros.validation import finite_number, integer, keyed_mapping, kind_of, Limits, shown
from ccoc_ros.yaml_reader import load_yaml_file
import numpy as np

#: Keys of a campaign file.
KEYS = ('scenario', 'episodes', 'seed', 'chunk_size', 'model_check_life', 'dispersion', 'planner',
        'plant', 'fault',
        'sweep')
#: Keys of ``fault:`` (:class:`~ccoc_ros.closed_loop.world.WorldFault`'s fields).
FAULT_KEYS = ('efficiency', 'variance', 'stuck_axis', 'family', 'step')
#: Planner settings a campaign may set (``planner:``) or sweep.


def campaign_settings(settings_type: Any = PlannerConfig) -> dict[str, Any]:
    """Return the settings a campaign may set or sweep (those not of the wall clock)."""
    return {s.name: s for s in settings_of(settings_type) if s.campaign}


#: Derived from the settings table (:mod:`ccoc_ros.closed_loop.settings`).
_SETTINGS = campaign_settings()
PLANNER_KEYS = tuple(_SETTINGS)
#: Keys of ``sweep:``.
SWEEP_KEYS = PLANNER_KEYS + ('dispersion_scale', 'plant')
#: Largest number of episodes (all cells together) and of cells a campaign may ask for.
MAX_EPISODES = 10**9
MAX_CELLS = 10_000
#: Largest number of chunks (all cells together): planning and tracking more costs seconds and
#: memory before the first episode flies.
MAX_CHUNKS = 100_000
#: Seeds are ``0 <= seed < SEED_LIMIT`` (the episode table stores them as int64).
SEED_LIMIT = 2**63
DEFAULT_CHUNK_SIZE = 50


@dataclass(frozen=True)
class Cell:
    """
    One point of the sweep grid.

    Attributes
    ----------
    index : int
        Position in the grid (row-major in the order of the sweep's keys).
    settings : dict
        The swept values of this cell, ``{}`` without a sweep.
    planner : PlannerConfig
        The planner's settings (the campaign's ``planner:`` with the cell's values).
    dispersion : Dispersion or None
        The initial-state dispersion, its widths times the cell's ``dispersion_scale``.
    plant : PlantKind
        What the simulator flies (the campaign's ``plant``, or the cell's swept one).
    fault : WorldFault
        How the world's ``B(k)`` departs from the model (the campaign's ``fault``).

    """

    index: int
    settings: dict[str, Any]
    planner: PlannerConfig
    dispersion: Dispersion | None
    plant: PlantKind = PlantKind.CWH
    fault: WorldFault = field(default_factory=WorldFault)

    @property
    def label(self) -> str:
        """Short name, e.g. ``alpha=0.05``, or ``all`` without a sweep."""
        return ', '.join(f'{k}={v}' for k, v in self.settings.items()) or 'all'


@dataclass(frozen=True, kw_only=True)
class Campaign:
    """
    A validated campaign.

    Attributes
    ----------
    name : str
        Stem of the campaign file.
    scenario_source : str
        The ``scenario`` entry as written.
    scenario_config : dict
        The scenario file's content (what workers load the scenario from, so they need no
        access to the file).
    scenario : Scenario
        The loaded scenario.
    episodes : int
        Episodes per cell.
    seed : int
        Campaign seed (>= 0).
    chunk_size : int
        Episodes per chunk.
    dispersion : Dispersion or None
        Initial-state dispersion (before a cell's ``dispersion_scale``).
    planner : dict
        The ``planner:`` settings as written (validated).
    sweep : dict
        Swept key -> tuple of values (validated; numbers as written, option names in their
        canonical lower-case spelling).
    cells : tuple of Cell
    model_check_life : int
        Episodes in a row the model check carries its evidence over, as a node's life does
        (1: every episode afresh). A life is flown in order within one chunk, so episodes
        depend only on the earlier ones of their life, whatever the workers and the order.

    """

    name: str
    scenario_source: str
    scenario_config: dict[str, Any]
    scenario: Scenario = field(repr=False)
    episodes: int
    seed: int
    chunk_size: int
    dispersion: Dispersion | None
    planner: dict[str, Any]
    sweep: dict[str, tuple[Any, ...]]
    cells: tuple[Cell, ...]
    model_check_life: int = 1

    @property
    def total_episodes(self) -> int:
        """Episodes over all cells."""
        return self.episodes * len(self.cells)

    def scenario_digest(self) -> str:
        """SHA-256 of the scenario's content (canonical JSON), to recognise it on a resume."""
        text = json.dumps(self.scenario_config, sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()

    def identity(self) -> dict[str, Any]:
        """
        Return what fixes the episode table (and the timing table's deadline), as JSON data.

        A resume is allowed only into an output folder whose campaign has the same identity.
        Settings are compared as parsed, not as written: ``method: VP``, ``method: vp`` and no
        ``method`` (the default, vp) are the same campaign, as are ``alpha: 0.1`` and no
        ``alpha`` in a scenario whose level is 0.1. Each cell gives its swept values, the
        planner settings it resolves to and its dispersion (widths after the scale).

        Returns
        -------
        dict

        """
        cells = {}
        for cell in self.cells:
            cfg = cell.planner
            disp = None
            if cell.dispersion is not None:
                disp = {'distribution': cell.dispersion.distribution.value,
                        'width': cell.dispersion.width.tolist()}
            cells[str(cell.index)] = {
                'settings': {k: _canonical(k, v) for k, v in cell.settings.items()},
                'method': cfg.method.value, 'allocation': cfg.allocation.value,
                'alpha': check_config(self.scenario, cfg), 'risk_mode': cfg.risk_mode.value,
                'max_iterations': (self.scenario.acs.max_iterations
                                   if cfg.max_iterations is None else int(cfg.max_iterations)),
                'time_limit': cfg.time_limit, 'dispersion': disp,
                # listed when not the model, so that folders flown before the key resume
                **({'plant': cell.plant.value} if cell.plant is not PlantKind.CWH else {}),
                **({'fault': cell.fault.describe()} if not cell.fault.none else {}),
                **({'confidence': cfg.confidence, 'samples': cfg.samples}
                   if cfg.method.value == 'sampled' else {}),
                # The timing table's deadline columns: listed when set, so that folders
                # flown before the setting existed (no deadline) still resume.
                **({'solve_deadline': cfg.solve_deadline}
                   if cfg.solve_deadline is not None else {})}
        return {'scenario': self.scenario.name, 'scenario_sha256': self.scenario_digest(),
                'episodes': self.episodes, 'seed': self.seed, 'chunk_size': self.chunk_size,
                # listed when set, so that folders flown before the key resume
                **({'model_check_life': self.model_check_life}
                   if self.model_check_life != 1 else {}),
                'cells': cells}


def _optional_mapping(cfg: Mapping[str, Any], key: str,
                      allowed: tuple[str, ...]) -> Mapping[str, Any] | None:
    """Return ``cfg[key]`` checked as a mapping, or None when absent or null."""
    value = cfg.get(key)
    return None if value is None else keyed_mapping(value, f'campaign.{key}', allowed)


def _seed(value: Any, where: str) -> int:
    if (isinstance(value, bool) or not isinstance(value, (int, np.integer))
            or not 0 <= value < SEED_LIMIT):
        raise ConfigError(where, f'expected an integer in [0, 2^63), got {shown(value)}')
    return int(value)


def _episodes(value: Any, where: str) -> int:
    count = integer(value, where, low=1)
    if count > MAX_EPISODES:
        raise ConfigError(where, f'{count} episodes per cell is more than {MAX_EPISODES:.0e}')
    return count


def _canonical(key: str, value: Any) -> Any:
    """Return a validated setting as parsed: a float, an int, or an option's lower-case name."""
    if key == 'dispersion_scale':
        return float(value)
    if key == 'plant':
        return parse_plant(value).value
    spec = _SETTINGS[key]
    return spec.canonical(spec.parse(value))


def _setting(key: str, value: Any, where: str) -> Any:
    """
    Check one planner setting (or ``dispersion_scale``) alone, as written.

    Returns the value to use: numbers as written, option names in their canonical spelling.
    """
    if key == 'dispersion_scale':
        finite_number(value, where, low=0.0)
        return value
    if key == 'plant':
        if not isinstance(value, str):
            raise ConfigError(where, f'expected a name, got {kind_of(value)}')
        return parse_plant(value, where).value
    return _as_written(_SETTINGS[key], value, where)


def _as_written(spec: Any, value: Any, where: str) -> Any:
    """Check a setting's value as written: an option by name (canonical), a number as is."""
    if spec.is_option and not isinstance(value, str):
        raise ConfigError(where, f'expected a name, got {kind_of(value)}')
    parsed = spec.parse(value, where)
    return spec.canonical(parsed) if spec.is_option else value


def planner_config(base: Mapping[str, Any], where: str, settings_type: Any = PlannerConfig) -> Any:
    """
    Build the planner settings of a campaign's ``planner:`` mapping, checking every key.

    Parameters
    ----------
    base : mapping
        Setting name -> value as written (a null optional setting: the scenario's).
    where : str
        Dotted field named in errors.
    settings_type : type
        The settings dataclass.

    Returns
    -------
    PlannerConfig (or ``settings_type``)

    """
    specs = campaign_settings(settings_type)
    values: dict[str, Any] = {}
    for key, value in base.items():
        if key not in specs:
            raise ConfigError(f'{where}.{key}', f'unknown key; expected one of '
                              f'{", ".join(specs)}')
        spec = specs[key]
        values[key] = (None if value is None and spec.optional
                       else _as_written(spec, value, f'{where}.{key}'))
    try:
        return settings_type(**values)
    except ConfigError as exc:
        raise ConfigError(f'{where}.{exc.field}', exc.detail) from None


def _sweep(cfg: Mapping[str, Any] | None) -> dict[str, tuple[Any, ...]]:
    if cfg is None:
        return {}
    sweep: dict[str, tuple[Any, ...]] = {}
    for key, values in cfg.items():
        where = f'campaign.sweep.{key}'
        if not isinstance(values, (list, tuple)) or not values:
            raise ConfigError(where, f'expected a non-empty list of values, got {kind_of(values)}')
        checked: list[Any] = []
        seen: dict[Any, int] = {}
        for i, v in enumerate(values):
            if isinstance(v, (list, tuple, Mapping)) or v is None:
                raise ConfigError(f'{where}[{i}]', f'expected a single value, got {kind_of(v)}')
            value = _setting(key, v, f'{where}[{i}]')
            same = seen.setdefault(_canonical(key, value), i)
            if same != i:
                raise ConfigError(f'{where}[{i}]', f'listed twice: {shown(v)} is the same '
                                  f'value as {where}[{same}]')
            checked.append(value)
        sweep[key] = tuple(checked)
    return sweep


def _fault(cfg: Mapping[str, Any] | None, scenario: Scenario) -> WorldFault:
    """Build and check the campaign's ``fault:`` (errors name ``campaign.fault.<key>``)."""
    if cfg is None:
        return WorldFault()
    if 'family' in cfg and not isinstance(cfg['family'], str):
        raise ConfigError('campaign.fault.family',
                          f'expected a name, got {kind_of(cfg["family"])}')
    try:
        fault = WorldFault(**dict(cfg))
        fault.check(scenario)
    except ConfigError as exc:
        raise ConfigError(f'campaign.{exc.field}', exc.detail) from None
    return fault


def _plant(value: Any, where: str, scenario: Scenario) -> PlantKind:
    """Check a plant name and that the scenario has the physical reading it needs."""
    kind = PlantKind(_setting('plant', value, where))     # checked and canonical there
    if kind is not PlantKind.CWH:
        try:
            impulse_reading(scenario)
        except ConfigError as exc:
            raise ConfigError(where, f'{scenario.name} cannot be flown on {kind.value}: '
                              f'{exc}') from None
    return kind


def _cells(scenario: Scenario, planner: Mapping[str, Any], sweep: dict[str, tuple[Any, ...]],
           dispersion: Dispersion | None, plant: PlantKind = PlantKind.CWH,
           fault: WorldFault | None = None) -> tuple[Cell, ...]:
    count = 1
    for values in sweep.values():
        count *= len(values)
    if count > MAX_CELLS:
        raise ConfigError('campaign.sweep', f'{count} cells; at most {MAX_CELLS}')
    if 'dispersion_scale' in sweep:
        if dispersion is None:
            raise ConfigError('campaign.sweep.dispersion_scale', 'needs a dispersion: section')
        check_scales(sweep['dispersion_scale'], dispersion, scenario)
    cells = []
    for index, combo in enumerate(itertools.product(*sweep.values())):
        settings = dict(zip(sweep, combo))
        where = (f'campaign.sweep[{", ".join(f"{k}={v}" for k, v in settings.items())}]'
                 if settings else 'campaign.planner')
        merged = {**planner, **{k: v for k, v in settings.items() if k in PLANNER_KEYS}}
        config = planner_config(merged, where)
        try:
            check_config(scenario, config)
        except ConfigError as exc:
            raise ConfigError(f'{where}.{exc.field}', exc.detail) from None
        disp = dispersion
        if dispersion is not None and 'dispersion_scale' in settings:
            disp = Dispersion(dispersion.distribution,
                              dispersion.width * float(settings['dispersion_scale']))
        kind = plant
        if 'plant' in settings:
            at = sweep['plant'].index(settings['plant'])
            kind = _plant(settings['plant'], f'campaign.sweep.plant[{at}]', scenario)
        cells.append(Cell(index, settings, config, disp, kind, fault or WorldFault()))
    return tuple(cells)


def _scenario_path(source: str, base_dir: Path | None) -> Path:
    """
    Find the scenario file: a path relative to ``base_dir`` (or absolute), or a shipped name.

    Without ``base_dir`` (a campaign given as data), a relative path is taken from the current
    folder, as :func:`~ccoc_ros.model.scenario_file.resolve_scenario_path` does.
    """
    if base_dir is None:
        try:
            return resolve_scenario_path(source)
        except ConfigError as exc:
            raise ConfigError('campaign.scenario', exc.detail) from None
    shown_source = repr(source[:200])
    try:
        path = Path(source)
        if path.is_absolute():
            if path.is_file():
                return path
            raise ConfigError('campaign.scenario', f'no scenario file {shown_source}')
        if (base_dir / path).is_file():
            return base_dir / path
        shipped = config_dir() / 'scenarios' / f'{path.stem}.yaml'
        if path.suffix in ('', '.yaml', '.yml') and not path.parent.name and shipped.is_file():
            return shipped
        known = ', '.join(sorted(p.stem for p in (config_dir() / 'scenarios').glob('*.yaml')))
    except (OSError, ValueError) as exc:   # a name too long, a NUL byte
        raise ConfigError('campaign.scenario', f'no scenario file {shown_source}: '
                          f'{type(exc).__name__}') from None
    raise ConfigError('campaign.scenario', f'no scenario file {shown_source} next to the '
                      f'campaign file ({str(base_dir)[:200]!r}); give a path relative to the '
                      f'campaign file or one of: {known}')


def _load_scenario(path: Path, limits: Limits) -> tuple[dict[str, Any], Scenario]:
    """Read and build the scenario; its errors say they are in the scenario file."""
    try:
        content = load_yaml_file(path, limits=limits)
    except ConfigError as exc:          # names file:line:column already
        raise ConfigError('campaign.scenario', str(exc)) from None
    where = repr(str(path)[:200])
    if not isinstance(content, Mapping):  # never show the content: it may be any file
        what = ('nothing (an empty file)' if content is None else 'a list'
                if isinstance(content, list) else f'a single {type(content).__name__} value')
        raise ConfigError('campaign.scenario', f'in {where}: expected a scenario file (a '
                          f'mapping at the top level), got {what}')
    try:
        return dict(content), load_scenario(content, limits=limits)
    except ConfigError as exc:
        raise ConfigError('campaign.scenario', f'in {where}: {exc}') from None


def _check_chunks(episodes: int, cells: int, chunk: int, where: str) -> None:
    chunks = math.ceil(episodes / chunk) * cells
    if chunks > MAX_CHUNKS:
        least = math.ceil(episodes / (MAX_CHUNKS // cells))
        raise ConfigError(where, f'{chunks} chunks ({episodes} episodes x {cells} cells in '
                          f'chunks of {chunk}); at most {MAX_CHUNKS}: use a chunk_size of at '
                          f'least {least}')


def parse_campaign(cfg: Any, *, name: str = 'campaign', base_dir: Path | None = None,
                   episodes: int | None = None, seed: int | None = None,
                   limits: Limits | None = None) -> Campaign:
    """
    Validate a campaign given as parsed YAML.

    Parameters
    ----------
    cfg : mapping
        The file's content.
    name : str
        Campaign name (the file's stem).
    base_dir : Path, optional
        Folder a relative ``scenario`` path is taken from (the campaign file's); without it,
        the current folder.
    episodes, seed : int, optional
        Overrides of the file's values (the command line's ``--episodes``, ``--seed``); the
        file's own values are checked all the same.
    limits : Limits, optional
        Input-file limits of the scenario file (default: from the environment).

    Returns
    -------
    Campaign

    Raises
    ------
    ConfigError
        Naming the field (``campaign.<key>...``) and what was expected.

    """
    cfg = keyed_mapping(cfg, 'campaign', KEYS)
    for key in ('scenario', 'episodes'):
        if key not in cfg:
            raise ConfigError(f'campaign.{key}', 'missing')
    # The file must be valid on its own: its values are checked even when overridden.
    count = _episodes(cfg['episodes'], 'campaign.episodes')
    file_seed = _seed(cfg.get('seed', 0), 'campaign.seed')
    if episodes is not None:
        count = _episodes(episodes, '--episodes')
    seed = file_seed if seed is None else _seed(seed, '--seed')
    chunk = integer(cfg.get('chunk_size', DEFAULT_CHUNK_SIZE), 'campaign.chunk_size', low=1)
    life = integer(cfg.get('model_check_life', 1), 'campaign.model_check_life', low=1)
    if chunk % life:
        raise ConfigError('campaign.model_check_life', f'expected a divisor of chunk_size '
                          f'{chunk} (a life is flown within one chunk), got {life}')
    planner_cfg = _optional_mapping(cfg, 'planner', PLANNER_KEYS)
    planner = {} if planner_cfg is None else dict(planner_cfg)
    planner_config(planner, 'campaign.planner')
    sweep = _sweep(_optional_mapping(cfg, 'sweep', SWEEP_KEYS))
    source = cfg['scenario']
    if not isinstance(source, str) or not source:
        raise ConfigError('campaign.scenario', f'expected a shipped name or a path, got '
                          f'{kind_of(source)}')
    limits = Limits.from_env() if limits is None else limits
    scenario_config, scenario = _load_scenario(_scenario_path(source, base_dir), limits)
    dispersion = parse_dispersion(cfg.get('dispersion'), scenario)
    plant = _plant(cfg.get('plant', 'cwh'), 'campaign.plant', scenario)
    cells = _cells(scenario, planner, sweep, dispersion, plant,
                   _fault(_optional_mapping(cfg, 'fault', FAULT_KEYS), scenario))
    if count * len(cells) > MAX_EPISODES:
        raise ConfigError('campaign.episodes' if episodes is None else '--episodes',
                          f'{count} episodes x {len(cells)} cells is more than '
                          f'{MAX_EPISODES:.0e}')
    _check_chunks(count, len(cells), chunk, 'campaign.chunk_size')
    return Campaign(name=name, scenario_source=source, scenario_config=scenario_config,
                    scenario=scenario, episodes=count, seed=seed, chunk_size=chunk,
                    dispersion=dispersion, planner=planner, sweep=sweep, cells=cells,
                    model_check_life=life)


def load_campaign(path: str | os.PathLike[str], *, episodes: int | None = None,
                  seed: int | None = None, limits: Limits | None = None) -> Campaign:
    """
    Read and validate a campaign file: :func:`parse_campaign` of its content.

    Parameters
    ----------
    path : path-like
        The YAML file, or the name of a shipped campaign (``paper_beta_dispersed``).
    episodes, seed : int, optional
        Overrides of the file's values.
    limits : Limits, optional
        Input-file limits (size, nesting, aliases; default: from the environment).

    Returns
    -------
    Campaign
        As :func:`parse_campaign` returns it, named after the file's stem; a file that cannot
        be read or is not valid YAML is a :class:`~ccoc_ros.errors.ConfigError` too.

    """
    file = Path(path)
    shipped = config_dir() / 'campaigns' / f'{file.stem}.yaml'
    if not file.is_file() and not file.parent.name and shipped.is_file():
        file = shipped
    if not file.is_file():
        known = ', '.join(sorted(p.stem for p in (config_dir() / 'campaigns').glob('*.yaml')))
        raise ConfigError('campaign', f'no campaign file {str(path)[:200]!r}; give a path or '
                          f'one of: {known}')
    cfg = load_yaml_file(file, limits=limits)
    return parse_campaign(cfg, name=file.stem, base_dir=file.parent, episodes=episodes,
                          seed=seed, limits=limits)
