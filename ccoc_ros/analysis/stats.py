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
The statistics every summary of the package reports, in one place.

Clopper-Pearson intervals of a success count (scipy.stats.binomtest, the exact method), the
``median``/``max`` pair of a set of timings, and the percentile spread the benchmark prints.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np


def clopper_pearson(successes: int, trials: int,
                    confidence: float = 0.95) -> tuple[float, float]:
    """
    Exact (Clopper-Pearson) confidence interval of a success probability.

    Parameters
    ----------
    successes : int
        Number of successes, ``0 <= successes <= trials``.
    trials : int
        Number of trials (>= 1).
    confidence : float
        Confidence level of the interval, in (0, 1).

    Returns
    -------
    low, high : float
        Bounds of the interval.

    """
    from scipy.stats import binomtest

    ci = binomtest(int(successes), int(trials)).proportion_ci(confidence_level=confidence,
                                                              method='exact')
    return float(ci.low), float(ci.high)


def median_max(values: Iterable[float], *, scale: float = 1.0,
               empty: float | None = None) -> dict[str, float | None]:
    """
    Median and maximum of a set of values (timings, latencies).

    Parameters
    ----------
    values : iterable of float
        The values; ``nan`` entries are kept (and propagate).
    scale : float
        Factor applied to every value first (``1e3``: seconds to milliseconds).
    empty : float or None
        Both entries when there is no value.

    Returns
    -------
    dict
        ``{'median': ..., 'max': ...}``.

    """
    arr = np.asarray(list(values), dtype=float) * scale
    if arr.size == 0:
        return {'median': empty, 'max': empty}
    return {'median': float(np.median(arr)), 'max': float(np.max(arr))}


def spread(values: Iterable[float], *, scale: float = 1.0,
           suffix: str = '') -> dict[str, float | int]:
    """
    Median, 10th and 90th percentiles, extremes and count of a non-empty set of values.

    Parameters
    ----------
    values : iterable of float
        The values (at least one).
    scale : float
        Factor applied to every value first (``1e3``: seconds to milliseconds).
    suffix : str
        Appended to every key but ``n`` (``'_ms'`` gives ``median_ms``, ...).

    Returns
    -------
    dict
        ``median``, ``p10``, ``p90``, ``min``, ``max`` (each with ``suffix``) and ``n``.

    """
    arr = np.asarray(list(values), dtype=float) * scale
    if arr.size == 0:
        raise ValueError('spread of no value')
    stats = {'median': float(np.median(arr)), 'p10': float(np.percentile(arr, 10)),
             'p90': float(np.percentile(arr, 90)), 'min': float(arr.min()),
             'max': float(arr.max())}
    out: dict[str, float | int] = {f'{key}{suffix}': value for key, value in stats.items()}
    out['n'] = int(arr.size)
    return out
