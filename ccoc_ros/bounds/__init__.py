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
One-sided tail bounds behind one small protocol, and the registry that names them.

Owns the bounds that turn an individual chance constraint into ``E + lam * std <= h``: the
protocol :class:`~ccoc_ros.bounds.base.TailBound` and one module per bound (:mod:`.vp`,
:mod:`.cantelli`, :mod:`.gaussian`), each defining ``BOUND``. The plain dict :data:`REGISTRY`
maps a bound's name (the ``method`` and scenario ``bound`` users write) to its module, which is
imported on first use; a new bound is one new module plus one line here, and every layer above
(scenario files, ``solve``, the planner, ``ccoc solve --method``, the planner node's ``method``
parameter) accepts it by name. It may import :mod:`ccoc_ros.errors`, numpy and scipy only.
"""

from __future__ import annotations

import importlib
from typing import Any

from ccoc_ros.bounds.base import TailBound
from ccoc_ros.errors import BoundError

#: Bound name -> module defining ``BOUND``.
REGISTRY: dict[str, str] = {
    'vp': 'ccoc_ros.bounds.vp',
    'cantelli': 'ccoc_ros.bounds.cantelli',
    'gaussian': 'ccoc_ros.bounds.gaussian',
}

__all__ = ['REGISTRY', 'TailBound', 'get_bound', 'names', 'parse_bound']


def names() -> tuple[str, ...]:
    """Names of the registered bounds, in registry order."""
    return tuple(REGISTRY)


def get_bound(name: str) -> TailBound:
    """
    Return the registered bound of a name.

    Parameters
    ----------
    name : str
        Registry key (``'vp'``, ``'cantelli'``, ``'gaussian'``).

    Returns
    -------
    TailBound

    Raises
    ------
    KeyError
        If no bound of that name is registered.

    """
    bound: Any = importlib.import_module(REGISTRY[name]).BOUND
    if not isinstance(bound, TailBound) or bound.name != name:
        raise TypeError(f'{REGISTRY[name]}.BOUND is not a TailBound named {name!r}')
    return bound


def parse_bound(value: str | TailBound, field: str = 'bound') -> TailBound:
    """
    Turn a name into its registered bound, naming the accepted values on error.

    Parameters
    ----------
    value : str or TailBound
        A registered name (case-insensitive) or a bound.
    field : str
        Name of the field reported in the error.

    Returns
    -------
    TailBound

    Raises
    ------
    BoundError
        If the name is not registered.

    """
    if isinstance(value, TailBound):
        return value
    key = str(value).lower()
    if key not in REGISTRY:
        raise BoundError(field, f'unknown bound {value!r}; expected one of {", ".join(REGISTRY)}')
    return get_bound(key)
