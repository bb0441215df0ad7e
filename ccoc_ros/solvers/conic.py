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
Clarabel's settings as every conic program of the package is solved with.

Quiet, one thread, and the ``qdldl`` factorisation of the KKT system instead of Clarabel's
``auto`` choice, which from a few ten thousand nonzeros takes ``faer``: on these programs (many
second-order cones of tens to hundreds of entries) that is 5 to 11 times slower on this 2-core
machine. Measured with both on the same programs: the lower bound's first relaxation of the
paper's gamma refined to N = 60 / 80 / 200 steps took 8.7-9.5 / 17.7 / ~100 s with ``auto``
and 0.79 / 1.7 / 18.7 s with ``qdldl``; the authors' ACS at N = 80, 2.2 s and 0.62 s. The
answers are the same to the rounding of the factorisation (objectives equal to ~1e-17).
"""

from __future__ import annotations

from typing import Any

#: The KKT factorisation every program uses (see the module docstring).
DIRECT_SOLVE_METHOD = 'qdldl'


def settings() -> Any:
    """
    Return fresh Clarabel settings: quiet, one thread, the ``qdldl`` factorisation.

    Returns
    -------
    clarabel.DefaultSettings
        The caller sets what is its own (presolve, tolerances, a time limit).

    """
    import clarabel
    out = clarabel.DefaultSettings()
    out.verbose = False
    out.max_threads = 1
    out.direct_solve_method = DIRECT_SOLVE_METHOD
    return out
