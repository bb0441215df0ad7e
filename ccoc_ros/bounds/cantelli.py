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

"""Cantelli's one-sided inequality (any distribution with finite variance)."""

from ccoc_ros.bounds.base import RationalTailBound
import numpy as np


class Cantelli(RationalTailBound):
    """``r(lam) = 1 / (lam^2 + 1)`` for ``lam >= 1 / sqrt(3)``."""

    name = 'cantelli'
    lam_min = float(1.0 / np.sqrt(3.0))
    numerator = 1.0
    denominator = 1.0


BOUND = Cantelli()
