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
The planner's settings, declared once: one field of :class:`PlannerConfig` per setting.

Each field carries a :class:`Setting` (type, unit, range or choices, doc, whether it may
change while a node runs, whether a campaign may set it). Everything else is derived from the
fields: the planner node's parameter descriptors (:func:`ccoc_ros.ros.common.setting_params`),
the campaign's ``planner:`` keys and their checks (:mod:`ccoc_ros.campaign.config`) and the
command-line flags (:func:`add_flags`, :func:`from_args`). A new setting is one new field.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field, fields, replace
import enum
import math
from typing import Any, Callable, Iterable, Sequence

from ccoc_ros.bounds import names as bound_names
from ccoc_ros.errors import ConfigError
from ccoc_ros.solvers.result import Allocation, Method
from ccoc_ros.validation import finite_number, parse_enum, shown
import numpy as np

_KEY = 'ccoc_setting'


class RiskMode(enum.Enum):
    """How the joint risk budget is shared across re-plans."""

    CARRY = 'carry'
    """Subtract the risk earlier plans gave to the steps already flown (joint guarantee)."""

    FRESH = 'fresh'
    """Give every re-plan the full alpha (per-plan guarantee only)."""


class LowerBoundMode(enum.Enum):
    """Which plans the planner bounds from below (a convex relaxation, ~25-45 ms each)."""

    OFF = 'off'
    """None (the default: the hot path stays a millisecond)."""

    FIRST = 'first'
    """The plan from the episode's first state (a campaign's open-loop gap)."""

    EVERY = 'every'
    """Every re-plan."""


class CheckMode(enum.Enum):
    """Whether the planner tests its random model against the innovations it sees."""

    ON = 'on'
    """Test every transition (:mod:`.model_check`; the default)."""

    OFF = 'off'
    """Do not (the status says ``off``)."""


class OnRejected(enum.Enum):
    """What the planner does once the model check has rejected the random model."""

    REPORT = 'report'
    """Say so (diagnostics, records) and plan under the scenario's model all the same."""

    WIDEN = 'widen'
    """Plan under what was observed, with confidence bounds (:mod:`.widen`)."""


