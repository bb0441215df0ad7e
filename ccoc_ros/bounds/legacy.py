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
One-sided tail bounds that turn an individual chance constraint into ``E + lam * std <= h``.

Each bound gives the risk ``r(lam)``, an upper bound on ``P(g - E[g] >= lam * Std[g])``, which is
decreasing and convex on ``lam >= lam_min``. The risk function is used exactly (no tangent-line
approximation); its inverse and derivative are closed forms or scipy.stats calls.
"""

from __future__ import annotations

import enum

from ccoc_ros.errors import BoundError
import numpy as np
from scipy.stats import norm


class TailBound(enum.Enum):
    """Available tail bounds."""

    VP = 'vp'
    """One-sided Vysochanskij-Petunin (unimodal): ``4 / (9 (lam^2 + 1))``, ``lam >= sqrt(5/3)``."""

    CANTELLI = 'cantelli'
    """Cantelli (any finite variance): ``1 / (lam^2 + 1)``, ``lam >= 1 / sqrt(3)``."""

    GAUSSIAN = 'gaussian'
    """Exact Gaussian quantile: ``1 - Phi(lam)``, ``lam >= 0``."""

    @property
    def lam_min(self) -> float:
        """Smallest multiplier for which the bound holds and is convex."""
        return _LAM_MIN[self]

    @property
    def max_risk(self) -> float:
        """Risk at ``lam_min``: no single half-space may be given more."""
        return float(self.risk(np.array(self.lam_min)))

    def risk(self, lam: np.ndarray) -> np.ndarray:
        """
        Tail probability bound.

        Parameters
        ----------
        lam : ndarray, shape (M,)
            Multipliers (standard deviations from the mean).

        Returns
        -------
        ndarray, shape (M,)

        """
        lam = np.asarray(lam, dtype=float)
        if self is TailBound.VP:
            return 4.0 / (9.0 * (lam * lam + 1.0))
        if self is TailBound.CANTELLI:
            return 1.0 / (lam * lam + 1.0)
        return norm.sf(lam)

    def slope(self, lam: np.ndarray) -> np.ndarray:
        """
        Magnitude of the derivative, ``-d r / d lam`` (positive, decreasing in ``lam``).

        Parameters
        ----------
        lam : ndarray, shape (M,)
            Multiplier of each half-space (standard deviations).

        Returns
        -------
        ndarray, shape (M,)

        """
        lam = np.asarray(lam, dtype=float)
        if self is TailBound.GAUSSIAN:
            return norm.pdf(lam)
        scale = 8.0 / 9.0 if self is TailBound.VP else 2.0
        return scale * lam / (lam * lam + 1.0) ** 2

    def slope_derivative(self, lam: np.ndarray) -> np.ndarray:
        """
        Differentiate :meth:`slope` with respect to ``lam`` (negative on the convex branch).

        Parameters
        ----------
        lam : ndarray, shape (M,)
            Multiplier of each half-space (standard deviations).

        Returns
        -------
        ndarray, shape (M,)

        """
        lam = np.asarray(lam, dtype=float)
        if self is TailBound.GAUSSIAN:
            return -lam * norm.pdf(lam)
        scale = 8.0 / 9.0 if self is TailBound.VP else 2.0
        lam2 = lam * lam
        return scale * (1.0 - 3.0 * lam2) / (lam2 + 1.0) ** 3

    def lam_for_risk(self, risk: np.ndarray) -> np.ndarray:
        """
        Inverse of :meth:`risk`: the multiplier that spends exactly ``risk``.

        Parameters
        ----------
        risk : ndarray, shape (M,)
            Values in ``(0, max_risk]``.

        Returns
        -------
        ndarray, shape (M,)

        """
        risk = np.asarray(risk, dtype=float)
        if self is TailBound.VP:
            return np.sqrt(np.maximum(4.0 / (9.0 * risk) - 1.0, 0.0))
        if self is TailBound.CANTELLI:
            return np.sqrt(np.maximum(1.0 / risk - 1.0, 0.0))
        return norm.isf(risk)

    def check_alpha(self, alpha: float, field: str = 'alpha') -> None:
        """
        Reject a joint risk level the bound cannot certify.

        Raises
        ------
        BoundError
            If ``alpha`` is not in ``(0, max_risk)`` (for VP: ``alpha < 1/6``).

        """
        if not np.isfinite(alpha) or alpha <= 0.0 or alpha >= self.max_risk:
            limit = '1/6' if self is TailBound.VP else f'{self.max_risk:.6g}'
            raise BoundError(field, f'{self.value} bound needs 0 < alpha < {limit}, got {alpha!r}')


_LAM_MIN = {
    TailBound.VP: float(np.sqrt(5.0 / 3.0)),
    TailBound.CANTELLI: float(1.0 / np.sqrt(3.0)),
    TailBound.GAUSSIAN: 0.0,
}


def parse_bound(value: str | TailBound, field: str = 'bound') -> TailBound:
    """Turn a name into a :class:`TailBound`, naming the accepted values on error."""
    if isinstance(value, TailBound):
        return value
    try:
        return TailBound(str(value).lower())
    except ValueError:
        accepted = ', '.join(b.value for b in TailBound)
        raise BoundError(field, f'unknown bound {value!r}; expected one of {accepted}') from None


def slope_inverse(bound: TailBound, y: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
    """
    Multiplier ``lam`` on the convex branch where ``-r'(lam) = y``.

    The convex branch starts where the slope magnitude peaks (``1/sqrt(3)`` for VP and
    Cantelli, ``0`` for Gaussian); larger ``y`` than the peak maps to that start.

    Parameters
    ----------
    bound : TailBound
        Tail bound turning a std into a risk.
    y : ndarray, shape (M,)
        Positive slope magnitudes.
    guess : ndarray, shape (M,), optional
        Starting point for the Newton iteration (e.g. the previous answer).

    Returns
    -------
    ndarray, shape (M,)

    """
    y = np.maximum(np.asarray(y, dtype=float), 1e-300)
    if bound is TailBound.GAUSSIAN:
        return np.sqrt(np.maximum(-2.0 * np.log(y * np.sqrt(2.0 * np.pi)), 0.0))
    scale = 8.0 / 9.0 if bound is TailBound.VP else 2.0
    start = 1.0 / np.sqrt(3.0)
    at_start = y >= bound.slope(np.array(start))
    log_y = np.log(y)
    # Newton on psi(t) = log g(e^t) - log y, t = log lam: psi is concave and decreasing on the
    # convex branch, so the iterates converge monotonically after the first step.
    lam = np.cbrt(scale / y) if guess is None else np.array(guess, dtype=float)
    t_start, t_top = np.log(start), np.log(1e8)   # callers clip far below 1e8
    t = np.log(np.minimum(np.maximum(lam, start), 1e8))
    for _ in range(60):
        e2 = np.exp(2.0 * t)
        val = np.log(scale) + t - 2.0 * np.log1p(e2) - log_y
        der = 1.0 - 4.0 * e2 / (e2 + 1.0)
        with np.errstate(divide='ignore', invalid='ignore'):
            new = np.where(der < 0.0, t - val / der, t_start)
        new = np.minimum(np.maximum(new, t_start), t_top)
        new[at_start] = t_start
        if np.all(np.abs(new - t) <= 1e-13):
            t = new
            break
        t = new
    return np.exp(t)
