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
from typing import Any, Sequence

from ccoc_ros.bounds.sampled import draws_needed
from ccoc_ros.errors import CcocError
from ccoc_ros.model.dynamics import transition_products
from ccoc_ros.model.problem import InputSet, InputSetKind, Scenario
from ccoc_ros.solvers.compiled import compile_problem, CompiledProblem
from ccoc_ros.solvers.result import Solution
from ccoc_ros.solvers.sampled.draws import draw_key
from ccoc_ros.solvers.sampled.search import LADDER, solve_sampled
import numpy as np
import scipy.special

#: Fewest observations per axis an estimate is made of.
MIN_OBSERVATIONS = 5
#: Level of the dip tests (all axes together, Bonferroni) below which unimodality is in doubt.
DIP_LEVEL = 0.05
#: Fewest calibration rows of a plan certified on observed multipliers (resampled; as many as
#: the validation rows otherwise: the candidates' margins are in the calibration's standard
#: errors, which must not be far below the validation's own spread or candidates fail it).
CALIBRATION_ROWS = 200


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
        The dip test does not reject unimodality of any axis (at :data:`DIP_LEVEL` ``/ p``).
    values : tuple of ndarray
        The observations of each axis it was made of.

    """

    mean: np.ndarray
    radius: np.ndarray
    variance: np.ndarray
    sample_variance: np.ndarray
    count: np.ndarray
    since: int
    delta: float
    unimodal: bool
    values: tuple[np.ndarray, ...] = ()

    def point(self, tail: Scenario) -> Scenario:
        """
        Build the remaining-horizon problem of a world that is the estimate itself.

        Parameters
        ----------
        tail : Scenario
            The remaining horizon (a box input set).

        Returns
        -------
        Scenario
            :func:`widened` with the sample means and variances, no margin, the full box.

        """
        return widened(tail, replace(self, radius=np.zeros_like(self.radius),
                                     variance=self.sample_variance), np.full(tail.m, np.inf))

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
        radius[axis] = float(scipy.special.stdtrit(n - 1, 1.0 - each / 2.0) * np.sqrt(s2 / n))
        variance[axis] = _variance_bound(x, s2, each)
        point[axis] = s2
        count[axis] = n
        if n >= 10:
            import diptest
            unimodal = unimodal and float(diptest.diptest(x)[1]) >= DIP_LEVEL / p
    return Estimate(mean, radius, variance, point, count.astype(int), since, float(delta),
                    unimodal, tuple(np.asarray(v, dtype=float) for v in values))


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
    chi2 = (n - 1) * s2 / (2.0 * float(scipy.special.gammaincinv((n - 1) / 2.0, each)))
    z = float(scipy.special.ndtri(1.0 - each))
    if n <= z + 1.0 or s2 <= 0.0:
        return chi2
    trim = min(0.25, 1.0 / (2.0 * np.sqrt(n - 4.0)))
    centred = x - trimmed_mean(x, trim)
    kurtosis = n * float(np.sum(centred ** 4)) / float(np.sum(centred ** 2)) ** 2
    c = n / (n - z)
    se = c * np.sqrt(max(kurtosis - (n - 3.0) / n, 0.0) / (n - 1.0))
    return max(chi2, float(c * s2 * np.exp(z * se)))


def trimmed_mean(x: np.ndarray, proportion: float) -> float:
    """
    Give the mean of ``x`` without its ``int(proportion * n)`` smallest and largest values.

    ``scipy.stats.trim_mean``'s definition and algorithm (a partition about both cuts) without
    its argument handling, which cost ~1 ms a call: five times the rest of an estimate.

    Parameters
    ----------
    x : ndarray, shape (n,)
        The observations (n >= 1).
    proportion : float
        Share cut off each end, in [0, 0.5).

    Returns
    -------
    float

    """
    cut = int(proportion * x.size)
    return float(np.mean(np.partition(x, (cut, x.size - cut - 1))[cut:x.size - cut]))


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


def observed_draws(values: Sequence[np.ndarray], horizon: int, k: int) -> np.ndarray:
    """
    Arrange observed multipliers as draws of the re-plan at step ``k``, each used once.

    Every transition belongs to one block of ``horizon`` by its number alone (a cycle of
    ``N (N + 1) / 2`` slots, of which block ``j`` owns ``N - j``: every re-plan of an episode
    gets about as many rows); the re-plan at step ``k`` reads only block ``k``'s values, row
    ``r`` step ``t`` its ``r (N - k) + t``-th in the order observed. No value is in two rows,
    and no re-plan of an episode reads another's block: the rows of step ``k`` played no part
    in the plans flown before it. Which transitions a block holds does not depend on any
    value (each value is drawn after the command that reveals it), so a block's values in
    order are independent draws; only how many there are depends on which axes were fired.

    Parameters
    ----------
    values : sequence of ndarray, shape (count, 2)
        ``values[l]``: the ``(transition, multiplier)`` pairs of axis ``l`` set aside to
        certify on (:meth:`.ModelCheck.observed` with ``when``), in the order observed.
    horizon, k
        As in :func:`~ccoc_ros.solvers.sampled.draws.replan_draws`.

    Returns
    -------
    ndarray, shape (S, N - k, p)
        ``S`` the fewest whole rows any axis's block holds (possibly 0).

    """
    total = horizon * (horizon + 1) // 2
    first = horizon * k - k * (k - 1) // 2             # sum_{j < k} (N - j)
    steps = horizon - k
    blocks = []
    for pairs in values:
        slot = (np.asarray(pairs[:, 0], dtype=np.int64) // 2) % total
        blocks.append(pairs[(slot >= first) & (slot < first + steps), 1])
    count = min(b.size for b in blocks) // steps if blocks else 0
    return np.stack([b[:count * steps].reshape(count, steps) for b in blocks], axis=2)


def solve_widened(tail: Scenario, est: Estimate, rest: np.ndarray | None, bound: str,
                  x: np.ndarray, alpha: float,
                  **options: Any) -> tuple[Solution, CompiledProblem, Scenario]:
    """
    Plan from ``x`` under :func:`widened`, the input reaches of :func:`reach_tries` in turn.

    Parameters
    ----------
    tail : Scenario
        The remaining horizon (a box input set).
    est : Estimate
        The observed law.
    rest : ndarray, shape (N - k, m), optional
        A plan of the remaining inputs (the first reach tried is its own, with room).
    bound : str
        ``vp`` or ``cantelli``.
    x : ndarray, shape (n,)
        The state planned from.
    alpha : float
        Joint violation level.
    **options
        ``allocation``, ``max_iterations``, ``time_limit``, ``split_first`` of the solves.

    Returns
    -------
    tuple of Solution, CompiledProblem and Scenario
        The first certified solve (else the last), its compiled problem and its problem.

    """
    for ubar in reach_tries(rest, tail.inputs.box()):
        planned = widened(tail, est, ubar)
        problem = compile_problem(planned)
        sol = problem.solve(method=bound, x0=x, alpha=alpha, **options)
        if sol.ok:
            break
    return sol, problem, planned


def solve_observed(tail: Scenario, est: Estimate, values: Sequence[np.ndarray], k: int,
                   x: np.ndarray, alpha: float,
                   **options: Any) -> tuple[Solution, CompiledProblem] | str:
    """
    Plan ``sampled`` from ``x``, certified on multipliers observed and set aside.

    The surrogate's moments are the estimate's point values (sample means and variances) and
    its calibration draws are resampled from the observations it was made of, *not* those set
    aside (with
    replacement, per axis; as many rows as validate, at least :data:`CALIBRATION_ROWS`):
    both only choose the candidates. The certificate is the sampled method's
    Clopper-Pearson bound on the rows :func:`observed_draws` gives step ``k``, every one of
    which validates: it rests on the world's multipliers being independent and identically
    distributed per axis, not on any normal-theory interval, and holds with probability
    ``1 - beta`` (the settings' ``confidence``) over the rows.

    Parameters
    ----------
    tail : Scenario
        The remaining horizon from step ``k`` (a box input set).
    est : Estimate
        The estimate of the observations *not* set aside (:attr:`Estimate.values`).
    values : sequence of ndarray, shape (count, 2)
        ``values[l]``: axis ``l``'s ``(transition, multiplier)`` pairs set aside.
    k : int
        Step planned for.
    x : ndarray, shape (n,)
        State at step ``k``.
    alpha : float
        Joint violation level of the plan.
    **options
        ``allocation``, ``confidence``, ``samples``, ``seed``, ``split_first``,
        ``max_iterations``, ``time_limit`` of the sampled solve.

    Returns
    -------
    tuple of Solution and CompiledProblem, or str
        The sample-certified plan and the problem it was solved on, or why there is none
        (too few rows, no candidate certified).

    """
    draws = observed_draws(values, tail.horizon + k, k)
    beta = (1.0 - options['confidence']) / len(LADDER)
    needed = draws_needed(alpha, beta, 2 if options.get('split_first') else 1)
    if draws.shape[0] < needed:
        return (f'{draws.shape[0]} rows of observed multipliers for step {k}; even with no '
                f'violation {needed} are needed')
    problem = compile_problem(est.point(tail))
    rng = np.random.default_rng(draw_key(options.get('seed'), 'observed', k, np.asarray(x)))
    size = max(CALIBRATION_ROWS, draws.shape[0])
    rows = np.stack([rng.choice(c, (size, tail.horizon)) for c in est.values], axis=2)
    try:
        sol = solve_sampled(problem, x0=x, alpha=alpha, draws=draws, calibration_draws=rows,
                            **options)
    except CcocError as exc:
        return f'{draws.shape[0]} rows of observed multipliers for step {k}: {exc}'
    if not sol.ok or sol.certificate != 'sampled':
        return (f'{draws.shape[0]} rows of observed multipliers for step {k}: '
                f'{sol.reason or sol.status.value}')
    return sol, problem
