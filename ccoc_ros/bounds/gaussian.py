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

"""Exact Gaussian quantile (Gaussian models only: normal multipliers or the covariance form)."""

import math

from ccoc_ros.bounds.base import TailBound
import numpy as np
from scipy.special import ndtr, ndtri


class Gaussian(TailBound):
    """
    ``r(lam) = 1 - Phi(lam)`` for ``lam >= 0``: exact when ``G x(k)`` is Gaussian.

    The array functions take and return what :class:`~ccoc_ros.bounds.base.TailBound` documents.
    They call scipy.special's ``ndtr``/``ndtri``, the functions ``scipy.stats.norm`` evaluates
    (the same values), without its argument checks (~0.1 ms a call, several per solve).
    """

    name = 'gaussian'
    lam_min = 0.0
    gaussian_only = True

    @property
    def compiled_tail(self) -> tuple[str, float, float]:
        """``('gaussian', 0, 0)``: see :attr:`~ccoc_ros.bounds.base.TailBound.compiled_tail`."""
        return 'gaussian', 0.0, 0.0

    def risk(self, lam: np.ndarray) -> np.ndarray:
        """Upper tail ``1 - Phi(lam)``."""
        return ndtr(-np.asarray(lam, dtype=float))

    def slope(self, lam: np.ndarray) -> np.ndarray:
        """Magnitude of the derivative, the normal density ``phi(lam)``."""
        return _density(np.asarray(lam, dtype=float))

    def slope_derivative(self, lam: np.ndarray) -> np.ndarray:
        """Differentiate :meth:`slope`: ``-lam phi(lam)``."""
        lam = np.asarray(lam, dtype=float)
        return -lam * _density(lam)

    def lam_for_risk(self, risk: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`risk` on ``(0, 1/2]``: the upper quantile ``Phi^-1(1 - risk)``."""
        return -ndtri(np.asarray(risk, dtype=float))

    def slope_inverse(self, y: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Invert ``phi(lam) = y`` exactly, ``sqrt(-2 log(y sqrt(2 pi)))`` (``guess`` unused)."""
        y = np.maximum(np.asarray(y, dtype=float), 1e-300)
        return np.sqrt(np.maximum(-2.0 * np.log(y * np.sqrt(2.0 * np.pi)), 0.0))


def _density(lam: np.ndarray) -> np.ndarray:
    """Evaluate the normal density ``exp(-lam^2 / 2) / sqrt(2 pi)`` (scipy.stats.norm's)."""
    return np.exp(-lam ** 2 / 2.0) / _SQRT_2PI


_SQRT_2PI = math.sqrt(2.0 * math.pi)
BOUND = Gaussian()
