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
Exact draws of unimodal scalar laws at a few nanoseconds each: equal-probability bins.

The sampled method draws ``S N p`` multipliers for every plan it certifies (20 000 x 15 on the
paper's problem): numpy draws a Beta(152, 8) as the ratio of two gamma variates, ~50 ns each
here, most of a sampled solve. This module draws from the same law by the table method
(Devroye, *Non-Uniform Random Variate Generation*, 1986, ch. VIII): the support is cut at the
law's own ``1/K, 2/K, ...`` quantiles (scipy's ``ppf``) into ``K`` bins of probability
``1/K``; a draw picks a bin uniformly, a point uniformly in it, and keeps it with probability
``f(x) / hat`` (rejection from the flat hat over the bin, redrawn in the same bin when
refused), so its density is exactly ``f``. For a unimodal law the density on a bin is monotone
or peaks at the mode, so the hat (the larger end, or the mode) and the squeeze (the smaller
end) bound it: a point under the squeeze is kept without evaluating ``f`` (all but ~0.3 % on
the paper's laws). The two outer bins, where the law may have an infinite tail, are drawn by
inversion (``ppf`` / ``isf`` of a uniform in their probability). Only laws known to be
log-concave (hence unimodal) use it; any other model keeps scipy's own sampler.

Draws come in coordinate-major order (one contiguous row per coordinate), the layout in which
the sampled method's check multiplies them, into buffers kept per thread: a fresh 5 MB array
per solve costs a millisecond of page faults on these machines.
"""

from __future__ import annotations

from dataclasses import dataclass
import threading
from typing import Any
import weakref

import numpy as np
from scipy.optimize import minimize_scalar

#: Bins per law (probability 2^-12 each).
BINS = 4096
#: Relative slack of the hat over the density at the ends of a bin (pdf rounding).
HAT_SLACK = 1e-9
#: Proposals drawn at once for each draw refused by its first density test.
TRIES = 8

_TABLES: 'weakref.WeakKeyDictionary[Any, BinTable]' = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()


@dataclass(frozen=True)
class BinTable:
    """
    Equal-probability bins of one scalar law, with the hat and squeeze of each.

    Attributes
    ----------
    law : scipy.stats frozen distribution
        The law (continuous, unimodal).
    knots : ndarray, shape (K + 1,)
        Its ``j / K`` quantiles (the outer two may be infinite).
    width : ndarray, shape (K,)
        ``knots[j + 1] - knots[j]`` (0 for the outer bins, drawn by inversion).
    ratio : ndarray, shape (K,)
        Squeeze over hat of each bin (-1 for the outer bins: never kept without a test).
    hat : ndarray, shape (K,)
        Upper bound of the density on each bin.

    """

    law: Any
    knots: np.ndarray
    width: np.ndarray
    ratio: np.ndarray
    hat: np.ndarray

    @classmethod
    def build(cls, law: Any, bins: int = BINS) -> 'BinTable':
        """
        Cut a unimodal law into ``bins`` bins of equal probability.

        Parameters
        ----------
        law : scipy.stats frozen distribution
            Continuous, with a unimodal density (log-concave laws are).
        bins : int
            Bins (at least 4).

        Returns
        -------
        BinTable

        """
        knots = np.asarray(law.ppf(np.linspace(0.0, 1.0, bins + 1)), dtype=float)
        knots[0], knots[-1] = law.ppf(0.0), law.isf(0.0)
        dens = np.zeros(bins + 1)
        finite = np.isfinite(knots)
        dens[finite] = law.pdf(knots[finite])
        lo, hi = np.minimum(dens[:-1], dens[1:]), np.maximum(dens[:-1], dens[1:])
        # the mode: the density's peak lies in the bins either side of the largest knot value
        top = int(np.argmax(dens[1:-1])) + 1
        a, b = knots[max(top - 1, 1)], knots[min(top + 1, bins - 1)]
        found = minimize_scalar(lambda x: -float(law.logpdf(x)), bounds=(a, b), method='bounded',
                                options={'xatol': 1e-12 * max(abs(b - a), 1e-300)})
        peak = max(float(law.pdf(found.x)), float(dens[top]))
        near = slice(max(top - 2, 0), min(top + 2, bins))     # bins that may hold the mode
        hi[near] = np.maximum(hi[near], peak)
        hi *= 1.0 + HAT_SLACK
        width = np.diff(knots)
        ratio = np.divide(lo, hi, out=np.zeros(bins), where=hi > 0)
        width[[0, -1]] = 0.0
        ratio[[0, -1]] = -1.0
        return cls(law, knots, width, ratio, hi)

    @property
    def bins(self) -> int:
        """Tell how many bins there are (K)."""
        return int(self.width.shape[0])

    def fill(self, rng: np.random.Generator, out: np.ndarray, work: '_Work') -> None:
        """
        Draw ``out.size`` independent values of the law into ``out``.

        Parameters
        ----------
        rng : numpy.random.Generator
            The stream.
        out : ndarray of float64, shape (S,)
            Contiguous; overwritten.
        work : _Work
            Scratch arrays of at least ``S`` entries.

        """
        size = out.size
        k = self.bins
        u, j, v = work.u[:size], work.j[:size], work.v[:size]
        rng.random(out=u)
        u *= k
        np.copyto(j, u, casting='unsafe')              # bin: floor (u >= 0)
        np.subtract(u, j, out=u)                       # position in the bin, uniform [0, 1)
        np.take(self.width, j, out=out, mode='clip')
        out *= u
        np.take(self.knots, j, out=v, mode='clip')
        out += v
        rng.random(out=v)
        np.take(self.ratio, j, out=u, mode='clip')
        refused = np.flatnonzero(v > u)                # over the squeeze, or an outer bin
        if refused.size:
            self._refine(rng, out, j[refused], v[refused], refused)

    def _refine(self, rng: np.random.Generator, out: np.ndarray, bins: np.ndarray,
                test: np.ndarray, where: np.ndarray) -> None:
        """Finish the draws over the squeeze: test them on the density, redraw the refused."""
        k = self.bins
        outer = (bins == 0) | (bins == k - 1)
        if outer.any():                                # inversion within the outer bins
            w = (1.0 - rng.random(int(np.count_nonzero(outer)))) / k   # (0, 1/K]
            low = bins[outer] == 0
            out[where[outer]] = np.where(low, self.law.ppf(w), self.law.isf(w))
        bins, test, where = bins[~outer], test[~outer], where[~outer]
        keep = test * self.hat[bins] <= self.law.pdf(out[where])
        bins, where = bins[~keep], where[~keep]
        while where.size:          # redraw in the same bins, TRIES proposals each at a time
            x = self.knots[bins, None] + rng.random((bins.size, TRIES)) * self.width[bins, None]
            ok = rng.random(x.shape) * self.hat[bins, None] <= self.law.pdf(x)
            first = np.argmax(ok, axis=1)
            done = ok[np.arange(bins.size), first]
            out[where[done]] = x[done, first[done]]
            bins, where = bins[~done], where[~done]


def table(law: Any) -> BinTable:
    """
    Give the bins of a law, built once per law object (kept while the law lives).

    Parameters
    ----------
    law : scipy.stats frozen distribution
        Continuous and unimodal.

    Returns
    -------
    BinTable

    """
    with _LOCK:
        found = _TABLES.get(law)
    if found is None:
        found = BinTable.build(law)
        with _LOCK:
            _TABLES[law] = found
    return found


@dataclass
class _Work:
    u: np.ndarray
    j: np.ndarray
    v: np.ndarray

    @classmethod
    def of(cls, size: int) -> '_Work':
        return cls(np.empty(size), np.empty(size, dtype=np.intp), np.empty(size))


class ModelSampler:
    """
    Centred multipliers of a column-multiplier model, drawn by :class:`BinTable`.

    Parameters
    ----------
    laws : tuple of tuple
        ``laws[k][l]``, the frozen law of ``xi_{k,l}`` (unimodal), shape (N, p).
    mean : ndarray, shape (N, p)
        ``E[xi]``, subtracted from every draw.

    """

    def __init__(self, laws: tuple[tuple[Any, ...], ...], mean: np.ndarray) -> None:
        flat = [law for step in laws for law in step]
        self.shape = (len(laws), len(laws[0]) if laws else 0)
        self.mean = np.asarray(mean, dtype=float).reshape(-1, 1)
        groups: dict[int, list[int]] = {}
        for c, law in enumerate(flat):
            groups.setdefault(id(law), []).append(c)
        self.groups = [(table(flat[rows[0]]), np.array(rows)) for rows in groups.values()]
        self._local = threading.local()

    def draw(self, rng: np.random.Generator, size: int, *, reuse: bool = False) -> np.ndarray:
        """
        Draw ``size`` centred multiplier sets.

        Parameters
        ----------
        rng : numpy.random.Generator
            The stream.
        size : int
            Draws (S).
        reuse : bool
            Fill this thread's buffer, overwritten by its next ``reuse`` draw of the same size
            (default: a new array).

        Returns
        -------
        ndarray, shape (S, N, p)
            ``xi - E[xi]``, a view of a coordinate-major array of shape (N p, S).

        """
        coords = self.mean.shape[0]
        out = self._buffer(coords, size) if reuse else np.empty((coords, size))
        work = self._work(size * max(rows.size for _, rows in self.groups))
        for tab, rows in self.groups:
            if rows.size == coords:                   # one law for every coordinate
                tab.fill(rng, out.reshape(-1), work)
            else:
                block = np.empty((rows.size, size))
                tab.fill(rng, block.reshape(-1), work)
                out[rows] = block
        out -= self.mean
        return out.T.reshape(size, *self.shape)

    def _buffer(self, coords: int, size: int) -> np.ndarray:
        kept = getattr(self._local, 'out', None)
        if kept is None or kept.shape != (coords, size):
            kept = self._local.out = np.empty((coords, size))
        return kept

    def _work(self, size: int) -> _Work:
        work = getattr(self._local, 'work', None)
        if work is None or work.u.size < size:
            work = _Work.of(size)
            self._local.work = work
        return work


def model_sampler(model: Any) -> ModelSampler | None:
    """
    Give the fast sampler of a random model, or None where it does not apply.

    Parameters
    ----------
    model : RandomControlMatrix
        The model.

    Returns
    -------
    ModelSampler or None
        For column-multiplier models whose laws are all log-concave; None otherwise (use
        ``model.sample``).

    """
    if getattr(model, 'laws', None) is None or not model.log_concave:
        return None
    return ModelSampler(model.laws, model.mean)
