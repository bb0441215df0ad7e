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
Re-certify from data (``on_model_rejected: widen``): a model of what was observed, and its margin.

Once the model check (:mod:`.model_check`) has rejected the random model, a plan certified
under it certifies nothing. ``widen`` plans under the multipliers the planner saw instead:

1. **Estimate** (:func:`estimate`). The multipliers observed since the change the detector
   located (the start of its leading window) give, per input axis ``l``, a mean ``m_l`` with
   a two-sided Student-t interval of half-width ``r_l`` and a one-sided upper bound ``v_l``
   on the variance (chi-square or, when the tails are heavy, kurtosis-adjusted), each at
   confidence ``1 - delta / (2 p)`` (so all of them hold together with probability
   ``1 - delta``), from at least :data:`MIN_OBSERVATIONS` observations per axis
   (every step's pooled: the world after the change is taken to be one law per axis).
   Hartigan's dip test (``diptest``) on them says whether unimodality, which VP needs, is in
   doubt; then the bound is Cantelli's, which does not need it.
2. **Widen** (:func:`widened`). VP and Cantelli bound a half-space by the mean and standard
   deviation of ``g^T x(t)``, which for a fixed plan is affine in the multipliers: its
   standard deviation grows with each variance, and its mean moves by at most
   ``sum_{j < t} sum_l r_l |u_{j,l}| |g^T Phi(t, j+1) b_l(j)|`` when each mean is off by at
   most ``r_l``. The plan is made under the model of means ``m`` and variances ``v``, with every
   right-hand side lowered by that margin computed with ``|u_{j,l}| <= ubar_l``, and with the
   input box cut to ``[-ubar, ubar]`` so that the plan cannot exceed it. Its certificate then
   holds for every law of the world whose means lie within the intervals and whose
   variances lie below the bounds (and, for VP, whose half-space functions are unimodal).

What it rests on, stated where it is printed: the world's multipliers after the change are
independent, and identically distributed per axis (a world that departs only from step ``k``
of every episode is a mixture of two laws: the dip test then doubts unimodality and the bound
is Cantelli's, whose interval does not cover either mean; it stays conservative there by the
mixture's variance, which is not a guarantee) (the intervals are normal-theory ones:
approximate for a law far from normal and few observations), the window the detector chose
is taken as given (its selection is not corrected for), and ``delta`` is booked with the
step's risk (:mod:`.books`: a union bound over the re-plans that use an estimate).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence

from ccoc_ros.model.dynamics import transition_products
from ccoc_ros.model.problem import InputSet, InputSetKind, Scenario
import numpy as np
import scipy.stats

#: Fewest observations per axis an estimate is made of.
MIN_OBSERVATIONS = 5
#: Level of the dip test below which unimodality is taken to be in doubt.
DIP_LEVEL = 0.05


@dataclass(frozen=True)
class Estimate:
    """
    What the observed multipliers say of the world's law, per axis, with confidence bounds.

    Attributes
    ----------
    mean : ndarray, shape (p,)
        Sample mean of each axis's multipliers.
    radius : ndarray, shape (p,)
        Half-width of its Student-t interval.
    variance : ndarray, shape (p,)
        Chi-square upper confidence bound on the variance.
    sample_variance : ndarray, shape (p,)
        The variance's point estimate (unbiased sample variance).
    count : ndarray of int, shape (p,)
        Observations of each axis.
    since : int
        The transition the observations start at (the detector's change).
    delta : float
        Probability that some interval or bound fails (under the stated assumptions).
    unimodal : bool
        The dip test does not reject unimodality of any axis (at :data:`DIP_LEVEL`).

    """

    mean: np.ndarray
    radius: np.ndarray
    variance: np.ndarray
    sample_variance: np.ndarray
    count: np.ndarray
    since: int
    delta: float
    unimodal: bool

    def describe(self) -> str:
        """Say the estimate in one line."""
        axes = ', '.join(f'{m:.4g} +- {r:.2g} (sd <= {np.sqrt(v):.2g}, n={n})' for m, r, v, n in
                         zip(self.mean, self.radius, self.variance, self.count))
        return (f'multipliers since transition {self.since}: {axes}; confidence '
                f'{1 - self.delta:g}'
                + ('' if self.unimodal else '; unimodality in doubt (Cantelli)'))


def estimate(values: Sequence[np.ndarray], since: int, delta: float) -> Estimate | str:
    """
    Estimate the multipliers' law of each axis from observations (or say why not).

    Parameters
    ----------
    values : sequence of ndarray
        ``values[l]``: the observed multipliers of axis ``l`` (every step's).
    since : int
        The transition they start at.
    delta : float
        Failure probability of all the bounds together, in (0, 1).

    Returns
    -------
    Estimate or str
        The estimate, or why there is none (too few observations of an axis).

    """
    p = len(values)
    each = delta / (2 * p)
    mean, radius, variance, point, count = (np.zeros(p) for _ in range(5))
    unimodal = True
    for axis in range(p):
        x = np.asarray(values[axis], dtype=float)
        n = x.size
        if n < MIN_OBSERVATIONS:
            return (f'too few observations to widen: axis {axis} has {n} since transition '
                    f'{since} (at least {MIN_OBSERVATIONS})')
        s2 = float(np.var(x, ddof=1))
        mean[axis] = float(np.mean(x))
        radius[axis] = float(scipy.stats.t.ppf(1.0 - each / 2.0, n - 1) * np.sqrt(s2 / n))
        variance[axis] = _variance_bound(x, s2, each)
        point[axis] = s2
        count[axis] = n
        if n >= 10:
            import diptest
            unimodal = unimodal and float(diptest.diptest(x)[1]) >= DIP_LEVEL
    return Estimate(mean, radius, variance, point, count.astype(int), since, float(delta),
                    unimodal)


def _variance_bound(x: np.ndarray, s2: float, each: float) -> float:
    """
    Bound a variance from above at confidence ``1 - each``, allowing for heavy tails.

    The larger of the normal-theory chi-square bound and Bonett's (2006) kurtosis-adjusted
    one (log scale, the kurtosis estimated about a trimmed mean): the chi-square bound alone
    holds for normal data but misses far more often than stated when the law's tails are
    heavier (a Laplace law, 300 observations: 0.126 against 0.033; with the adjustment 0.051).

    Parameters
    ----------
    x : ndarray, shape (n,)
        The observations.
    s2 : float
        Their sample variance.
    each : float
        Probability that the bound fails, in (0, 1).

    Returns
    -------
    float
        The bound (0 when every observation is the same).

    """
    n = x.size
    chi2 = (n - 1) * s2 / float(scipy.stats.chi2.ppf(each, n - 1))      # one-sided
    z = float(scipy.stats.norm.ppf(1.0 - each))
    if n <= z + 1.0 or s2 <= 0.0:
        return chi2
    trim = min(0.25, 1.0 / (2.0 * np.sqrt(n - 4.0)))
    centred = x - float(scipy.stats.trim_mean(x, trim))
    kurtosis = n * float(np.sum(centred ** 4)) / float(np.sum(centred ** 2)) ** 2
    c = n / (n - z)
    se = c * np.sqrt(max(kurtosis - (n - 3.0) / n, 0.0) / (n - 1.0))
    return max(chi2, float(c * s2 * np.exp(z * se)))


def margins(tail: Scenario, radius: np.ndarray, ubar: np.ndarray) -> list[np.ndarray]:
    """
    Give each half-space's largest move of the mean from the means' uncertainty.

    Parameters
    ----------
    tail : Scenario
        The remaining horizon (a column-multiplier model: ``B_l = b_l e_l^T``).
    radius : ndarray, shape (p,)
        Half-widths of the means' intervals.
    ubar : ndarray, shape (m,)
        Largest ``|u_l|`` of any step.

    Returns
    -------
    list of ndarray
        ``margins[t-1]``, shape (q_t,): of the half-spaces of target step ``t``.

    """
    cols = tail.model.columns()                                # (N, n, p): b_l(j)
    assert cols is not None                    # the model check widens column multipliers
    phi = transition_products(tail.a)                          # phi[t, j] = A(t-1) .. A(j)
    out = []
    for t, g in enumerate(tail.g, start=1):
        total = np.zeros(g.shape[0])
        for j in range(t):
            reach = g @ phi[t, j + 1] @ cols[j]                # (q, p): g^T Phi(t, j+1) b_l(j)
            total += np.abs(reach) @ (radius * ubar)
        out.append(total)
    return out


def widened(tail: Scenario, est: Estimate, ubar: np.ndarray) -> Scenario:
    """
    Build the remaining-horizon problem certified against the estimate's worst case.

    Parameters
    ----------
    tail : Scenario
        The remaining horizon under the scenario's model (a box input set).
    est : Estimate
        The observed multipliers' law (the same at every step).
    ubar : ndarray, shape (m,)
        Largest ``|u_l|`` the plan may use (at most the box's).

    Returns
    -------
    Scenario
        Means ``est.mean``, variances ``est.variance``, right-hand sides lowered by
        :func:`margins`, input box cut to ``[-ubar, ubar]``.

    """
    lower, upper = tail.inputs.box()
    lo, hi = np.maximum(lower, -ubar), np.minimum(upper, ubar)
    model = tail.model
    horizon, p = model.mean.shape
    cov = np.zeros((horizon, p, p))
    cov[:, np.arange(p), np.arange(p)] = est.variance
    widened_model = replace(model, mean=np.tile(est.mean, (horizon, 1)), cov=cov,
                            gaussian=False, log_concave=False, laws=None,
                            description=f'widened: {est.describe()}')
    reach = np.maximum(np.abs(lo), np.abs(hi))
    h = tuple(hk - mk for hk, mk in zip(tail.h, margins(tail, est.radius, reach)))
    return replace(tail, model=widened_model, h=h,
                   inputs=InputSet(InputSetKind.BOX, lower=lo, upper=hi),
                   name=f'{tail.name} (widened)')


def reach_tries(plan: np.ndarray | None, box: tuple[np.ndarray, np.ndarray]) -> list[np.ndarray]:
    """
    Give the input reaches ``ubar`` to try, smallest first.

    Parameters
    ----------
    plan : ndarray, shape (N - k, m), optional
        A plan of the remaining inputs (its largest ``|u|`` per axis, with room to grow: the
        margins grow with the reach, so the smallest reach that certifies is the best).
    box : tuple of ndarray
        The input box.

    Returns
    -------
    list of ndarray, shape (m,)
        ``1.25 max|u| + 1%`` of the box, then twice and four times that, then the box.

    """
    lower, upper = box
    full = np.maximum(np.abs(lower), np.abs(upper))
    if plan is None or not plan.size:
        return [full / 8.0, full / 4.0, full / 2.0, full]
    base = np.minimum(1.25 * np.max(np.abs(plan), axis=0) + 0.01 * full, full)
    tries = [base, np.minimum(2.0 * base, full), np.minimum(4.0 * base, full), full]
    return [t for i, t in enumerate(tries) if not any(np.array_equal(t, s) for s in tries[:i])]
