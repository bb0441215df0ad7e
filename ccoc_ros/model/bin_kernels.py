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
The bulk of :class:`ccoc_ros.model.bin_sampler.BinTable`'s draws, compiled by numba.

One pass over the uniforms in place of the dozen numpy passes of the same arithmetic (each a
read and write of the whole chunk): the bin, the flat share's test, the point. Loaded by
:func:`ccoc_ros.lazy.compiled_module` (numba's import and cache); the numpy version of the
same function, :func:`ccoc_ros.model.bin_sampler.flat_fill_numpy`, runs where it cannot load
and checks it in the tests.
"""

from __future__ import annotations

from numba import njit
import numpy as np


@njit(cache=True, nogil=True)
def flat_fill(u: np.ndarray, flat: np.ndarray, out: np.ndarray, refused: np.ndarray) -> int:
    """
    Draw from the flat share of each uniform's bin, listing the uniforms that fall outside it.

    Parameters
    ----------
    u : ndarray of float64, shape (S,)
        Uniforms on [0, 1): ``u K`` picks the bin ``j`` and its fraction ``v`` the rest.
    flat : ndarray of float64, shape (K, 3)
        Per bin: the probability of its flat part (under the squeeze), its left end, and its
        width over that probability (:attr:`~ccoc_ros.model.bin_sampler.BinTable.flat`).
    out : ndarray of float64, shape (S,)
        ``left + v scale`` where ``v`` is below the bin's share (``v / share`` is then
        uniform on [0, 1), independent of the test); left as it was elsewhere.
    refused : ndarray of int64, shape (S,)
        Receives the positions where ``v`` is not below the share, in order.

    Returns
    -------
    int
        How many positions were refused.

    """
    k = flat.shape[0]
    count = 0
    for s in range(u.shape[0]):
        x = u[s] * k
        j = min(int(x), k - 1)
        v = x - j
        if v < flat[j, 0]:          # a branch: refusals are rare, so it is well predicted
            out[s] = flat[j, 1] + v * flat[j, 2]
        else:
            refused[count] = s
            count += 1
    return count


#: 2^-53: numpy's double from the top 53 bits of a 64-bit output.
_TO_UNIT = 1.0 / 9007199254740992.0


@njit(cache=True, nogil=True)
def sfc64_flat_fill(state: np.ndarray, flat: np.ndarray, out: np.ndarray,
                    refused: np.ndarray, refused_u: np.ndarray) -> int:
    """
    :func:`flat_fill` on the uniforms of numpy's SFC64 stream, drawn here from its state.

    The uniforms are exactly those ``numpy.random.Generator(SFC64).random`` would give from
    ``state`` (numpy's SFC64: ``tmp = a + b + counter``, then ``a = b ^ (b >> 11)``, ``b = c +
    (c << 3)``, ``c = rotl(c, 24) + tmp``; its double ``(tmp >> 11) 2^-53``), and ``state`` is
    advanced as numpy would advance it: the caller writes it back to the generator, whose
    stream then goes on as if numpy had drawn them. One pass, no array of uniforms.

    Parameters
    ----------
    state : ndarray of uint64, shape (4,)
        SFC64's ``a, b, c, counter``; advanced in place by ``out.size`` outputs.
    flat, out, refused
        As :func:`flat_fill` (``out.size`` values are drawn).
    refused_u : ndarray of float64, shape (S,)
        Receives the uniform of each refused position, in order.

    Returns
    -------
    int
        How many positions were refused.

    """
    k = flat.shape[0]
    a, b, c, n = state[0], state[1], state[2], state[3]
    one, s11, s3 = np.uint64(1), np.uint64(11), np.uint64(3)
    s24, s40 = np.uint64(24), np.uint64(40)
    count = 0
    for s in range(out.shape[0]):
        tmp = a + b + n
        n += one
        a = b ^ (b >> s11)
        b = c + (c << s3)
        c = ((c << s24) | (c >> s40)) + tmp
        u = float(tmp >> s11) * _TO_UNIT
        x = u * k
        j = min(int(x), k - 1)
        v = x - j
        if v < flat[j, 0]:
            out[s] = flat[j, 1] + v * flat[j, 2]
        else:
            refused[count] = s
            refused_u[count] = u
            count += 1
    state[0], state[1], state[2], state[3] = a, b, c, n
    return count


def warm_up() -> float:
    """
    Compile (or load from numba's cache) the bulk passes: one call each on a few values.

    Returns
    -------
    float
        Seconds taken.

    """
    import time
    start = time.perf_counter()
    flat = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 1.0], [1.0, 1.0, 1.0], [0.0, 2.0, 0.0]])
    flat_fill(np.linspace(0.0, 0.9, 8), flat, np.empty(8), np.empty(8, dtype=np.int64))
    sfc64_flat_fill(np.arange(4, dtype=np.uint64), flat, np.empty(8),
                    np.empty(8, dtype=np.int64), np.empty(8))
    return time.perf_counter() - start


if __name__ == '__main__':
    print(f'ccoc_ros draw kernel ready in {warm_up():.1f} s')
