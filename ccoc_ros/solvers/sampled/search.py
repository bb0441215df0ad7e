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
The ``sampled`` method: spend the risk budget the user gave, certified by fresh draws of B(k).

A plan is **sample-certified** when a one-sided Clopper-Pearson upper bound on its joint
violation probability, at confidence ``1 - beta / J``, is at most ``alpha``; the bound is
computed on ``samples`` fresh draws of B(k) that played no part in choosing the plan, and ``J``
is the number of candidate plans that may be checked on them (a union bound over candidates).
Then, with probability at least ``1 - beta`` over the draws, the plan's joint violation
probability is at most its ``risk_bound``, under the random model the draws come from (the
scenario's, or recorded multipliers read as independent draws). For a receding horizon that
carries its risk (``split_first``) the horizon is certified in two parts, step 1 and steps
2 .. K, each at ``1 - beta / (2 J)``, and ``risk_bound`` is their sum: the step flown spends
its own part, the rest stays booked.

How a plan is found (measured on the paper cases and dispersed states, see the README): the
joint solve of :mod:`ccoc_ros.solvers.joint.default` with the Gaussian-shaped surrogate of
:mod:`ccoc_ros.bounds.sampled` at a level ``alpha'``, with ``alpha'`` set by a secant search on
*calibration* draws (drawn once for the compiled problem and calibration seed, kept as
float32: a campaign's episodes share the campaign's, as a node's re-plans share the node's) so
that the bound predicted for the validation draws, with a margin for the calibration's own
error, is just below ``alpha``; a receding horizon starts the search where its last re-plan's
ended (:class:`SearchHint`). The candidates are then checked on the *validation* draws, drawn
afresh for every solve from a stream keyed by the seed, the state and the level
(reproducible, and new for every re-plan; each episode of a campaign has a seed of its own).
The plan depends on the calibration draws and the state only, never on the validation draws,
so each certificate holds given the calibration. When no candidate passes, the best VP plan
is returned and the result says so.

Where the time goes (paper states, this 2-core machine, 4-13 ms a solve as its speed drifts,
1.2-1.3x the cvxpy port's VP solve of the same states in the same run, 2.2-2.8x before the
draws, starts and screening below): the validation draws, about a quarter (20 000 x N p values
by the exact bins of :mod:`ccoc_ros.model.bin_sampler`: one SFC64 uniform a value, drawn
inside one compiled pass); the two surrogate solves, a third (the second starts from the
first's plan: 8 Newton steps instead of 19-23; the first from the VP plan); the VP solve, a
tenth; the three checks, a sixth (one BLAS product each of only the rows some draw could
violate, 5-9 of the 32, on draws laid out coordinate-major in buffers kept per thread: a fresh
5-13 MB array per check cost milliseconds of page faults; a compiled fused count was no
faster). The whole solve runs on one BLAS thread (:mod:`ccoc_ros.solvers.threads`): with
numpy's two, a paper solve beside a BLAS-heavy process took 13-24 ms instead of 4.5-12. Drawing
the validation set on a second thread while the search runs gained nothing (the search is
Python between its compiled phases and holds the GIL).

A sample-certified plan is never returned when the VP plan of the same state and budget is
cheaper: the VP plan is solved too (about a millisecond; first, exactly as ``method='vp'``
solves it, so that it starts the first surrogate solve where no receding horizon's plan does:
11-14 Newton steps a surrogate solve on average instead of 15) and the cheaper of the two
certified plans comes back, with ``extra['chosen']`` saying which and why (the guard against
a surrogate solve that goes wrong, as the cold start of 49180dd did on Gaussian tails). Where
VP cannot certify the budget (alpha >= 1/6, or no VP plan), or where the model is not provably
unimodal (VP's assumption: independent log-concave multipliers), the sample-certified plan stands
alone.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
import time

from ccoc_ros.bounds import get_bound
from ccoc_ros.bounds.sampled import BOUND as SURROGATE, draws_needed
from ccoc_ros.errors import CcocError, ConfigError
from ccoc_ros.solvers.joint.default import solve_allocation
from ccoc_ros.solvers.paper.acs import acs_settings, AcsSettings
from ccoc_ros.solvers.parts import CompiledScenario
from ccoc_ros.solvers.result import Allocation, Method, Solution, Status
from ccoc_ros.solvers.sampled.draws import (  # noqa: F401 (the draws' names, re-exported)
    Check, check, DATA_CALIBRATION_SHARE, data_draws, draw_key, model_draws, part_bounds,
    parts_of, replan_draws, SampleDraws, stream)
from ccoc_ros.solvers.threads import one_blas_thread
import numpy as np
from scipy.special import ndtri

#: Margins, in standard errors of the calibration estimate, of the candidates checked in turn.
LADDER = (2.0, 5.0)
#: Calibration draws (drawn once per compiled problem and seed): as many as validate, at least
#: 20 000 (data: a quarter). 50 000 or 100 000 moved the mean cost of 40 dispersed beta states
#: by 0.03% and cost a millisecond more per check.
CALIBRATION_SHARE, CALIBRATION_MIN = 1.0, 20_000
#: The search stops when the predicted bound is within this share below alpha.
TOLERANCE = 0.03
#: Surrogate levels searched: the surrogate's risk stays below 1/2.
LEVEL_MIN, LEVEL_MAX = 1e-4, 0.49
MAX_SOLVES = 7


@dataclass(frozen=True)
class SearchHint:
    """
    Where the calibration search of an earlier solve ended: its first guess for the next.

    A receding horizon re-plans a similar problem at every step (one step shorter, a budget
    a little smaller): starting where the last search ended, with its slope, saves the one or
    two surrogate solves of a cold first guess. The plan found is checked as any other.

    Attributes
    ----------
    ratio : float
        Surrogate level over alpha of the plan chosen.
    slope : float
        Growth of the predicted bound with the level, in (0.3, 3).

    """

    ratio: float
    slope: float

    @classmethod
    def of(cls, solution: Solution) -> 'SearchHint | None':
        """Read the hint a sampled solve leaves in its extra (None from any other)."""
        extra = solution.extra
        level, alpha = extra.get('surrogate_alpha'), solution.alpha
        if level is None or not alpha or not math.isfinite(float(level)):
            return None
        return cls(float(level) / float(alpha), float(extra.get('search_slope', 1.0)))


def check_episode_draws(draws: np.ndarray, horizon: int, alpha: float, confidence: float,
                        parts: int) -> None:
    """
    Refuse recorded draws too few to certify an episode's first plan once shared out.

    Parameters
    ----------
    draws : ndarray, shape (S, N, p)
        Recorded multipliers of the whole horizon.
    horizon : int
        Steps of the episode (N): each re-plan gets ``S // N`` rows (:func:`replan_draws`).
    alpha : float
        The first plan's level.
    confidence : float
        ``1 - beta`` per plan.
    parts : int
        Bounds summed per plan (2: a receding horizon that carries its risk).

    Raises
    ------
    ConfigError
        Naming how many draws a re-plan and the episode need.

    """
    if draws.ndim != 3 or draws.shape[0] < horizon:
        raise ConfigError('draws', f'expected at least {horizon} recorded draws of shape (S, '
                          f'{horizon}, p), got {draws.shape}')
    per = draws.shape[0] // horizon
    needed = draws_needed(alpha, (1.0 - confidence) / len(LADDER), parts)
    rows = math.ceil(needed / (1.0 - DATA_CALIBRATION_SHARE)) + 1
    if per - max(1, round(DATA_CALIBRATION_SHARE * per)) < needed:
        raise ConfigError('draws', f'{draws.shape[0]} recorded draws give {per} to each of the '
                          f'{horizon} re-plans (each certifies on rows no other sees); alpha '
                          f'{alpha:g} at confidence {confidence:g} needs at least {rows} a '
                          f're-plan, {rows * horizon} for the episode')


@dataclass
class _Point:
    level: float
    solution: Solution
    p_hat: np.ndarray        # calibration estimate of each part's violation probability


class _Search:
    """The calibration search of one solve: surrogate solves at levels, their predictions."""

    def __init__(self, problem: CompiledScenario, x0: np.ndarray, alpha: float,
                 settings: AcsSettings,
                 calibration: SampleDraws, n_val: int, beta_each: float,
                 part: np.ndarray, hint: SearchHint | None = None,
                 start: np.ndarray | None = None) -> None:
        self.problem, self.x0, self.alpha, self.part = problem, x0, alpha, part
        self.start = start
        self.settings, self.cal = settings, calibration
        self.n_val, self.beta_each = n_val, beta_each
        self.points: list[_Point] = []
        self.solves = 0
        self.reasons: list[str] = []
        self.hint = hint
        #: Growth of the predicted bound with the level (the hint's, then learnt from points).
        self.slope = 1.0 if hint is None else min(max(hint.slope, 0.3), 3.0)

    def at(self, level: float) -> _Point | None:
        for p in self.points:
            if p.level == level:
                return p
        self.solves += 1
        # from the plan of the nearest level solved (8 Newton steps instead of 19-23), the
        # first from the receding horizon's last plan, shifted (5% fewer in the closed loop)
        near = self.start if not self.points else min(
            self.points, key=lambda p: abs(p.level - level)).solution.inputs
        settings = replace(self.settings, alpha=level, start=near)
        sol = solve_allocation(self.problem, settings)
        if not sol.ok or sol.inputs is None:
            self.reasons.append(f"alpha' {level:.4g}: {sol.status.value}")
            return None
        c = check(self.problem, sol.inputs, self.x0, self.cal, self.part)
        point = _Point(level, sol, c.per_part / c.samples)
        self.points.append(point)
        return point

    def predicted(self, point: _Point, margin: float) -> float:
        p = point.p_hat
        se = np.sqrt(np.maximum(p * (1.0 - p), 1.0 / self.cal.size) / self.cal.size)
        expected = np.minimum(np.ceil(self.n_val * (p + margin * se)), self.n_val)
        return float(np.sum(part_bounds(expected.astype(int), self.n_val, self.beta_each)))

    def candidate(self, margin: float) -> _Point | None:
        """
        Find the cheapest point whose predicted bound is at most alpha.

        Secant steps on the level (the predicted bound grows about as fast as the level), kept
        inside the bracket of the points already solved, aiming just below alpha; a level at
        which the surrogate finds no plan is followed by a larger one (more risk is easier).
        """
        alpha = self.alpha
        target = alpha * (1.0 - 0.5 * TOLERANCE)
        seen = [(p.level, self.predicted(p, margin)) for p in self.points]
        if not seen:
            if self.hint is not None:      # where the last search of this plan's line ended
                level = min(max(self.hint.ratio * alpha, LEVEL_MIN), LEVEL_MAX)
            else:
                # alpha less the margin the bound will need (the validation's confidence
                # margin and this candidate's calibration margin, near alpha)
                spread = math.sqrt(alpha * (1.0 - alpha))
                z = -float(ndtri(self.beta_each))
                need = spread * (z / math.sqrt(self.n_val) + margin / math.sqrt(self.cal.size))
                level = min(max(alpha - need, 0.5 * alpha, LEVEL_MIN), LEVEL_MAX)
            point = self.at(level)
            while point is None and level < LEVEL_MAX and self.solves < MAX_SOLVES:
                level = min(2.0 * level, LEVEL_MAX)      # more risk: an easier surrogate
                point = self.at(level)
            if point is None:
                return None
            seen.append((point.level, self.predicted(point, margin)))
        while True:
            below = [x for x in seen if x[1] <= alpha]
            above = [x for x in seen if x[1] > alpha]
            lo = max(below) if below else None
            hi = min(above) if above else None
            if lo is not None and lo[1] >= alpha * (1.0 - TOLERANCE):
                break
            if self.solves >= MAX_SOLVES:
                break
            ref = seen[-1]
            others = [x for x in seen[:-1] if x[0] != ref[0]]
            slope = self.slope          # one point: the hint's, or about 1
            if others:
                near = min(others, key=lambda x: abs(x[0] - ref[0]))
                slope = min(max((ref[1] - near[1]) / (ref[0] - near[0]), 0.3), 3.0)
                self.slope = slope
            level = ref[0] + (target - ref[1]) / slope
            if lo is not None and hi is not None:
                width = hi[0] - lo[0]
                level = min(max(level, lo[0] + 0.05 * width), hi[0] - 0.05 * width)
            level = min(max(level, LEVEL_MIN), LEVEL_MAX)
            if any(abs(level - x[0]) <= 1e-6 * max(level, 1e-12) for x in seen):
                break
            point = self.at(level)
            if point is None:
                break
            seen.append((level, self.predicted(point, margin)))
        below = [x for x in seen if x[1] <= alpha]
        if not below:
            return None
        best = max(below)[0]
        return next(p for p in self.points if p.level == best)


@one_blas_thread()     # the checks' products too; the VP and surrogate solves take this one
def solve_sampled(problem: CompiledScenario, *, x0: np.ndarray, alpha: float,
                  allocation: Allocation, confidence: float, samples: int,
                  seed: int | None, draws: np.ndarray | None = None,
                  calibration_draws: np.ndarray | None = None, split_first: bool = False,
                  max_iterations: int | None = None, time_limit: float | None = None,
                  start: np.ndarray | None = None,
                  calibration_seed: int | None = None,
                  hint: SearchHint | None = None) -> Solution:
    """
    Find a sample-certified plan no costlier than VP's, or fall back to the VP plan.

    Parameters
    ----------
    problem : CompiledScenario
        The compiled problem.
    x0 : ndarray, shape (n,)
        Initial state.
    alpha : float
        Joint violation level, in (0, 1).
    allocation : Allocation
        Lambda-step of the surrogate solves (``joint``: the default solve).
    confidence : float
        ``1 - beta``, per plan.
    samples : int
        Fresh validation draws per solve from the model (ignored with ``draws``).
    seed : int or None
        Seed of the calibration and validation streams (None: fresh entropy).
    draws : ndarray, shape (S, N, p), optional
        Recorded multipliers (not centred) read as independent draws instead of the model:
        the first quarter calibrates, the rest validate.
    calibration_draws : ndarray, shape (S', N, p), optional
        With ``draws``: multipliers that only choose the plan (e.g. resampled from other
        observations); then every one of ``draws`` validates.
    split_first : bool
        Certify step 1 apart from the rest of the horizon (:func:`parts_of`): the books of a
        receding horizon with ``risk_mode: carry``. Default: one joint bound.
    max_iterations : int, optional
        Iteration limit of each surrogate solve.
    time_limit : float, optional
        Wall-time budget of each surrogate solve, s.
    start : ndarray, shape (N, m), optional
        Start plan of the VP solve and of the first surrogate solve (a receding horizon's last
        plan, shifted).
    calibration_seed : int, optional
        Seed of the calibration draws when it is not ``seed``: they only choose the plan, so
        many solves may share them (a campaign's episodes do, each validating on draws of its
        own); the certificate holds given them. Default: ``seed``.
    hint : SearchHint, optional
        Where an earlier search ended (a receding horizon's last re-plan): its first level
        and slope (default: a guess from the margins).

    Returns
    -------
    Solution
        ``certificate`` ``sampled`` with ``risk_bound`` the summed Clopper-Pearson bound and
        ``extra`` ``confidence``, ``samples``, ``violations``, ``surrogate_alpha``,
        ``vp_cost`` (nan where VP has no plan) and ``chosen`` (``sampled``); or the VP plan
        with ``certificate`` ``vp`` and either ``extra['fallback']`` (no sample-certified
        plan) or ``extra['chosen']`` ``vp`` (the VP plan was cheaper; ``sampled_cost``).

    Raises
    ------
    ConfigError
        Too few draws for the confidence asked, naming the number needed.

    """
    began = time.perf_counter()
    SURROGATE.check_alpha(alpha)
    if not 0.0 < confidence < 1.0:
        raise ConfigError('confidence', f'expected a number in (0, 1), got {confidence!r}')
    beta = 1.0 - confidence
    steps = problem.scenario.horizon
    part = parts_of(steps, split_first)
    n_parts = int(part.max(initial=0)) + 1
    beta_each = beta / (n_parts * len(LADDER))
    if draws is None:
        n_val = int(samples)
        n_cal = max(CALIBRATION_MIN, int(CALIBRATION_SHARE * n_val))
        # one calibration set kept per compiled problem and seed (a node's run has one seed,
        # a campaign's episodes share the campaign's), held as float32: it only predicts
        cal_seed = seed if calibration_seed is None else calibration_seed
        cache = problem.local_cache
        kept = cache.get('sampled_calibration')
        if cal_seed is not None and kept is not None and kept[:2] == (cal_seed, n_cal):
            calibration = kept[2]
        else:
            # drawn into the thread's buffer: its float32 copy is what is kept
            drawn = model_draws(problem, stream(cal_seed, 'cal'), n_cal, keep=False)
            calibration = SampleDraws(drawn.xi.astype(np.float32), drawn.noise)
            if cal_seed is not None:
                cache['sampled_calibration'] = (cal_seed, n_cal, calibration)
        val_rng = stream(seed, 'val', np.asarray(x0), float(alpha), steps)
        validation: SampleDraws | None = None
        source = 'model'
    else:
        val_rng = stream(seed, 'noise', np.asarray(x0), float(alpha))
        calibration, validation = data_draws(problem, draws, val_rng, calibration_draws)
        n_val, n_cal = validation.size, calibration.size
        source = 'data'
    needed = draws_needed(alpha, beta / len(LADDER), n_parts)
    if n_val < needed:
        what = 'validation draws (three quarters of the recorded ones)' if draws is not None \
            else 'samples'
        raise ConfigError('samples', f'{n_val} {what} cannot certify alpha {alpha:g} at '
                          f'confidence {confidence:g} ({n_parts} bound(s)): even with no '
                          f'violation it needs at least {needed}')
    settings = acs_settings(problem, SURROGATE, allocation, x0=x0, alpha=alpha,
                            max_iterations=max_iterations, time_limit=time_limit)
    # The VP plan first where it is compared with (every plan is), solved exactly as
    # method='vp' solves it: it starts the first surrogate solve when no receding horizon's
    # plan does (a certified VP plan is a plan of the surrogate's too; fewer Newton steps).
    vp: Solution | str | None = None
    first = start
    if problem.scenario.model.log_concave:
        vp = _vp_plan(problem, x0, alpha, allocation, max_iterations, time_limit, start)
        if first is None and isinstance(vp, Solution) and vp.ok:
            first = vp.inputs
    search = _Search(problem, x0, alpha, settings, calibration, n_val, beta_each, part, hint,
                     first)
    checked = 0
    last = ''
    for margin in LADDER:
        point = search.candidate(margin)
        if point is None:
            last = 'the surrogate found no plan predicted to meet alpha (' + \
                ('; '.join(search.reasons[-2:]) or 'none below alpha') + ')'
            break
        if validation is None:
            validation = model_draws(problem, val_rng, n_val, keep=False)
        sol = point.solution
        if sol.inputs is None:      # pragma: no cover - points hold plans only
            break
        c = check(problem, sol.inputs, x0, validation, part)
        checked += 1
        bounds = part_bounds(c.per_part, c.samples, beta_each)
        total = float(np.sum(bounds))
        if total <= alpha:
            found = _certified(problem, sol, c, bounds, part, total, alpha, confidence,
                               point.level, n_cal, checked, search, source,
                               time.perf_counter() - began)
            # (found's time has the VP solve's already); VP rests on unimodality: no swap
            return _cheaper(found, 'a model not provably unimodal' if vp is None else vp)
        last = (f"candidate {checked} (alpha' {point.level:.4g}): bound {total:.4g} > alpha "
                f'{alpha:g} on {c.samples} validation draws')
    if vp is None:
        vp = _vp_plan(problem, x0, alpha, allocation, max_iterations, time_limit, start)
    return _fallback(vp, last, alpha, allocation, time.perf_counter() - began)


def _certified(problem: CompiledScenario, sol: Solution, c: Check, bounds: np.ndarray,
               part: np.ndarray, total: float, alpha: float, confidence: float, level: float,
               n_cal: int, checked: int, search: _Search, source: str,
               elapsed: float) -> Solution:
    """Return the surrogate's plan with the sampled certificate in place of its own."""
    mo = problem.moments
    # Each part's bound is booked on the first step of the part, shared evenly over its
    # half-spaces: a closed loop that flies that step spends the whole part (the part's bound
    # covers every later step of it too, as long as this plan is flown).
    # (the earliest step of the part that has half-spaces: a part's bound is never dropped;
    # a part without any lands on the horizon's first half-spaces)
    step = mo.step - 1
    risk = np.zeros(mo.size)
    for j in range(bounds.size):
        steps = np.flatnonzero(part == j)
        owned = np.isin(step, steps)
        first = int(np.min(step[owned])) if owned.any() else int(np.min(step, initial=0))
        rows = step == first
        risk[rows] += bounds[j] / max(int(np.count_nonzero(rows)), 1)
    extra = {**sol.extra, 'certificate': 'sampled', 'confidence': confidence,
             'samples': c.samples, 'violations': c.joint, 'surrogate_alpha': level,
             'calibration_samples': n_cal, 'candidates_checked': checked,
             'surrogate_solves': search.solves, 'search_slope': search.slope,
             'draws_from': source,
             'violation_estimate': c.joint / c.samples,
             'bound_parts': ','.join(repr(float(b)) for b in bounds)}
    return replace(sol, certified=True, status=Status.SOLVED, method=Method('sampled'),
                   risk_bound=total, risk=risk, alpha=alpha, solve_time_s=elapsed,
                   extra=extra, certificate='sampled', least_risk=float('nan'))


def _vp_plan(problem: CompiledScenario, x0: np.ndarray, alpha: float, allocation: Allocation,
             max_iterations: int | None, time_limit: float | None,
             start: np.ndarray | None) -> Solution | str:
    """Solve the VP plan of the same state and budget: the plan, or why there is none."""
    try:
        sol: Solution | str = solve_allocation(problem, acs_settings(
            problem, get_bound('vp'), allocation, x0=x0, alpha=alpha,
            max_iterations=max_iterations, time_limit=time_limit, start=start))
    except CcocError as exc:       # e.g. alpha >= 1/6: VP cannot certify at that level
        sol = str(exc)
    return sol


def _cheaper(found: Solution, vp: Solution | str) -> Solution:
    """Return the cheaper of a sampled plan and ``vp`` (the VP plan, or why none), saying which."""
    if isinstance(vp, str) or not vp.ok or vp.inputs is None:
        return replace(found, extra={**found.extra, 'vp_cost': float('nan'), 'chosen': 'sampled'})
    if found.cost <= vp.cost:
        return replace(found, extra={**found.extra, 'vp_cost': float(vp.cost),
                                     'chosen': 'sampled'})
    note = (f'the VP plan (cost {vp.cost:.6g}) is cheaper than the sample-certified plan '
            f'(cost {found.cost:.6g}): the VP plan')
    # the sampled solve's time, which holds the VP solve's (solved first)
    return replace(vp, method=Method('sampled'), solve_time_s=found.solve_time_s,
                   certificate='vp',
                   reason=note, extra={**vp.extra, 'certificate': 'vp', 'chosen': 'vp',
                                       'sampled_cost': float(found.cost), 'note': note,
                                       'surrogate_alpha': found.extra['surrogate_alpha'],
                                       'search_slope': found.extra['search_slope']})


def _fallback(vp: Solution | str, why: str, alpha: float, allocation: Allocation,
              elapsed: float) -> Solution:
    """Return the best VP plan, saying that no sample-certified plan was found and why."""
    note = f'no sample-certified plan: {why}'
    if isinstance(vp, str):
        return Solution.failure(Status.NO_CERTIFIED_PLAN, Method('sampled'),
                                f'{note}; no VP fallback: {vp}', alpha=alpha,
                                solve_time_s=elapsed, allocation=allocation,
                                extra={'fallback': 'vp'})
    extra = {**vp.extra, 'certificate': 'vp' if vp.ok else '', 'fallback': 'vp',
             'note': f'{note}; the best VP plan'}
    # method: what was asked (sampled); certificate: what certifies the plan (VP); reason:
    # why it is not a sample-certified plan
    reason = f'{note}; the best VP plan' if vp.ok else f'{note}; VP: {vp.reason}'
    return replace(vp, method=Method('sampled'), extra=extra, reason=reason,
                   solve_time_s=elapsed, certificate='vp' if vp.ok else '')