@dataclass(frozen=True)
class Setting:
    """
    What is declared of one planner setting: its documentation, type, range and names.

    Attributes
    ----------
    doc : str
        One line for the parameter description, ``--help`` and the docs.
    kind : type
        ``float``, ``int`` or an option enum (its values are the accepted names).
    unit : str
        Unit of a number (``'s'``), empty when it has none.
    low, high : float, optional
        Range of a number.
    strict_low, strict_high : bool
        Refuse the end itself.
    choices : callable, optional
        The accepted option names (default: every member of ``kind``).
    optional : bool
        None is allowed and means "the scenario's" (0 in a ROS parameter, where None cannot be).
    runtime : bool
        The planner node accepts a change while it runs.
    campaign : bool
        A campaign may set or sweep it (settings by which the wall clock changes the plans,
        as ``time_limit``, may not: tables must be reproducible; ``solve_deadline`` only
        measures, so it may).
    param : str
        Name of the ROS parameter (default: the field's).
    unset : str
        What an optional setting left unset means.
    name : str
        The field's name (filled in by :func:`settings_of`).
    default : any
        The field's default (filled in by :func:`settings_of`).

    """

    doc: str
    kind: type
    unit: str = ''
    low: float | None = None
    high: float | None = None
    strict_low: bool = False
    strict_high: bool = False
    choices: Callable[[], Sequence[str]] | None = None
    optional: bool = False
    runtime: bool = True
    campaign: bool = True
    param: str = ''
    unset: str = "the scenario's"
    name: str = ''
    default: Any = None

    @property
    def is_option(self) -> bool:
        """Tell whether the setting is a choice of names."""
        return issubclass(self.kind, enum.Enum)

    @property
    def flag(self) -> str:
        """Return the command-line flag: ``--risk-mode`` for ``risk_mode``."""
        return '--' + self.name.replace('_', '-')

    @property
    def parameter(self) -> str:
        """Return the ROS parameter's name."""
        return self.param or self.name

    def names(self) -> tuple[str, ...]:
        """List the accepted option names, in order."""
        if self.choices is not None:
            return tuple(self.choices())
        return tuple(str(m.value) for m in self.kind)  # type: ignore[attr-defined]

    def accepted(self) -> str:
        """Describe the accepted values (``one of carry, fresh``, ``a number in (0, 1)``)."""
        if self.is_option:
            return 'one of ' + ', '.join(self.names())
        noun = 'an integer' if self.kind is int else 'a number'
        if self.low is None and self.high is None:
            return noun
        left = '(' if self.strict_low else '['
        right = ')' if self.strict_high else ']'
        low = '-inf' if self.low is None else f'{self.low:g}'
        high = 'inf' if self.high is None else f'{self.high:g}'
        return f'{noun} in {left}{low}, {high}{right}'

    def describe(self) -> str:
        """Doc line with unit, accepted values and what None means."""
        unit = f' ({self.unit})' if self.unit else ''
        unset = f'; unset: {self.unset}' if self.optional else ''
        return f'{self.doc}{unit}: {self.accepted()}{unset}'

    def parse(self, value: Any, where: str | None = None) -> Any:
        """
        Check a value as written and return it parsed (an enum member, a float or an int).

        Parameters
        ----------
        value : any
            The value (an option's name or member, a number, or None where optional).
        where : str, optional
            Field named in the error (default: the setting's name).

        Returns
        -------
        any

        Raises
        ------
        ConfigError
            Naming the field and the accepted values.

        """
        where = where or self.name
        if value is None:
            if self.optional:
                return None
            raise ConfigError(where, f'expected {self.accepted()}, got nothing (null)')
        if self.is_option:
            if not isinstance(value, (str, self.kind)):
                raise ConfigError(where, f'expected a name ({self.accepted()}), got '
                                  f'{shown(value)}')
            member: Any = parse_enum(self.kind, value, where, noun=self.name.replace('_', ' '))
            if member.value not in self.names():
                raise ConfigError(where, f'{member.value!r} is not accepted here; expected '
                                  f'{self.accepted()}')
            return member
        if self.kind is int:
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise ConfigError(where, f'expected {self.accepted()}, got {shown(value)}')
            number: float = int(value)
        else:
            number = finite_number(value, where)
        low, high = self.low, self.high
        if (low is not None and (number < low or (self.strict_low and number == low))) or (
                high is not None and (number > high or (self.strict_high and number == high))):
            raise ConfigError(where, f'expected {self.accepted()}, got {number:g}')
        return int(number) if self.kind is int else float(number)

    def canonical(self, value: Any) -> Any:
        """Return a parsed value as plain data: an option's name, a float, an int or None."""
        return value.value if isinstance(value, enum.Enum) else value

    def from_text(self, text: str, where: str | None = None) -> Any:
        """
        Parse a command-line word.

        Parameters
        ----------
        text : str
            The word.
        where : str, optional
            Field named in the error (default: the flag).

        Returns
        -------
        any

        """
        where = where or self.flag
        if self.is_option:
            return self.parse(text, where)
        try:
            number: Any = int(text) if self.kind is int else float(text)
        except ValueError:
            raise ConfigError(where, f'expected {self.accepted()}, got {text!r}') from None
        if self.kind is float and not math.isfinite(number):
            raise ConfigError(where, f'expected {self.accepted()}, got {text!r}')
        return self.parse(number, where)


def setting(default: Any, doc: str, kind: type, **options: Any) -> Any:
    """
    Declare a field of a settings dataclass with its :class:`Setting`.

    Parameters
    ----------
    default : any
        The default (a member for options; None for "the scenario's").
    doc : str
        One line of documentation.
    kind : type
        ``float``, ``int`` or an option enum.
    **options
        The other attributes of :class:`Setting`.

    Returns
    -------
    dataclasses.Field

    """
    return field(default=default, metadata={_KEY: Setting(doc=doc, kind=kind, **options)})


