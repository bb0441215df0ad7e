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

"""Checks of single configuration values, shared by every entry point (files, API, CLI)."""

from __future__ import annotations

import enum
from typing import Any, TypeVar

from ccoc_ros.errors import ConfigError
import numpy as np

E = TypeVar('E', bound=enum.Enum)


def finite_number(value: Any, where: str, *, low: float | None = None,
                  high: float | None = None, strict_low: bool = False) -> float:
    """
    Check a finite real number, optionally bounded.

    Strings that parse as numbers are accepted: PyYAML reads ``5.9472e24`` (no sign in the
    exponent) as a string.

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
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not np.isfinite(value):
        raise ConfigError(where, f'expected a finite number, got {value!r}')
    value = float(value)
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
        raise ConfigError(where, f'expected an integer >= {low}, got {value!r}')
    return int(value)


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
