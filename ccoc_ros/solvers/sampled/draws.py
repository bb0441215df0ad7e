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
Draws of B(k) for the sampled method, and the count of a plan's violations on them.

The model's draws come from the exact bins of :mod:`ccoc_ros.model.bin_sampler` where its laws
are log-concave (the model's own sampler otherwise); recorded multipliers are split into the
rows that calibrate and the rows that validate. :func:`check` counts, for every part of the
horizon (:func:`parts_of`), the draws under which a plan leaves some half-space: one BLAS
product of the plan's coefficients with the coordinate-major draws, in buffers kept per thread
(a fresh 5-13 MB array per check cost milliseconds of page faults on these machines).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
import hashlib
import threading
from typing import Any

from ccoc_ros.bounds.sampled import clopper_pearson_upper
from ccoc_ros.errors import ConfigError
from ccoc_ros.model.bin_sampler import model_sampler, ModelSampler
from ccoc_ros.solvers.parts import CompiledScenario
import numpy as np

#: Share of recorded draws that calibrates (the rest validates).
DATA_CALIBRATION_SHARE = 0.25


@dataclass(frozen=True)
class SampleDraws:
    """
    Centred multipliers (and process noise) of one set of draws over a horizon.

    Attributes
    ----------
    xi : ndarray, shape (S, N, p)
        ``xi - E[xi]`` of each draw.
    noise : ndarray, shape (S, N, n) or None
        Process noise of each draw.

    """

    xi: np.ndarray
    noise: np.ndarray | None

    @property
    def size(self) -> int:
        """Count the draws (S)."""
        return int(self.xi.shape[0])

    @cached_property
    def reach(self) -> np.ndarray:
        """
        Give the largest ``|xi - E[xi]|`` of each coordinate over these draws, shape (N p,).

        What :func:`check` bounds a half-space's values by, to leave out the rows no draw can
        violate (computed once per set: a kept calibration set keeps it).
        """
        flat = self.xi.reshape(self.size, -1).T          # coordinate-major, contiguous rows
        if flat.shape[1] == 0:
            return np.zeros(flat.shape[0])
        return np.maximum(flat.max(axis=1), -flat.min(axis=1)).astype(float)


@dataclass(frozen=True)
class Check:
    """
    Violations of one plan on one set of draws.

    Attributes
    ----------
    per_part : ndarray, shape (P,)
        Draws that violate some half-space of each part of the horizon (:func:`parts_of`).
    joint : int
        Draws that violate some half-space of some step.
    samples : int
        Draws.

    """

    per_part: np.ndarray
    joint: int
    samples: int


def parts_of(steps: int, split_first: bool) -> np.ndarray:
    """
    Part of the horizon each step's targets are certified in.

    Parameters
    ----------
    steps : int
        Steps of the horizon (K).
    split_first : bool
        Certify step 1 apart from steps 2 .. K (the books of a receding horizon that carries
        its risk: the step flown spends its own part); else one joint part.

    Returns
    -------
    ndarray of int, shape (K,)
        0 for every step, or 0 for step 1 and 1 for the others.

    """
    part = np.zeros(steps, dtype=np.int64)
    if split_first and steps > 1:
        part[1:] = 1
    return part


def draw_key(seed: int | None, *parts: Any) -> np.random.SeedSequence:
    """
    Key the stream of a seed and of what a draw is for (arrays hashed by value); None: fresh.

    Parameters
    ----------
    seed : int or None
        The seed (None: fresh entropy).
    *parts
        What the draws are for (names, states, levels).

    Returns
    -------
    numpy.random.SeedSequence

    """
    if seed is None:
        return np.random.SeedSequence()
    # the arrays by their shape in the repr and their bytes after it (an array's repr costs
    # ~0.3 ms, a sizeable share of a sampled solve)
    named = tuple(('array', p.shape) if isinstance(p, np.ndarray) else p for p in parts)
    digest = hashlib.blake2b(repr(named).encode() + b''.join(
        np.ascontiguousarray(p, dtype=float).tobytes() for p in parts
        if isinstance(p, np.ndarray)), digest_size=16).digest()
    words = tuple(int.from_bytes(digest[i:i + 4], 'little') for i in range(0, 16, 4))
    return np.random.SeedSequence(int(seed), spawn_key=(0x5A17, *words))


def stream(seed: int | None, *parts: Any) -> np.random.Generator:
    """
    Give the generator of the draws keyed by :func:`draw_key`: numpy's SFC64 bit generator.

    SFC64 (numpy's; it passes the PractRand and TestU01 batteries) fills the uniforms of a
    validation set ~1.4x as fast as the default PCG64 here, and they are a third of the draws'
    time.

    Parameters
    ----------
    seed, *parts
        As :func:`draw_key`.

    Returns
    -------
    numpy.random.Generator

    """
    return np.random.Generator(np.random.SFC64(draw_key(seed, *parts)))


def model_draws(problem: CompiledScenario, rng: np.random.Generator, count: int, *,
                keep: bool) -> SampleDraws:
    """
    Draw ``count`` centred multiplier sets from the scenario's model.

    By the bins of :mod:`ccoc_ros.model.bin_sampler` where its laws are log-concave (exact,
    3-4x numpy's speed on the paper's laws), into a buffer of this thread reused by the next
    call unless ``keep``; by the model's own sampler otherwise.

    Parameters
    ----------
    problem : CompiledScenario
        The problem (its scenario's model and process noise).
    rng : numpy.random.Generator
        The stream.
    count : int
        Draws (S).
    keep : bool
        Return draws of their own (else the thread's buffer, overwritten by the next call).

    Returns
    -------
    SampleDraws

    """
    sc = problem.scenario
    cache = problem.local_cache
    if 'bin_sampler' not in cache:
        cache['bin_sampler'] = model_sampler(sc.model)
    fast: ModelSampler | None = cache['bin_sampler']
    if fast is None:
        xi = sc.model.sample(rng, count) - sc.model.mean[None]
    else:
        coords = sc.horizon * sc.model.dims[2]
        xi = fast.draw(rng, count, None if keep else _scratch(problem, 'draws', (coords, count),
                                                              np.float64))
    return SampleDraws(xi, sc.sample_noise(rng, count))


def data_draws(problem: CompiledScenario, draws: np.ndarray, rng: np.random.Generator,
               calibration: np.ndarray | None = None) -> tuple[SampleDraws, SampleDraws]:
    """
    Split recorded draws: the first quarter calibrates, the rest validates (or all do).

    Parameters
    ----------
    problem : CompiledScenario
        The problem (its model's mean and process noise).
    draws : ndarray, shape (S, N, p)
        Recorded multipliers (not centred).
    rng : numpy.random.Generator
        Stream of the process noise (recorded multipliers carry none).
    calibration : ndarray, shape (S', N, p), optional
        Multipliers that only choose the plan: then every one of ``draws`` validates.

    Returns
    -------
    tuple of SampleDraws
        The calibration and the validation draws.

    Raises
    ------
    ConfigError
        Draws of the wrong shape or not finite.

    """
    sc = problem.scenario
    shape = (sc.horizon, sc.model.dims[2])
    parts = []
    for name, given in (('draws', draws), ('calibration', calibration)):
        data = np.asarray(given if given is not None else draws, dtype=float)
        if data.ndim != 3 or data.shape[1:] != shape or not np.all(np.isfinite(data)):
            raise ConfigError(name, f'expected finite recorded multipliers of shape (S, '
                              f'{shape[0]}, {shape[1]}), got {data.shape}')
        parts.append(data - sc.model.mean[None])
    xi, cal = parts
    if calibration is not None:        # other draws choose the plan: every one validates
        noise = sc.sample_noise(rng, xi.shape[0] + cal.shape[0])
        return (SampleDraws(cal, None if noise is None else noise[xi.shape[0]:]),
                SampleDraws(xi, None if noise is None else noise[:xi.shape[0]]))
    cut = max(1, int(round(DATA_CALIBRATION_SHARE * xi.shape[0])))
    noise = sc.sample_noise(rng, xi.shape[0])     # recorded multipliers carry no noise
    if noise is None:
        return SampleDraws(xi[:cut], None), SampleDraws(xi[cut:], None)
    return SampleDraws(xi[:cut], noise[:cut]), SampleDraws(xi[cut:], noise[cut:])


def replan_draws(draws: np.ndarray, horizon: int, k: int) -> np.ndarray:
    """
    Give the re-plan at step ``k`` of an episode rows of recorded draws no other re-plan sees.

    Parameters
    ----------
    draws : ndarray, shape (S, N, p)
        Recorded multipliers of the whole horizon.
    horizon : int
        Steps of the episode (N).
    k : int
        Step planned for, ``0 <= k < N``.

    Returns
    -------
    ndarray, shape (S // N, N - k, p)
        Rows ``k S/N .. (k+1) S/N``, their steps ``k ..``.

    """
    per = draws.shape[0] // horizon
    return draws[k * per:(k + 1) * per, k:]


def check(problem: CompiledScenario, u: np.ndarray, x0: np.ndarray, draws: SampleDraws,
          part: np.ndarray) -> Check:
    """
    Count the draws under which a plan violates the targets of each part of the horizon.

    Parameters
    ----------
    problem : CompiledScenario
        Moment maps of the scenario (steps ``1 .. K``).
    u : ndarray, shape (N, m)
        The plan.
    x0 : ndarray, shape (n,)
        Initial state.
    draws : SampleDraws
        The draws.
    part : ndarray of int, shape (K,)
        Part of each step (:func:`parts_of`).

    Returns
    -------
    Check

    """
    mo = problem.moments
    size = draws.size
    dtype = draws.xi.dtype
    coef = mo.sample_map(u).T                          # (M, N p): value per unit multiplier
    limit = mo.h - mo.mean(u, x0)
    # Rows no draw can violate are left out: a value is at most sum_c |coef| reach_c, and where
    # that bound, widened past the rounding of an n-term product in the draws' precision
    # (4 (n + 2) eps: the sum, the rounded coefficients and right-hand side), is below the
    # right-hand side, the row's tests are all false, computed or not (on the paper's plans
    # 23-28 of the 32 rows). With process noise every row is computed.
    rows = np.arange(mo.size)
    if draws.noise is None and size:
        slack = 4.0 * (coef.shape[1] + 2) * float(np.finfo(dtype).eps)
        rows = np.flatnonzero(~(limit > (np.abs(coef) @ draws.reach) * (1.0 + slack)))
    used = rows.size
    values = _scratch(problem, 'values', (mo.size, size), dtype)[:used]
    # one row per half-space kept, one column per draw: the matrix product is one BLAS call on
    # the coordinate-major draws of the bins, and each part's "any half-space" a reduction
    # along rows (vectorised over draws)
    np.matmul(coef[rows].astype(dtype), draws.xi.reshape(size, -1).T, out=values, casting='no')
    if draws.noise is not None:
        values += mo.noise_map.reshape(mo.size, -1) @ draws.noise.reshape(size, -1).T
    bad = _scratch(problem, 'bad', (mo.size, size), np.bool_)[:used]
    np.greater(values, limit[rows].astype(dtype)[:, None], out=bad)
    of_row = part[mo.step - 1][rows]
    count = int(part.max(initial=0)) + 1
    hit = _scratch(problem, 'hit', (count + 1, size), np.bool_)
    hit[count] = False
    per_part = np.zeros(count, dtype=np.int64)
    for j in range(count):
        rows = np.flatnonzero(of_row == j)
        if rows.size == 0:
            continue
        block = bad[rows[0]:rows[-1] + 1] if rows[-1] - rows[0] + 1 == rows.size else bad[rows]
        np.logical_or.reduce(block, axis=0, out=hit[j])
        per_part[j] = np.count_nonzero(hit[j])
        hit[count] |= hit[j]
    return Check(per_part, int(np.count_nonzero(hit[count])), size)


def _scratch(problem: CompiledScenario, name: str, shape: tuple[int, ...],
             dtype: Any) -> np.ndarray:
    """Give an array of this thread kept on the problem (a fresh 5 MB array faults its pages)."""
    key = ('sampled_scratch', threading.get_ident(), name, shape, np.dtype(dtype).str)
    found = problem.local_cache.get(key)
    if found is None:
        found = problem.local_cache[key] = np.empty(shape, dtype=dtype)
    return found


def part_bounds(violations: np.ndarray, samples: int, beta: float) -> np.ndarray:
    """
    Clopper-Pearson bound of every part at confidence ``1 - beta`` each.

    Parameters
    ----------
    violations : ndarray of int, shape (P,)
        Violating draws of each part.
    samples : int
        Draws.
    beta : float
        Error probability of each bound.

    Returns
    -------
    ndarray, shape (P,)

    """
    return np.array([clopper_pearson_upper(int(v), samples, beta) for v in violations])