def settings_of(settings_type: Any) -> tuple[Setting, ...]:
    """
    Return the declared settings of a settings dataclass (or instance), in field order.

    Parameters
    ----------
    settings_type : type or instance
        :class:`PlannerConfig` or a subclass.

    Returns
    -------
    tuple of Setting

    """
    return tuple(replace(f.metadata[_KEY], name=f.name, default=f.default)
                 for f in fields(settings_type) if _KEY in f.metadata)


@dataclass(frozen=True)
class PlannerConfig:
    """
    Planner settings (validated); the one declaration of each (see :mod:`.settings`).

    Parameters
    ----------
    method : Method or str
        A registered bound: ``vp`` (default), ``cantelli``, ``gaussian`` or ``sampled``.
    allocation : Allocation or str
        Lambda-step (default ``joint``).
    alpha : float, optional
        Joint violation level (default: the scenario's).
    risk_mode : RiskMode or str
        ``carry`` (default) or ``fresh``.
    max_iterations : int, optional
        ACS iteration limit (default: the scenario's).
    time_limit : float, optional
        ACS wall-time budget per solve, s (default: none): the solver stops there.
    solve_deadline : float, optional
        Wall time a re-plan should take, s (default: none, no deadline). A re-plan that takes
        longer is a deadline miss: counted (:mod:`.deadline`), its plan still used. It only
        measures; ``time_limit`` is what cuts a solve short (checked between iterations, so
        a deadline a little above the limit is missed only by the last iteration's overrun).
    confidence : float
        Confidence ``1 - beta`` of a sampled certificate (per plan).
    samples : int
        Fresh draws of B(k) that check each sampled plan.
    sample_seed : int
        Seed of the sampled method's draws: the calibration set (one per compiled problem and
        seed: it chooses a plan, it certifies nothing) and the validation streams (keyed by
        the seed, the state, the budget and the horizon: new for every re-plan). A campaign's
        episode (``fly_episode``) uses a stream of it and of the episode's own seed, so that
        no two episodes share a draw.
    lower_bound : LowerBoundMode or str
        ``off`` (default), ``first`` or ``every``: the re-plans that also get a sound lower
        bound on the global optimum (VP and Cantelli joint solves; about 25-45 ms each on
        the paper cases, counted in the solve time).
    model_check : CheckMode or str
        ``on`` (default) or ``off``: the sequential test of the innovations against the
        random model (:mod:`.model_check`), across episodes until a reset of the check.
    model_check_rate : float
        False alarms the check allows per ``model_check_window`` steps.
    model_check_window : int
        Steps the false-alarm rate is stated for.
    model_check_tolerance : float
        Relative band of an innovation's part outside the model's span (Basilisk's GEO
        plant departs from the linear model by ~2e-9 of the state, rounding by ~1e-16).
    on_model_rejected : OnRejected or str
        ``report`` (default: plan under the scenario's model, say it is rejected) or
        ``widen`` (plan under the multipliers observed since the change, with confidence
        bounds, :mod:`.widen`).
    widen_delta : float
        Probability that the confidence bounds of a widened plan fail, booked with its risk.

    """

    method: Method = setting(
        Method('vp'), 'Solution method (a registered bound)', Method, choices=bound_names)
    allocation: Allocation = setting(Allocation.JOINT, 'Risk allocation', Allocation)
    alpha: float | None = setting(None, 'Joint violation level', float, low=0.0, high=1.0,
                                  strict_low=True, strict_high=True, optional=True)
    risk_mode: RiskMode = setting(
        RiskMode.CARRY, 'carry: subtract the risk of flown steps; fresh: full alpha at every '
        're-plan', RiskMode)
    max_iterations: int | None = setting(None, 'ACS iteration limit', int, low=1, high=10000,
                                         optional=True)
    time_limit: float | None = setting(
        None, 'ACS wall-time budget per solve', float, unit='s', low=0.0, high=60.0,
        strict_low=True, optional=True, campaign=False, param='solve_time_limit',
        unset='none')
    solve_deadline: float | None = setting(
        None, 'Wall time a re-plan should take; a longer one is a deadline miss, counted (the '
        'plan is still used)', float, unit='s', low=0.0, high=3600.0, strict_low=True,
        optional=True, unset='none')
    confidence: float = setting(
        1.0 - 1e-6, 'Confidence 1 - beta of a sampled certificate, per plan', float, low=0.5,
        high=1.0, strict_high=True)
    samples: int = setting(20_000, 'Fresh draws of B(k) that check each sampled plan', int,
                           low=100, high=10_000_000)
    sample_seed: int = setting(0, "Seed of the sampled method's calibration and validation "
                               'draws', int, low=0, high=2**62)
    lower_bound: LowerBoundMode = setting(
        LowerBoundMode.OFF, 'Re-plans that also get a lower bound on the global optimum (VP, '
        'Cantelli; ~25-45 ms each): off, first (the first state), every', LowerBoundMode)
    model_check: CheckMode = setting(
        CheckMode.ON, 'Test the random model against the innovations seen (on, off)',
        CheckMode)
    model_check_rate: float = setting(
        1e-3, 'False alarms the model check allows per model_check_window steps', float,
        low=0.0, high=0.5, strict_low=True)
    model_check_window: int = setting(
        10_000, 'Steps the false-alarm rate of the model check is stated for', int, low=1,
        high=10**12)
    model_check_tolerance: float = setting(
        1e-7, "Relative band of an innovation's part outside the model's span", float,
        low=0.0, high=1.0, strict_low=True)
    on_model_rejected: OnRejected = setting(
        OnRejected.REPORT, 'Once the model is rejected: report (say so) or widen (plan under '
        'the multipliers observed, with confidence bounds)', OnRejected)
    widen_delta: float = setting(
        1e-3, 'Probability that the confidence bounds of a widened plan fail (booked)', float,
        low=0.0, high=0.1, strict_low=True)

    def __post_init__(self) -> None:
        for spec in settings_of(self):
            object.__setattr__(self, spec.name, spec.parse(getattr(self, spec.name)))

    def to_dict(self) -> dict[str, Any]:
        """Every setting as plain data (option names, numbers, None)."""
        return {s.name: s.canonical(getattr(self, s.name)) for s in settings_of(self)}


