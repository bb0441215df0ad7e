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
``1/K``. On a bin the density splits into a flat part, the squeeze (the density's least value on
the bin: an end, for a unimodal law), and the rest above it. One uniform picks the bin and, with
the probability of the flat part (all but ~0.14 % on the paper's laws), a point uniformly in the
bin: its fraction below that probability, rescaled, is itself uniform and independent of the
choice (Devroye's re-use of a uniform), so a draw costs one uniform and no density. The rest is
drawn by rejection from the flat hat over the bin (the density's largest value: an end, or the
mode) above the squeeze, in the same bin until kept; the density of every draw is exactly ``f``.
The two outer bins, where the law may have an infinite tail, are drawn by
rejection from an exponential hat: the chord of ``log f`` over the next bin, which bounds a
log-concave density beyond it (the construction of transformed density rejection, Hoermann,
Leydold and Derflinger, *Automatic Nonuniform Random Variate Generation*, 2004). Only laws
known to be log-concave use it; any other model keeps scipy's own sampler. What the draws
rest on: scipy's ``ppf`` and ``pdf``/``logpdf`` of the law (the bins hold 1/K each to ~1e-15;
the tests hold their summed deviation below 1e-10, a bound on the total variation between the
draws' law and the model's per coordinate), its unimodality (the squeeze and the flat hats)
and its log-concavity (the exponential hats).

The bulk pass is compiled (:mod:`ccoc_ros.model.bin_kernels`, numba; the same arithmetic in
numpy where it cannot load): the 300 000 values of a paper validation set take about half the
time of the two-uniform squeeze pass in numpy it replaced (2.3-2.9 ms against 4.5-5 ms here,
most of which were the uniforms). With numpy's SFC64 (the sampled method's streams) the pass
draws the generator's own uniforms itself from its state, which it writes back
(:func:`~ccoc_ros.model.bin_kernels.sfc64_flat_fill`): the same values and the same stream
after them as ``Generator.random`` (tested), without an array of uniforms written and read
again: a paper validation set 1.2-1.3 ms instead of 1.7-1.9. The bins' rejection part, ~0.14 %
of the values, decides its proposals on inner bins by chords of ``log f``
(:meth:`BinTable._decide`) and calls scipy's ``logpdf`` for the outer bins' and a sliver of the
rest: 0.3-0.4 ms less a validation set than a ``logpdf`` of every proposal.

