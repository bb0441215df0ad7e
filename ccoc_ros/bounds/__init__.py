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
:mod:`.cantelli`, :mod:`.gaussian`, and :mod:`.sampled`, whose plans are certified by
samples instead), each defining ``BOUND``. The plain dict :data:`REGISTRY`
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
    'sampled': 'ccoc_ros.bounds.sampled',
}

__all__ = ['REGISTRY', 'TailBound', 'get_bound', 'names', 'parse_bound', 'tail_names']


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


def parse_bound(value: str | TailBound, field: str = 'bound', *,
                tail_only: bool = False) -> TailBound:
    """
    Turn a name into its registered bound, naming the accepted values on error.

    Parameters
    ----------
    value : str or TailBound
        A registered name (case-insensitive) or a bound.
    field : str
        Name of the field reported in the error.
    tail_only : bool
        Refuse a bound that certifies by samples (where a tail formula must certify).

    Returns
    -------
    TailBound

    Raises
    ------
    BoundError
        If the name is not registered (or certifies by samples, with ``tail_only``).

    """
    if isinstance(value, TailBound):
        bound = value
    else:
        key = str(value).lower()
        accepted = [n for n in REGISTRY if not (tail_only and get_bound(n).sample_certified)]
        if key not in REGISTRY:
            raise BoundError(field, f'unknown bound {value!r}; expected one of '
                             f'{", ".join(accepted)}')
        bound = get_bound(key)
    if tail_only and bound.sample_certified:
        raise BoundError(field, f'{bound.name} certifies plans by samples, not by a tail '
                         f'formula; expected one of {", ".join(tail_names())}')
    return bound


def tail_names() -> tuple[str, ...]:
    """Names of the bounds that certify by their tail formula (all but the sampled one)."""
    return tuple(n for n in REGISTRY if not get_bound(n).sample_certified)
