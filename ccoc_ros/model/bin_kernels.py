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


def warm_up() -> float:
    """
    Compile (or load from numba's cache) the bulk pass: one call on a few uniforms.

    Returns
    -------
    float
        Seconds taken.

    """
    import time
    start = time.perf_counter()
    flat = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 1.0], [1.0, 1.0, 1.0], [0.0, 2.0, 0.0]])
    flat_fill(np.linspace(0.0, 0.9, 8), flat, np.empty(8), np.empty(8, dtype=np.int64))
    return time.perf_counter() - start


if __name__ == '__main__':
    print(f'ccoc_ros draw kernel ready in {warm_up():.1f} s')
