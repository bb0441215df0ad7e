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
The model check's two loops, compiled by numba (:mod:`.model_check` is the statement).

A planner step of the paper's problems takes about half a millisecond; the check must add at
most 5% of it. In numpy its few dozen calls on arrays of three to six entries cost ~200 us of
overhead; one compiled call each for the innovation and the detector costs ~2 us. Compiled
once and cached on disk (``cache=True``), as :mod:`ccoc_ros.solvers.joint.kernels`.
"""

from __future__ import annotations

import math

from numba import njit
import numpy as np

#: A direction whose largest possible contribution is below this share of the band is ignored.
IGNORED = 0.1
#: A direction must stand this many times above the band for its multiplier to be observed
#: (an error the size of the band then moves it by at most 1/100 of its standard deviation).
SEEN = 100.0


def pack_step(dyn, abs_dyn, columns, law, pinv, full):
    """
    Pack what :func:`innovation` reads of one step into one array (one argument, not six).

    A compiled function's call costs ~0.3 us per array argument (numba types each): the six
    arrays of a step are packed once, flat, in this order. Parameters as :func:`unpack`
    returns them.

    Returns
    -------
    ndarray, shape (2 n (n + m) + n p + 8 p + 2^p (p n + 1),)

    """
    return np.concatenate([np.ravel(a).astype(float) for a in
                           (dyn, abs_dyn, columns, law, pinv, full)])


@njit(cache=True)
def unpack(step, n, m):
    """
    Give the arrays of a packed step (views).

    Parameters
    ----------
    step : ndarray
        :func:`pack_step`'s array.
    n, m : int
        State and input dimensions (``p = m``).

    Returns
    -------
    dyn, abs_dyn : ndarray, shape (n, n + m)
        ``[A(k) | E B(k)]`` and its absolute values.
    columns : ndarray, shape (n, p)
        ``b_l`` of ``B_l = b_l e_l^T``.
    law : ndarray, shape (8, p)
        Rows, of each coordinate's law: mean, largest ``|xi - mean|``, standard deviation,
        scipy's ``loc`` and ``scale``, the support's ends in scipy's standard units, and the
        standard value past which ``1 - F`` is below ``1e-10`` (there ``1 - F`` must be
        computed as such, not from ``F``).
    pinv : ndarray, shape (2^p, p, n)
        Least-squares map of the columns of each subset (bit ``l``: column ``l`` kept; rows of
        the others zero).
    full : ndarray, shape (2^p,)
        1 where the subset's columns are independent.

    """
    p = m
    subsets = 1 << p
    a = n * (n + m)
    b = a + a
    c = b + n * p
    d = c + 8 * p
    e = d + subsets * p * n
    return (step[:a].reshape((n, n + m)), step[a:b].reshape((n, n + m)),
            step[b:c].reshape((n, p)), step[c:d].reshape((8, p)),
            step[d:e].reshape((subsets, p, n)), step[e:e + subsets])


@njit(cache=True)
def innovation(step, x, u, x_next, tol, std, index):
    """
    Estimate one step's multipliers from its innovation and standardize the observed ones.

    Parameters
    ----------
    step : ndarray
        The step's arrays, packed by :func:`pack_step` (:func:`unpack` says what they are).
        ``[A(k) | E B(k)]`` and its absolute values.
    x : ndarray, shape (n,)
        The state planned from.
    u : ndarray, shape (m,)
        The input applied.
    x_next : ndarray, shape (n,)
        The state seen after the step.
    tol : float
        Relative band.
    std : ndarray, shape (p,)
        Out: ``(xi_hat - loc) / scale`` of the observed coordinates, first ``q`` entries.
    index : ndarray of int64, shape (p,)
        Out: the observed coordinates, first ``q`` entries.

    Returns
    -------
    float
        Largest out-of-span innovation, in bands.
    int
        ``q``, the coordinates observed.
    bool
        One of them is outside its law's support (or on its end).
    bool
        One of them is in the upper tail (``1 - F < 1e-10``).

    """
    n = x_next.shape[0]
    m = u.shape[0]
    p = m
    dyn, abs_dyn, columns, law, pinv, full = unpack(step, n, m)
    z = np.empty(n + m)
    z[:n] = x
    z[n:] = u
    e = np.empty(n)
    band = np.empty(n)
    top = 0.0
    for i in range(n):
        acc = 0.0
        sc = 0.0
        for j in range(n + m):
            acc += dyn[i, j] * z[j]
            sc += abs_dyn[i, j] * abs(z[j])
        e[i] = x_next[i] - acc
        band[i] = sc
        top = max(top, sc)
    for i in range(n):
        band[i] = tol * (band[i] + 1e-3 * top) + 1e-300
    mask = 0
    seen = np.zeros(p, dtype=np.bool_)
    for col in range(p):
        fired = z[n + col]
        best = 0.0
        for i in range(n):
            best = max(best, abs(columns[i, col] * fired) / band[i])
        if best * law[1, col] > IGNORED:
            mask |= 1 << col
            seen[col] = best * law[2, col] >= SEEN
    delta = np.zeros(p)
    for col in range(p):
        if mask & (1 << col):
            acc = 0.0
            for i in range(n):
                acc += pinv[mask, col, i] * e[i]
            delta[col] = acc / z[n + col]
    worst = 0.0
    for i in range(n):
        r = e[i]
        for col in range(p):
            r -= columns[i, col] * z[n + col] * delta[col]
        worst = max(worst, abs(r) / band[i])
    q = 0
    outside = upper = False
    if full[mask] > 0.5:                 # directions told apart: the seen ones are observed
        for col in range(p):
            if seen[col]:
                s = (law[0, col] + delta[col] - law[3, col]) / law[4, col]
                std[q] = s
                index[q] = col
                outside = outside or not law[5, col] < s < law[6, col]
                upper = upper or s >= law[7, col]
                q += 1
    return worst, q, outside, upper


@njit(cache=True)
def detect(cusum, start, t, cdf, sf, exact_sf, index, previous, bets):
    """
    Add one step's observations to every component's CUSUM (in place).

    Parameters
    ----------
    cusum : ndarray, shape (J,)
        Log CUSUM statistics, updated.
    start : ndarray of int64, shape (J,)
        Updated: the transition each statistic's window starts at (CUSUM's estimate of the
        change: the last transition its statistic restarted from zero).
    t : int
        This transition's number (from 1).
    cdf, sf : ndarray, shape (q,)
        ``U`` and ``1 - U`` of the step's PITs (each accurate in its own tail; a value
        below 1e-320 counts as 1e-320).
    exact_sf : bool
        ``sf`` holds ``1 - U`` (False: it is not read, ``1 - U`` is taken from ``U``, which
        the caller knows to be at most ``1 - 1e-10``).
    index : ndarray of int64, shape (q,)
        Their coordinates.
    previous : ndarray, shape (p,)
        Each coordinate's last PIT (nan: none yet), updated.
    bets : ndarray, shape (J, 6)
        Per component: ``const, coef`` (5 entries: its log e-value of one observation is
        ``const + coef @ (log u, log (1 - u), log v, log w)``), and ``rho`` (non-zero for a
        serial bet, ``log(1 + rho h(u) h(u'))``; its other entries zero).

    Returns
    -------
    float
        The largest statistic (0 when none is positive).
    int
        Its component.

    """
    jn = cusum.shape[0]
    q = cdf.shape[0]
    step = np.zeros(jn)
    log2 = math.log(2.0)
    for t in range(q):
        lu = math.log(max(cdf[t], 1e-320))
        l1 = math.log(max(sf[t], 1e-320)) if exact_sf else math.log1p(-cdf[t])
        lv = log2 + min(lu, l1)
        lw = math.log(max(-math.expm1(lv), 1e-320))
        u = math.exp(lu)
        before = previous[index[t]]
        pair = 0.0 if math.isnan(before) else 3.0 * (2.0 * u - 1.0) * (2.0 * before - 1.0)
        for j in range(jn):
            step[j] += bets[j, 0] + bets[j, 1] * lu + bets[j, 2] * l1 + bets[j, 3] * lv \
                + bets[j, 4] * lw
            if bets[j, 5] != 0.0:
                step[j] += math.log1p(bets[j, 5] * pair)
        previous[index[t]] = u
    best, leader = 0.0, 0
    for j in range(jn):
        if cusum[j] <= 0.0:
            start[j] = t
        cusum[j] = max(cusum[j], 0.0) + step[j]
        if cusum[j] > best:
            best, leader = cusum[j], j
    return best, leader
