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
Sample-certified plans: the surrogate that shapes them and the bound that certifies them.

The ``sampled`` method does not certify with a tail formula. Its plans are shaped by a
Gaussian-shaped surrogate ``r(lam) = 1 - Phi(lam)`` at a level ``alpha'`` that calibration
draws set, and certified by fresh draws of ``B(k)``: the one-sided Clopper-Pearson upper
bound (:func:`clopper_pearson_upper`) on the plan's joint violation probability (or, for a
receding horizon that carries its risk, on step 1 and on steps 2 .. K apart, summed), at
confidence ``1 - beta / (P J)`` for ``P`` parts and ``J`` candidate plans checked on the same
draws. The sum is at most ``alpha`` for a certified plan; it bounds the joint violation
probability with probability at least ``1 - beta`` over the draws, under the random model the
draws come from.
The search itself is :mod:`ccoc_ros.solvers.sampled.search`.
"""

from __future__ import annotations

import math

from ccoc_ros.bounds.gaussian import Gaussian
from ccoc_ros.errors import BoundError
from scipy.special import betainccinv


class SampledSurrogate(Gaussian):
    """``1 - Phi(lam)`` as a shape only, for any model: the certificate is the samples'."""

    name = 'sampled'
    gaussian_only = False
    sample_certified = True

    alpha_max = 1.0     # the samples certify any level below 1 (its risk is only a shape)
    label = 'the sampled method'


def clopper_pearson_upper(violations: int, samples: int, beta: float) -> float:
    """
    One-sided Clopper-Pearson upper bound on a probability, at confidence ``1 - beta``.

    With ``violations`` of ``samples`` independent trials, the true probability is at most the
    bound with probability at least ``1 - beta`` over the trials (exact, not asymptotic): the
    ``1 - beta`` quantile of ``Beta(violations + 1, samples - violations)``.

    Parameters
    ----------
    violations : int
        Trials that violated, ``0 <= violations <= samples``.
    samples : int
        Trials, >= 1.
    beta : float
        Error probability, in ``(0, 1)``.

    Returns
    -------
    float
        The bound, in ``(0, 1]``.

    """
    k, n = int(violations), int(samples)
    if n < 1 or not 0 <= k <= n or not 0.0 < beta < 1.0:
        raise BoundError('samples', f'need 0 <= violations <= samples, samples >= 1 and '
                         f'0 < beta < 1, got {k}, {n}, {beta!r}')
    if k == n:
        return 1.0
    if k == 0:      # closed form: 1 - beta^(1/n)
        return float(-math.expm1(math.log(beta) / n))
    # the upper beta quantile, inverted in the tail (ppf(1 - beta) rounds): scipy.stats.beta.isf
    # calls the same Boost routine with ~0.1 ms of argument checks around it
    return float(betainccinv(k + 1, n - k, beta))


def draws_needed(alpha: float, beta: float, parts: int = 1) -> int:
    """
    Fewest draws for which a plan with no violation can be certified at ``alpha``.

    With ``parts`` bounds at confidence ``1 - beta / parts`` each, summed: the least ``n`` with
    ``parts (1 - (beta / parts)^(1/n)) <= alpha``; for one part, ``n >= ln beta / ln(1 -
    alpha)``.

    Parameters
    ----------
    alpha : float
        Level to certify, in ``(0, 1)``.
    beta : float
        Error probability, in ``(0, 1)``.
    parts : int
        Bounds summed (steps of the horizon).

    Returns
    -------
    int

    """
    share = min(alpha / parts, 1.0 - 1e-16)
    n = math.ceil(math.log(beta / parts) / math.log1p(-share))
    while n > 1 and parts * -math.expm1(math.log(beta / parts) / (n - 1)) <= alpha:
        n -= 1
    while parts * -math.expm1(math.log(beta / parts) / n) > alpha:
        n += 1
    return n


BOUND = SampledSurrogate()