Draws come in coordinate-major order (one contiguous row per coordinate), the layout in which
the sampled method's check multiplies them, into an array the caller may keep (the sampled
method keeps one per thread: a fresh 5 MB array per solve costs a millisecond of page faults on
these machines), through scratch arrays of cache size kept per thread here.
"""

from __future__ import annotations

from dataclasses import dataclass
import threading
from types import ModuleType
from typing import Any
import weakref

from ccoc_ros.lazy import compiled_module
import numpy as np
from scipy.optimize import minimize_scalar

#: Bins per law (probability 2^-12 each; ~0.14 % of the paper laws' draws miss the flat parts).
BINS = 4096
#: Relative slack of the hat over the density at the ends of a bin (pdf rounding).
HAT_SLACK = 1e-9
#: Absolute slack of the chords of ``log f`` (scipy's ``logpdf`` at the knots, rounded).
LOG_SLACK = 1e-9
#: Draws made per pass (scratch arrays of this size stay in the cache).
CHUNK = 32_768
#: Proposals drawn at once for each draw outside a flat part (half or more are kept, so one or
#: two rounds of scipy's logpdf, ~0.2 ms a call, finish them).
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
    floor : ndarray, shape (K,)
        Lower bound of the density on each bin, the squeeze (0 for the outer bins).
    flat : ndarray, shape (K, 3)
        Per bin, side by side for the compiled pass: :attr:`share`, the left knot and
        :attr:`scale`.
    hat : ndarray, shape (K,)
        Upper bound of the density on each bin.
    log_knot : ndarray, shape (K + 1,)
        ``log f`` at the knots (NaN at the two ends).
    chord : ndarray, shape (K,)
        Slope of the chord of ``log f`` over each inner bin (NaN for the outer bins). By
        log-concavity ``log f`` lies above its chord on the bin and below the chords of the
        neighbouring bins extended over it: the rejection part decides all but a sliver of its
        proposals between the two without evaluating the density.
    edge : ndarray, shape (2,)
        ``log f`` at the inner knots of the outer bins (``knots[1]``, ``knots[K - 1]``).
    slope : ndarray, shape (2,)
        Slope of the exponential hat of each outer bin: the chord of ``log f`` over the
        neighbouring bin (NaN where the outer bin is drawn by inversion instead).

    """

    law: Any
    knots: np.ndarray
    width: np.ndarray
    floor: np.ndarray
    flat: np.ndarray
    hat: np.ndarray
    log_knot: np.ndarray
    chord: np.ndarray
    edge: np.ndarray
    slope: np.ndarray

    @property
    def share(self) -> np.ndarray:
        """
        Give each bin's probability of its flat part, ``K floor width``, shape (K,).

        At most 1; 0 for the outer bins (always drawn by rejection).
        """
        return self.flat[:, 0]

    @property
    def scale(self) -> np.ndarray:
        """
        Give ``width / share`` of each bin (0 where the share is 0), shape (K,).

        A uniform's fraction below the share, times this, is a uniform point of the bin.
        """
        return self.flat[:, 2]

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
        # the 0/K and K/K quantiles are the ends of the support
        knots = np.asarray(law.ppf(np.linspace(0.0, 1.0, bins + 1)), dtype=float)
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
        width[[0, -1]] = 0.0
        floor = lo * (1.0 - HAT_SLACK)
        floor[[0, -1]] = 0.0
        # each bin holds 1/K to ~1e-15 and floor <= f on it, so the share is below 1 but for
        # rounding; a share of 1 draws the whole bin flat
        share = np.minimum(floor * width * bins, 1.0)
        scale = np.divide(width, share, out=np.zeros(bins), where=share > 0)
        flat = np.ascontiguousarray(np.stack([share, knots[:-1], scale], axis=1))
        # log f at the inner knots (the log of the densities above: a second logpdf pass cost
        # ~1 ms) and its chord over each inner bin
        log_knot = np.full(bins + 1, np.nan)
        with np.errstate(divide='ignore'):
            log_knot[1:-1] = np.log(dens[1:-1])
        chord = np.full(bins, np.nan)
        chord[1:-1] = np.diff(log_knot[1:-1]) / width[1:-1]
        # exponential hats of the outer bins: log f is concave, so the chord over the next
        # bin lies above it beyond that bin (its slope is at most the derivative on the left
        # end and at least it on the right one)
        edge = log_knot[[1, bins - 1]]
        slope = chord[[1, bins - 2]]
        # an infinite tail needs a hat that decays towards it; else inversion
        slope[0] = slope[0] if np.isfinite(slope[0]) and (
            slope[0] > 0 or np.isfinite(knots[0])) else np.nan
        slope[1] = slope[1] if np.isfinite(slope[1]) and (
            slope[1] < 0 or np.isfinite(knots[-1])) else np.nan
        return cls(law, knots, width, floor, flat, hi, log_knot, chord, edge, slope)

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
            Scratch arrays of at least ``min(S, CHUNK)`` entries.

        """
        k = self.bins
        module = _kernels()
        generator = rng.bit_generator
        fused = None if module is None or type(generator) is not np.random.SFC64 else \
            module.sfc64_flat_fill
        if fused is not None:
            # numpy's SFC64 stream drawn inside the pass (no array of uniforms: ~0.5 ms less a
            # validation set), its state advanced there and written back, so the values and the
            # stream after them are exactly those of rng.random (tested)
            kept = generator.state
            state = np.array(kept['state']['state'], dtype=np.uint64)
        wheres, bins = [], []
        # in chunks that stay in the cache, drawing every refused value at the end
        for begin in range(0, out.size, CHUNK):
            part = out[begin:begin + CHUNK]
            u, refused = work.u[:part.size], work.j[:part.size]
            if fused is not None:
                count = fused(state, self.flat, part, refused, u)
                chosen = u[:count]
            else:
                rng.random(out=u)
                count = (flat_fill_numpy if module is None else module.flat_fill)(
                    u, self.flat, part, refused)
                chosen = u[refused[:count]]
            bins.append(np.minimum((chosen * k).astype(np.intp), k - 1))
            wheres.append(refused[:count] + begin)
        if fused is not None:
            kept['state']['state'] = state
            generator.state = kept
        where = np.concatenate(wheres)
        if where.size:
            self._refine(rng, out, np.concatenate(bins), where)

    def _refine(self, rng: np.random.Generator, out: np.ndarray, bins: np.ndarray,
                where: np.ndarray) -> None:
        """Draw the values outside the flat shares: the part of the density above the squeeze."""
        k = self.bins
        outer = (bins == 0) | (bins == k - 1)
        inverted = outer & np.isnan(self.slope[np.minimum(bins, 1)])
        if inverted.any():                             # inversion within an outer bin
            w = (1.0 - rng.random(int(np.count_nonzero(inverted)))) / k   # (0, 1/K]
            low = bins[inverted] == 0
            out[where[inverted]] = np.where(low, self.law.ppf(w), self.law.isf(w))
        bins, where = bins[~inverted], where[~inverted]
        while where.size:      # rejection in their own bins, TRIES proposals at a time
            many = np.repeat(bins, TRIES)
            x, log_hat = self._propose(rng, many)
            u = 1.0 - rng.random(many.size)                      # (0, 1]
            # accept under f: floor + u (hat - floor) <= f(x) draws f - floor on an inner
            # bin (its flat part is drawn by fill); u hat <= f on an outer one (floor 0)
            floor = self.floor[many]
            level = np.log(u) + log_hat
            above = floor > 0
            level[above] = np.log(floor[above] + u[above] * (self.hat[many[above]]
                                                             - floor[above]))
            ok = self._decide(many, x, level).reshape(-1, TRIES)
            first = np.argmax(ok, axis=1)
            done = ok[np.arange(bins.size), first]
            pick = np.arange(bins.size) * TRIES + first
            out[where[done]] = x[pick[done]]
            bins, where = bins[~done], where[~done]

    def _decide(self, bins: np.ndarray, x: np.ndarray, level: np.ndarray) -> np.ndarray:
        """
        Tell which proposals have ``level <= log f(x)``, evaluating f only where the chords fail.

        On an inner bin ``log f`` is at least its chord over the bin and at most the chords of
        the two neighbouring bins extended over it (log-concavity), each to the rounding of
        scipy's ``logpdf`` at the knots (:data:`LOG_SLACK`); a level outside that sliver is
        decided by it. The outer bins' proposals (and the sliver's) get scipy's ``logpdf``.
        """
        k = self.bins
        ok = np.zeros(bins.size, dtype=bool)
        unsure = np.ones(bins.size, dtype=bool)
        inner = (bins > 0) & (bins < k - 1)
        if inner.any():
            j, at = bins[inner], x[inner]
            left, right = at - self.knots[j], at - self.knots[j + 1]
            below = self.log_knot[j] + self.chord[j] * left
            over = np.fmin(self.log_knot[j] + self.chord[j - 1] * left,
                           self.log_knot[j + 1] + self.chord[j + 1] * right)
            lev = level[inner]
            sure = lev <= below - LOG_SLACK
            ok[inner] = sure
            unsure[inner] = ~sure & ~(lev > over + LOG_SLACK)
        if unsure.any():
            ok[unsure] = level[unsure] <= self.law.logpdf(x[unsure])
        return ok

    def _propose(self, rng: np.random.Generator, bins: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Propose a point in each of ``bins`` from its hat; the points and ``log`` of the hat."""
        k = self.bins
        x = self.knots[bins] + rng.random(bins.size) * self.width[bins]
        log_hat = np.log(self.hat[bins])
        outer = (bins == 0) | (bins == k - 1)     # never an inverted one (see _refine)
        if outer.any():
            x[outer], log_hat[outer] = self._tail(rng, bins[outer] == 0)
        return x, log_hat

    def _tail(self, rng: np.random.Generator, low: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """Draw from the exponential hats of the outer bins (``low``: the first bin)."""
        k = self.bins
        side = np.where(low, 0, 1)
        slope = self.slope[side]
        inner = np.where(low, self.knots[1], self.knots[k - 1])
        # distance from the inner knot towards the support's end, <= 0 on the first bin's
        # side; mirrored on the last bin's so both read t <= 0 with the hat e^(rate t)
        span = np.where(low, self.knots[0] - self.knots[1], self.knots[k - 1] - self.knots[k])
        rate = np.where(low, slope, -slope)
        u = 1.0 - rng.random(low.size)                          # (0, 1]
        with np.errstate(over='ignore', invalid='ignore', divide='ignore'):
            t = np.where(rate != 0.0, np.log1p(u * np.expm1(rate * span)) / rate, u * span)
        t = np.maximum(t, span)                                 # rounding at a finite end
        x = np.where(low, inner + t, inner - t)
        log_hat = self.edge[side] + rate * t + HAT_SLACK
        return x, log_hat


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

    @classmethod
    def of(cls, size: int) -> '_Work':
        return cls(np.empty(size), np.empty(size, dtype=np.int64))


def flat_fill_numpy(u: np.ndarray, flat: np.ndarray, out: np.ndarray,
                    refused: np.ndarray) -> int:
    """
    Draw the flat shares with numpy: :func:`ccoc_ros.model.bin_kernels.flat_fill`'s arithmetic.

    Parameters
    ----------
    u, flat, out, refused
        As :func:`ccoc_ros.model.bin_kernels.flat_fill`.

    Returns
    -------
    int
        How many positions were refused.

    """
    k = flat.shape[0]
    x = u * k
    j = np.minimum(x.astype(np.intp), k - 1)
    v = x - j
    kept = v < flat[j, 0]
    np.copyto(out, flat[j, 1] + v * flat[j, 2], where=kept)
    bad = np.flatnonzero(~kept)
    refused[:bad.size] = bad
    return int(bad.size)


def _kernels() -> ModuleType | None:
    """Give the compiled bulk passes, or None where numba's cache cannot load (numpy's then)."""
    return compiled_module('ccoc_ros.model.bin_kernels',
                           "the sampled method's draws run in numpy (~2x slower)")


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

    def draw(self, rng: np.random.Generator, size: int, out: np.ndarray | None = None
             ) -> np.ndarray:
        """
        Draw ``size`` centred multiplier sets.

        Parameters
        ----------
        rng : numpy.random.Generator
            The stream.
        size : int
            Draws (S).
        out : ndarray of float64, shape (N p, S), optional
            Contiguous array to fill (a buffer the caller keeps; default: a new array).

        Returns
        -------
        ndarray, shape (S, N, p)
            ``xi - E[xi]``, a view of a coordinate-major array of shape (N p, S).

        """
        coords = self.mean.shape[0]
        if out is None:
            out = np.empty((coords, size))
        work = self._work(min(size * max(rows.size for _, rows in self.groups), CHUNK))
        for tab, rows in self.groups:
            if rows.size == coords:                   # one law for every coordinate
                tab.fill(rng, out.reshape(-1), work)
            else:
                block = np.empty((rows.size, size))
                tab.fill(rng, block.reshape(-1), work)
                out[rows] = block
        out -= self.mean
        return out.T.reshape(size, *self.shape)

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
    if model.laws is None or not model.log_concave:
        return None
    return ModelSampler(model.laws, model.mean)
