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
Checks of configuration values and the resource limits of input files, for every entry point.

Values follow YAML's own types strictly: a number field takes a YAML number (``int`` or
``float``; never a quoted string, never a boolean), an integer field a YAML integer. Input files
(scenarios, and any other YAML file the package reads) go through
:func:`ccoc_ros.yaml_reader.load_yaml_file`, which bounds them by :class:`Limits`.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import math
import os
from typing import Any, Mapping, TypeVar

from ccoc_ros.errors import ConfigError
import numpy as np

E = TypeVar('E', bound=enum.Enum)


def finite_number(value: Any, where: str, *, low: float | None = None,
                  high: float | None = None, strict_low: bool = False) -> float:
    """
    Check a finite real number, optionally bounded.

    Only numbers are numbers: a string such as ``'5'`` is refused, as are booleans (files are
    read by :func:`parse_yaml`, which gives YAML 1.2 floats such as ``5.9472e24`` their type).

    Parameters
    ----------
    value : any
        Value to check.
    where : str
        Dotted field name for the error message.
    low, high : float, optional
        Bounds.
    strict_low : bool
        Refuse ``low`` itself.

    Returns
    -------
    float

    Raises
    ------
    ConfigError

    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ConfigError(where, f'expected a finite number, got {shown(value)}')
    try:
        number = float(value)
    except OverflowError:       # an int beyond the float range
        number = math.inf
    if not math.isfinite(number):
        raise ConfigError(where, f'expected a finite number, got {shown(value)}')
    value = number
    if low is not None and (value < low or (strict_low and value == low)):
        raise ConfigError(
            where, f'expected a number {">" if strict_low else ">="} {low:g}, got {value:g}')
    if high is not None and value > high:
        raise ConfigError(where, f'expected a number <= {high:g}, got {value:g}')
    return value


def integer(value: Any, where: str, *, low: int) -> int:
    """
    Check an integer ``>= low`` (booleans are refused).

    Raises
    ------
    ConfigError

    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ConfigError(where, f'expected an integer >= {low}, got {shown(value)}')
    return int(value)


def shown(value: Any, size: int = 60) -> str:
    """``repr`` of a value for a message, cut to ``size`` characters; strings say so."""
    text = repr(value)
    if len(text) > size:
        text = text[:size] + '...'
    return f'{text} (a string)' if isinstance(value, str) else text


def kind_of(value: Any) -> str:
    """Describe a value and its YAML type for a message: ``True (a boolean)``, ``a list of 3``."""
    if value is None:
        return 'nothing (null)'
    if isinstance(value, bool):
        return f'{value!r} (a boolean)'
    if isinstance(value, Mapping):
        return 'a mapping'
    if isinstance(value, (list, tuple)):
        return f'a list of {len(value)}'
    return shown(value)


def mapping(value: Any, where: str) -> Mapping[str, Any]:
    """
    Check that a field holds a key-value table (its keys are the caller's to check).

    Raises
    ------
    ConfigError
        Saying what it holds instead (:func:`kind_of`).

    """
    if not isinstance(value, Mapping):
        raise ConfigError(where, f'expected a mapping, got {kind_of(value)}')
    return value


def keyed_mapping(value: Any, where: str, allowed: tuple[str, ...]) -> Mapping[str, Any]:
    """
    Check that a field holds a key-value table whose keys are names among ``allowed``.

    Raises
    ------
    ConfigError
        Naming the field (a key that is not a name, or not one of ``allowed``).

    """
    for key in mapping(value, where):
        if not isinstance(key, str):
            raise ConfigError(f'{where}.{key!r}', f'a key must be a name, got {kind_of(key)}')
        if key not in allowed:
            raise ConfigError(f'{where}.{key}', f'unknown key; expected one of '
                              f'{", ".join(allowed)}')
    return value


def parse_enum(kind: type[E], value: Any, where: str, *, noun: str | None = None) -> E:
    """
    Turn a name into a member of an option enum (case-insensitive), or pass a member through.

    Parameters
    ----------
    kind : type of Enum
        The option enum; its members' values are the accepted names.
    value : any
        A member of ``kind`` or its name.
    where : str
        Dotted field name for the error message.
    noun : str, optional
        What the option is called in the message (default: ``where``).

    Returns
    -------
    Enum
        The member of ``kind``.

    Raises
    ------
    ConfigError
        Naming the field and every accepted value.

    """
    if isinstance(value, kind):
        return value
    try:
        return kind(str(value).lower())
    except ValueError:
        accepted = ', '.join(str(m.value) for m in kind)
        raise ConfigError(where, f'unknown {noun or where} {value!r}; expected one of '
                          f'{accepted}') from None


# -- input files ------------------------------------------------------------------------------

@dataclass(frozen=True)
class Limits:
    """
    Resource limits applied to every input file and to the work a configuration asks for.

    Each limit can be changed for a process with the environment variable named in
    :data:`LIMIT_VARIABLES` (a positive integer; ``1e9`` style is accepted), or for one call by
    passing a :class:`Limits` built with other values.

    Attributes
    ----------
    file_bytes : int
        Largest input file, in bytes.
    depth : int
        Deepest nesting of sequences and mappings.
    nodes : int
        Most nodes (scalars, sequences, mappings) a document may hold once every alias is
        expanded: an alias bomb is refused before anything walks it.
    memory_bytes : int
        Largest estimated size of the arrays a scenario's moment maps need
        (:func:`ccoc_ros.model.moments.estimated_bytes`).
    mc_work : int
        Largest Monte Carlo work, ``samples * N * p * (M + 1)`` multiply-adds (about 3 ns each
        here: the default is some five minutes).

    """

    file_bytes: int = 1 << 20
    depth: int = 24
    nodes: int = 1_000_000
    memory_bytes: int = 1 << 30
    mc_work: int = 10 ** 11

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> 'Limits':
        """
        Read the limits, the defaults overridden by the environment.

        Raises
        ------
        ConfigError
            A variable that is not a positive integer.

        """
        env = os.environ if environ is None else environ
        values: dict[str, int] = {}
        for name, variable in LIMIT_VARIABLES.items():
            text = env.get(variable)
            if text is None or not text.strip():
                continue
            try:
                number = float(text) if any(c in text for c in '.eE') else int(text)
            except ValueError:
                number = 0
            if not (number >= 1 and math.isfinite(number) and number == int(number)):
                raise ConfigError(variable, f'expected a positive integer, got {text!r}')
            values[name] = int(number)
        return cls(**values)


# Attribute of :class:`Limits` -> environment variable that overrides its default.
LIMIT_VARIABLES = {
    'file_bytes': 'CCOC_MAX_FILE_BYTES',
    'depth': 'CCOC_MAX_DEPTH',
    'nodes': 'CCOC_MAX_NODES',
    'memory_bytes': 'CCOC_MAX_MEMORY_BYTES',
    'mc_work': 'CCOC_MAX_MC_WORK',
}
