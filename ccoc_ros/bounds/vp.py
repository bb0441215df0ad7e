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

"""One-sided Vysochanskij-Petunin bound (unimodal distributions): the paper's bound."""

from ccoc_ros.bounds.base import RationalTailBound
import numpy as np


class VysochanskijPetunin(RationalTailBound):
    """
    ``r(lam) = 4 / (9 (lam^2 + 1))`` for ``lam >= sqrt(5/3)``.

    ``lam >= sqrt(5/3)`` is kept explicit, so any ``alpha`` in ``(0, 1)`` is taken (the
    paper's ``alpha < 1/6`` only made it implied).

    Valid for unimodal ``G x(k)``, the paper's assumption (checked by
    :func:`ccoc_ros.analysis.montecarlo.unimodality`).
    """

    name = 'vp'
    lam_min = float(np.sqrt(5.0 / 3.0))
    numerator = 4.0
    denominator = 9.0


BOUND = VysochanskijPetunin()
