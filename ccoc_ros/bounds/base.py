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
The tail-bound protocol: what ACS needs to know of a one-sided bound, and shared machinery.

A tail bound turns an individual chance constraint into ``E + lam * std <= h``: its risk
``r(lam)`` is an upper bound on ``P(g - E[g] >= lam * Std[g])``, decreasing and convex on
``lam >= lam_min``. A new bound subclasses :class:`TailBound` in a module of its own and is
named in the registry of :mod:`ccoc_ros.bounds`.
"""

from __future__ import annotations

import abc
from typing import ClassVar

from ccoc_ros.errors import BoundError
import numpy as np


class TailBound(abc.ABC):
    """
    One-sided tail bound ``r(lam)``, used exactly by every lambda-step (no tangent lines).

    Subclasses set the class attributes and implement the five array functions; every array
    argument and result has shape ``(M,)`` (one entry per half-space) or is a scalar array.

    Attributes
    ----------
    name : str
        Registry key, also the ``method`` name of the ACS that uses it (``'vp'``).
    lam_min : float
        Smallest multiplier for which the bound holds and is convex.
    gaussian_only : bool
        True when the bound is exact only for Gaussian ``G x(k)`` (refused for other models).
    tail : tuple of float or None
        ``(c, k)`` with ``-r'(lam) ~ c lam^-3`` and ``r(lam) ~ k lam^-2`` for large ``lam``;
        the improved lambda-step starts its Newton search from it. None: no such tail.
    convex_start : float
        Where the convex branch of the slope magnitude ``-r'`` starts (its peak).
    sample_certified : bool
        True for a surrogate whose plans are certified by samples, not by ``r`` (the
        ``sampled`` method): its risk is never a certificate.

    """

    name: ClassVar[str]
    lam_min: ClassVar[float]
    gaussian_only: ClassVar[bool] = False
    tail: ClassVar[tuple[float, float] | None] = None
    convex_start: ClassVar[float] = 0.0
    sample_certified: ClassVar[bool] = False

    @property
    def value(self) -> str:
        """Registry name (kept so that bounds print like the options they are)."""
        return self.name

    @property
    def max_risk(self) -> float:
        """Risk at ``lam_min``: no single half-space may be given more."""
        return float(self.risk(np.array(self.lam_min)))

    @property
    def alpha_max(self) -> float:
        """
        Give the least joint risk level refused: 1.

        The paper assumes ``alpha <`` :attr:`max_risk` (VP: 1/6) only so that its
        ``lam >= lam_min`` is implied; here ``lam_i >= lam_min`` is part of every certificate
        and of every solve, so any level in ``(0, 1)`` is accepted.
        """
        return 1.0

    @property
    def alpha_limit(self) -> str:
        """Upper end of the admissible joint risk level, as printed in errors."""
        return f'{self.alpha_max:.6g}'

    @property
    def label(self) -> str:
        """Name the bound in an error about alpha (``'vp bound'``)."""
        return f'{self.name} bound'

    @abc.abstractmethod
    def risk(self, lam: np.ndarray) -> np.ndarray:
        """
        Tail probability bound ``r(lam)``.

        Parameters
        ----------
        lam : ndarray, shape (M,)
            Multipliers (standard deviations from the mean).

        Returns
        -------
        ndarray, shape (M,)

        """

    @abc.abstractmethod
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

    @abc.abstractmethod
    def slope_derivative(self, lam: np.ndarray) -> np.ndarray:
        """Differentiate :meth:`slope` in ``lam`` (negative on the convex branch; shapes as it)."""

    @abc.abstractmethod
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

    @abc.abstractmethod
    def slope_inverse(self, y: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """
        Multiplier ``lam`` on the convex branch where ``-r'(lam) = y``.

        Larger ``y`` than the peak of the slope maps to :attr:`convex_start`.

        Parameters
        ----------
        y : ndarray, shape (M,)
            Positive slope magnitudes.
        guess : ndarray, shape (M,), optional
            Starting point of an iterative inverse (e.g. the previous answer).

        Returns
        -------
        ndarray, shape (M,)

        """

    @property
    def compiled_tail(self) -> tuple[str, float, float] | None:
        """
        Name the closed form by which the compiled Newton phases know this tail, if any.

        ``('rational', a, b)`` for ``a / (b (lam^2 + 1))``, ``('gaussian', 0, 0)`` for ``1 -
        Phi(lam)``; ``None`` (the default) runs the numpy phases, which take any bound.
        """
        return None

    def check_alpha(self, alpha: float, field: str = 'alpha') -> None:
        """
        Reject a joint risk level the bound cannot certify.

        A bound with another domain sets :attr:`alpha_max` (and :attr:`label`, the name in the
        error) instead of overriding this.

        Parameters
        ----------
        alpha : float
            Joint violation probability asked for.
        field : str
            Name of the field reported in the error.

        Raises
        ------
        BoundError
            If ``alpha`` is not in ``(0, alpha_max)`` (for VP: ``alpha < 1/6``).

        """
        if not np.isfinite(alpha) or alpha <= 0.0 or alpha >= self.alpha_max:
            raise BoundError(field, f'{self.label} needs 0 < alpha < {self.alpha_limit}, '
                             f'got {alpha!r}')

    def least_lam(self, alpha: float) -> float:
        """
        Smallest multiplier any allocation certified at ``alpha`` can give a half-space.

        Each half-space's risk alone is at most the total: ``r(lam_i) <= alpha``, so
        ``lam_i >= max(lam_min, r^-1(alpha))``.

        Parameters
        ----------
        alpha : float
            Joint violation probability allowed.

        Returns
        -------
        float

        """
        return max(self.lam_min, float(self.lam_for_risk(np.array(alpha))))

    def __repr__(self) -> str:
        """Show the bound by its registry name."""
        return f'<tail bound {self.name!r}>'


class RationalTailBound(TailBound):
    """
    Bounds of the form ``r(lam) = a / (b (lam^2 + 1))`` (Vysochanskij-Petunin, Cantelli).

    Subclasses set ``numerator`` ``a`` and ``denominator`` ``b``; the slope, its derivative,
    both inverses and the tail constants follow in closed form or by a safeguarded Newton
    iteration. The array functions take and return what :class:`TailBound` documents.
    """

    numerator: ClassVar[float]
    denominator: ClassVar[float]
    convex_start: ClassVar[float] = float(1.0 / np.sqrt(3.0))

    @property
    def _scale(self) -> float:
        return 2.0 * self.numerator / self.denominator

    @property
    def tail(self) -> tuple[float, float]:  # type: ignore[override]
        """``(c, k)`` of ``-r' ~ c lam^-3``, ``r ~ k lam^-2``."""
        return self._scale, self.numerator / self.denominator

    @property
    def compiled_tail(self) -> tuple[str, float, float]:
        """``('rational', a, b)``: see :attr:`TailBound.compiled_tail`."""
        return 'rational', float(self.numerator), float(self.denominator)

    def risk(self, lam: np.ndarray) -> np.ndarray:
        """Tail probability bound ``a / (b (lam^2 + 1))`` (0 where ``lam^2`` overflows)."""
        lam = np.asarray(lam, dtype=float)
        with np.errstate(over='ignore'):
            return self.numerator / (self.denominator * (lam * lam + 1.0))

    def slope(self, lam: np.ndarray) -> np.ndarray:
        """Magnitude of the derivative, ``2 a lam / (b (lam^2 + 1)^2)``."""
        lam = np.asarray(lam, dtype=float)
        with np.errstate(over='ignore', invalid='ignore'):
            return np.where(np.abs(lam) < 1e100, self._scale * lam / (lam * lam + 1.0) ** 2, 0.0)

    def slope_derivative(self, lam: np.ndarray) -> np.ndarray:
        """Differentiate :meth:`slope`: ``2 a (1 - 3 lam^2) / (b (lam^2 + 1)^3)``."""
        lam = np.asarray(lam, dtype=float)
        with np.errstate(over='ignore', invalid='ignore'):
            lam2 = lam * lam
            value = self._scale * (1.0 - 3.0 * lam2) / (lam2 + 1.0) ** 3
            return np.where(np.abs(lam) < 1e100, value, 0.0)

    def lam_for_risk(self, risk: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`risk`: ``sqrt(a / (b risk) - 1)``."""
        risk = np.asarray(risk, dtype=float)
        return np.sqrt(np.maximum(self.numerator / (self.denominator * risk) - 1.0, 0.0))

    def slope_inverse(self, y: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Invert the slope on the convex branch by Newton steps in ``log lam``."""
        y = np.maximum(np.asarray(y, dtype=float), 1e-300)
        scale = self._scale
        start = self.convex_start
        at_start = y >= self.slope(np.array(start))
        log_y = np.log(y)
        # Newton on psi(t) = log g(e^t) - log y, t = log lam: psi is concave and decreasing on
        # the convex branch, so the iterates converge monotonically after the first step.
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