def add_flags(parser: argparse.ArgumentParser, settings_type: Any = PlannerConfig, *,
              skip: Iterable[str] = ()) -> None:
    """
    Add one command-line flag per setting of ``settings_type`` (default: the dataclass's default).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The (sub)command's parser.
    settings_type : type
        The settings dataclass.
    skip : iterable of str
        Settings the command sets otherwise.

    """
    skipped = set(skip)
    for spec in settings_of(settings_type):
        if spec.name in skipped:
            continue

        def convert(text: str, spec: Setting = spec) -> Any:
            try:
                return spec.from_text(text)
            except ConfigError as exc:
                raise argparse.ArgumentTypeError(exc.detail) from None

        default = spec.canonical(spec.default)
        shown_default = spec.unset if default is None else default
        parser.add_argument(spec.flag, type=convert, default=None, dest=spec.name,
                            metavar=('|'.join(spec.names()) if spec.is_option
                                     else spec.kind.__name__.upper()),
                            help=f'{spec.describe()} (default: {shown_default})')


def from_args(args: argparse.Namespace, cls: Any = PlannerConfig, **given: Any) -> Any:
    """
    Build the settings of parsed flags: a flag not given keeps its default.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by a parser :func:`add_flags` filled.
    cls : type
        The settings dataclass.
    **given
        Values the command sets itself.

    Returns
    -------
    PlannerConfig (or ``cls``)

    """
    values = {s.name: getattr(args, s.name) for s in settings_of(cls)
              if getattr(args, s.name, None) is not None}
    return cls(**{**values, **given})
