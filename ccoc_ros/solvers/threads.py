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
One BLAS thread while a solve runs (threadpoolctl), entered once however deeply solves nest.

The solves' dense algebra is small (15 x 15 Newton systems, the sampled check's 7 x 15 by
15 x 20 000 product): BLAS threads only add their start-up and, on a loaded machine, fight
the other processes for the cores. Measured on this 2-core machine with a BLAS-heavy process
beside it: a paper sampled solve 13-24 ms with numpy's two OpenBLAS threads, 4.5-12 ms with
one (3.8-4.8 ms either way on an idle machine). threadpoolctl's limit costs ~20-60 us to
enter and leave, a tenth of a default solve: a solve inside another (the sampled method's VP
and surrogate solves) takes the outer one's.
"""

from __future__ import annotations

from contextlib import contextmanager
import threading
from typing import Iterator

from threadpoolctl import ThreadpoolController

_CONTROLLER = ThreadpoolController()
_LOCAL = threading.local()


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """
    Limit BLAS to one thread for the block, unless an enclosing block of this thread already did.

    BLAS's thread count is the process's: as with threadpoolctl itself, the outermost block to
    leave restores it, even while another Python thread is still inside a block of its own.
    """
    if getattr(_LOCAL, 'depth', 0):
        _LOCAL.depth += 1
        try:
            yield
        finally:
            _LOCAL.depth -= 1
        return
    with _CONTROLLER.limit(limits=1, user_api='blas'):
        _LOCAL.depth = 1
        try:
            yield
        finally:
            _LOCAL.depth = 0
