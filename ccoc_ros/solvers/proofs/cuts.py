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
The risk's envelope in ``t = 1 / lam``: tangents, chords, and pairs of opposite half-spaces.

The risk of a rational tail bound is ``f(t) = s t^2 / (1 + t^2)`` (``s = a / b``), convex up to
``t = 1 / sqrt(3)`` and concave past it. :func:`cut_table` gives tangents below its convex
envelope on each half-space's ``[tL, tU]`` (the chord where the envelope is one,
:func:`chord_rows`), :func:`chords` the chord of ``g(v) = f(sqrt v)`` (concave) that bounds
the risk by ``s`` and ``w`` alone, and :func:`pairs` the opposite half-spaces (a docking box)
whose ``t`` have a linear cut. Every coefficient is lowered by more than its rounding, so no
plan is cut off in floating point.
"""

from __future__ import annotations

import functools
import math

from ccoc_ros.solvers.dual_bound import EPS, up
import numpy as np

#: Tangent cuts per half-space (evenly spaced, plus 8 geometrically towards 0).
CUTS = 12
GEOMETRIC = np.geomspace(1e-3, 1.0, 8)
TURN = 1.0 / math.sqrt(3.0)     # f is convex below, concave above
AROUND = np.array([0.9, 1.0, 1.1])


def risk(scale: float, t: np.ndarray) -> np.ndarray:
    """Return the risk bound ``f(t) = scale t^2 / (1 + t^2)`` of ``t = 1 / lam`` (any shape)."""
    return scale * t * t / (1.0 + t * t)


def cut_table(scale: float, t_low: np.ndarray, t_high: np.ndarray, *, even: int = CUTS,
              geometric: np.ndarray = GEOMETRIC,
              focus: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the tangents of every half-space as ``(slopes, intercepts)``, shape (k, m).

    ``even`` points evenly over ``[t_low, tau]``, the ``geometric`` shares of ``tau`` towards
    ``t_low`` and, with ``focus`` set, three at and around each half-space's focus;
    duplicates are harmless. ``f`` is convex up to ``1 / sqrt(3)``; past it, the convex
    envelope is the tangent through ``(t_high, f(t_high))``, touching at ``tau``. Tangents at
    points in ``[t_low, tau]`` (``tau`` taken a little low) are below ``f`` on the whole
    interval. When ``t_low`` is past ``tau`` (a box of large risks: ``f'(t_low)`` at least the
    chord's slope) the envelope is the chord through ``(t_low, f(t_low))`` and ``(t_high,
    f(t_high))``, and every cut of the interval is that chord. Each is lowered by more than
    its coefficients' rounding.
    """
    end = np.array([touch(scale, float(h)) * (1.0 - 1e-9) if h > TURN else h
                    for h in t_high.tolist()])
    end = np.maximum(end, t_low)
    even = t_low[:, None] + (end - t_low)[:, None] * np.linspace(0.0, 1.0, even)
    parts = [even, np.maximum(end[:, None] * geometric, t_low[:, None])]
    if focus is not None:        # tangents at and around given points
        parts.append(np.clip(focus[:, None] * AROUND, t_low[:, None], end[:, None]))
    x = np.concatenate(parts, axis=1)
    q = 1.0 + x * x
    f = scale * x * x / q
    df = 2.0 * scale * x / (q * q)
    margin = 8.0 * EPS * (np.abs(f) + np.abs(x * df) + np.abs(df) * t_high[:, None])
    slope, intercept = df, f - x * df - margin - 1e-300
    chord = chord_rows(scale, t_low, t_high)
    if np.any(chord[0]):
        rows = chord[0]
        slope[rows], intercept[rows] = chord[1][:, None], chord[2][:, None]
    return slope, intercept


def chords(scale: float, t_low: np.ndarray,
           t_high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Chord of ``g(v) = s v / (1 + v)`` over ``[tL^2, tU^2]``: ``(m, d)``, each shape (k,).

    ``g`` is concave, so ``g(v) >= d + m v`` on the interval; both are lowered by more
    than their rounding (a zero-width interval takes the tangent, ``g`` is above it too).
    """
    vl, vu = t_low * t_low, t_high * t_high
    gl, gu = risk(scale, t_low), risk(scale, t_high)
    wide = vu - vl > 1e-12 * np.maximum(vu, 1e-300)
    with np.errstate(divide='ignore', invalid='ignore'):
        m = np.where(wide, (gu - gl) / (vu - vl), scale / (1.0 + vu) ** 2)
    m = np.maximum(m * (1.0 - 1e-9), 1e-300)
    d = gl - m * vl
    d = d - 8.0 * EPS * (np.abs(gl) + np.abs(m * vl)) - 1e-300
    return m, d


def _f(scale: float, t: float) -> tuple[float, float]:
    """``f(t) = scale t^2 / (1 + t^2)`` and its derivative."""
    q = 1.0 + t * t
    return scale * t * t / q, 2.0 * scale * t / (q * q)


def chord_rows(scale: float, t_low: np.ndarray,
               t_high: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Find the intervals whose convex envelope of ``f`` is the chord, and that chord.

    On ``[tL, tU]`` ``d = f - chord`` is zero at both ends, convex then concave (``f`` has one
    inflection), so ``d >= 0`` whenever ``d'(tL) = f'(tL) - slope >= 0``: the chord is below
    ``f`` exactly when ``f'(tL)`` is at least its slope, and the tangent at ``tL`` (the cut of
    least slope there) is below ``f`` exactly when it is at most. Where rounding decides the
    comparison the two lines differ by less than the margin the chord is lowered by. A zero
    width takes the tangent at the point.

    Returns
    -------
    tuple
        ``mask`` (k,) of the chord intervals, and their slopes and intercepts (each of the
        size of ``mask.sum()``).

    """
    q = 1.0 + t_low * t_low
    fl, dl = scale * t_low * t_low / q, 2.0 * scale * t_low / (q * q)
    fh = scale * t_high * t_high / (1.0 + t_high * t_high)
    width = t_high - t_low
    with np.errstate(divide='ignore', invalid='ignore'):
        chord = np.where(width > 0.0, (fh - fl) / width, dl)
    mask = (t_low > 0.0) & (dl >= chord)
    slope = chord[mask]
    spread = (np.abs(dl[mask]) + np.abs(slope)) * (t_high[mask] + t_low[mask])
    margin = 16.0 * EPS * (fl[mask] + fh[mask] + spread) + 1e-300
    return mask, slope, fl[mask] - slope * t_low[mask] - margin


@functools.lru_cache(maxsize=4096)
def touch(scale: float, end: float) -> float:
    """Find the point in ``(0, 1 / sqrt 3)`` whose tangent to ``f`` meets ``(end, f(end))``."""
    lo, hi = 0.0, TURN
    f_end = _f(scale, end)[0]
    for _ in range(64):           # h(x) = f(x) + f'(x) (end - x) increases on the convex part
        mid = 0.5 * (lo + hi)
        f, df = _f(scale, mid)
        if f + df * (end - mid) < f_end:
            lo = mid
        else:
            hi = mid
    return lo


def pairs(e: np.ndarray, factors: list[np.ndarray], c: np.ndarray,
          base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Find the pairs of opposite random half-spaces: ``e_b = -e_a`` and the same ``sigma``.

    Parameters
    ----------
    e : ndarray, shape (k, n)
        The ``e_i`` of the random half-spaces.
    factors : list of ndarray
        Their std factors ``F_i`` (nonzero rows).
    c : ndarray, shape (k,)
        Their noise terms.
    base : ndarray, shape (k,)
        Their right-hand sides less the initial state's part.

    Returns
    -------
    tuple
        ``pairs`` (indices into the random half-spaces, shape (p, 2)) and ``W = base_a +
        base_b`` (``w_a + w_b`` at every ``U``, taken high), shape (p,).

    """
    found: list[tuple[int, int]] = []
    taken: set[int] = set()
    for a in range(e.shape[0]):
        if a in taken:
            continue
        for b in range(a + 1, e.shape[0]):
            if (b not in taken and c[a] == c[b] and factors[a].shape == factors[b].shape
                    and np.array_equal(e[a], -e[b])
                    and (np.array_equal(factors[a], factors[b])
                         or np.array_equal(factors[a], -factors[b]))):
                found.append((a, b))
                taken.update((a, b))
                break
    pairs = np.array(found, dtype=int).reshape(-1, 2)
    width = up(base[pairs[:, 0]] + base[pairs[:, 1]]) if found else np.zeros(0)
    return pairs, width
