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
The planner checks its random model against what it sees: a sequential test of innovations.

Every step the planner knows the state it planned from, ``x``, the command it sent, ``u``,
and the state that came back, ``x'``. Under the scenario's model the innovation

    e = x' - A(k) x - E[B(k)] u = sum_l (xi_{k,l} - mu_{k,l}) B_l(k) u

is a draw of the multipliers (no process noise), so each coordinate ``l`` whose direction
``B_l(k) u`` stands out of the tolerance band is *observed*: ``xi_hat_l = mu_l + delta_hat_l``
(least squares on the observed directions; exact for column multipliers). Two questions are
asked of every step:

1. **Is the innovation in the model's span?** What the least squares leaves over must be
   within the band ``tolerance * (|A| |x| + |E B| |u|)`` (row by row, plus ``1e-3`` of the
   largest row): under the model it is rounding. A residual past the band is an innovation the
   model cannot produce (the dynamics are not the model's: another plant, an unmodelled force,
   a command not applied) and rejects the model at once, with cause ``dynamics``.
2. **Are the observed multipliers draws of the model's law?** Each gives a probability
   integral transform ``U = F_l(xi_hat_l)``, uniform on (0, 1) and independent of the past
   under the model (``xi_k`` is independent of everything before step ``k``, the command
   included). The test bets against uniformity: each of :data:`COMPONENTS` is a density ``g``
   on (0, 1), so ``g(U)`` is an e-value (mean one under the model), and a step's e-value is
   the product over its observations. Per component, the CUSUM statistic
   ``L_t = max(L_{t-1}, 0) + log e_t`` is the largest log-product over windows ending now
   (an e-detector, Shin, Ramdas & Rinaldo 2023). By Ville's inequality each window's product
   passes ``c`` with probability at most ``1/c``; over ``J`` components and the ``T`` starts of
   a window of steps, the model is falsely rejected within ``T`` steps with probability at
   most ``J T / c``. The threshold is ``log c = log(J T / rate)``: ``rate`` false alarms per
   ``window`` steps at most (defaults ``1e-3`` per ``10^4`` steps: a node replans once a
   minute, so a false alarm is rarer than once in 19 years of flight), whatever the commands,
   across episodes, until :meth:`ModelCheck.reset`. Unlike one product from the start (a
   test of power one that a long nominal life blunts), the CUSUM forgets a nominal past: a
   fault after ``10^4`` good steps is found as fast as one at step 1. ``suspect`` is the
   threshold of a rate 100 times higher.

What it detects, by component: a mean shift down or up (thrusters weaker or stronger, a stuck
axis: ``mean low``/``mean high``, betting on one tail of ``U``), a variance change (``spread
wide``/``spread narrow``: both tails, or the middle), a law of another shape with the same
moments (``shape``: e.g. two points ``mu +- sigma``, which breaks VP's unimodality, or a
uniform law) and serial correlation of a coordinate from step to step (``serial``). What it
cannot: a fault on an axis never fired (no observation), a change smaller than its own noise
within the steps flown (a 1% efficiency loss on the paper's beta law takes tens of steps; the
closing figures are in ``doc/results.md``), a law that differs only where the commands never
look, and process noise (the check is off, saying why, when the scenario has any or its
multipliers are not independent scalars with a known law).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import enum
import math
from typing import Any, NamedTuple

from ccoc_ros.closed_loop.check_kernels import detect, innovation, pack_step
from ccoc_ros.closed_loop.widen import Estimate, estimate
from ccoc_ros.errors import ConfigError
from ccoc_ros.model.problem import Scenario
from ccoc_ros.validation import finite_number, integer
import numpy as np
import scipy.special

#: Smallest probability a log is taken of (log of it: -737): a PIT of exactly 0 or 1 (a
#: multiplier outside the law's support) is evidence the size of a double's range, not inf.
_TINY = 1e-320
_NONE = np.zeros(0)
#: Transitions whose observed multipliers a check keeps for :meth:`ModelCheck.estimate`.
HISTORY = 100_000
#: Most multipliers a step the check takes (it keeps a least-squares map per subset of them).
MAX_COORDINATES = 10
#: Tail probability whose quantile bounds an unbounded law's multiplier (its "reach").
_REACH_TAIL = 1e-15


class Verdict(enum.Enum):
    """What the check says of the model."""

    OK = 'ok'
    """No evidence against the model beyond what its false-alarm rate allows."""

    SUSPECT = 'suspect'
    """Evidence at the threshold of a false-alarm rate 100 times the set one."""

    REJECTED = 'rejected'
    """Evidence past the threshold (latched until :meth:`ModelCheck.reset`)."""

    OFF = 'off'
    """Not checked (switched off, or a model the check cannot test: the reason says why)."""


@dataclass(frozen=True)
class Component:
    """
    One bet against uniformity of the PITs: a density on (0, 1).

    Attributes
    ----------
    name : str
        What it detects (``mean low``, ``spread wide``, ...).
    kind : str
        ``low`` (``theta u^(theta-1)``), ``high`` (the same of ``1 - u``), ``two_sided``
        (``theta v^(theta-1)``, ``v = 2 min(u, 1 - u)``), ``shell`` (a beta density of
        ``w = 1 - v``) or ``serial`` (``1 + rho h(u) h(u')``, ``h(u) = sqrt(3) (2u - 1)`` and
        ``u'`` the coordinate's previous PIT).
    a, b : float
        Its parameters (``theta``; the beta's ``a, b``; ``rho``).

    """

    name: str
    kind: str
    a: float
    b: float = 0.0


#: The bets, equally weighted in the union bound (``J = 14``).
COMPONENTS: tuple[Component, ...] = (
    *(Component('mean low', 'low', t) for t in (0.02, 0.1, 0.4)),
    *(Component('mean high', 'high', t) for t in (0.02, 0.1, 0.4)),
    *(Component('spread wide', 'two_sided', t) for t in (0.1, 0.4)),
    *(Component('spread narrow', 'two_sided', t) for t in (2.0, 4.0)),
    Component('shape', 'shell', 14.0, 7.0),
    Component('shape', 'shell', 6.0, 2.0),
    Component('serial', 'serial', 0.3),
    Component('serial', 'serial', -0.3),
)


class CheckStatus(NamedTuple):
    """
    The model check's state after a step: what ``/diagnostics`` and the records carry.

    Immutable, and a named tuple rather than a dataclass: the planner makes one every step
    (0.4 us against a frozen dataclass's 3 us).

    Attributes
    ----------
    verdict : Verdict
    statistic : float
        The largest component's log CUSUM now (nats; 0 with no evidence).
    threshold : float
        ``log(J T / rate)``: ``rejected`` at or above.
    steps : int
        Transitions checked since the last reset (what the statistic rests on).
    observations : int
        Multipliers observed (PITs) since the last reset.
    rejected_after : int
        Steps checked when the model was first rejected (0: not rejected).
    cause : str
        What the evidence is of: a component's name (``mean low``, ...), ``dynamics`` (an
        innovation outside the model's span), or why the check is off; empty when ok.
    residual : float
        Largest out-of-span innovation of the last step, in bands (at most 1 under the model).

    """

    verdict: Verdict = Verdict.OFF
    statistic: float = 0.0
    threshold: float = math.inf
    steps: int = 0
    observations: int = 0
    rejected_after: int = 0
    cause: str = ''
    residual: float = 0.0

    def describe(self) -> str:
        """Say the check in one line (``model ok (12 steps)``, ``model rejected: ...``)."""
        if self.verdict is Verdict.OFF:
            return f'model check off: {self.cause}' if self.cause else 'model check off'
        text = (f'model {self.verdict.value} ({self.steps} steps, evidence '
                f'{self.statistic:.3g} of {self.threshold:.3g} nats')
        if self.verdict is Verdict.REJECTED:
            text += f', rejected after {self.rejected_after} steps'
        return text + (f'): {self.cause}' if self.cause else ')')

    def to_dict(self) -> dict[str, Any]:
        """Give the status as plain data (for JSON and the diagnostics)."""
        return {'model_check': self.verdict.value, 'model_statistic': self.statistic,
                'model_threshold': self.threshold, 'model_steps': self.steps,
                'model_observations': self.observations,
                'model_rejected_after': self.rejected_after, 'model_cause': self.cause,
                'model_residual': self.residual}


class _Law:
    """
    A scalar law's cdf and sf by scipy's own kernels.

    The frozen object's per call cost (~70 us) is too much for a planner step; its family's
    ``_cdf`` and ``_sf`` cost ~2 us.
    """

    def __init__(self, frozen: Any) -> None:
        dist = frozen.dist
        shapes, loc, scale = dist._parse_args(*frozen.args, **frozen.kwds)
        self._dist, self._shapes = dist, tuple(float(s) for s in shapes)
        self.loc, self.scale = float(loc), float(scale)
        low, high = dist._get_support(*shapes)
        self.low, self.high = float(low), float(high)
        mean, var = (float(v) for v in frozen.stats(moments='mv'))
        lo = frozen.ppf(_REACH_TAIL) if not np.isfinite(low) else loc + scale * low
        hi = frozen.isf(_REACH_TAIL) if not np.isfinite(high) else loc + scale * high
        #: Largest ``|xi - mean|`` the law reaches (its support, or its 1e-15 quantiles).
        self.reach = float(max(abs(lo - mean), abs(hi - mean)))
        self.mean, self.sigma = mean, math.sqrt(max(var, 0.0))
        #: Standard value past which ``1 - F`` is below 1e-10.
        self.upper = float((frozen.isf(1e-10) - loc) / scale)

    def cdf(self, z: np.ndarray) -> np.ndarray:
        """
        Give ``F`` at standardized multipliers strictly inside the support.

        Parameters
        ----------
        z : ndarray, shape (q,)
            ``(xi - loc) / scale``.

        Returns
        -------
        ndarray, shape (q,)

        """
        return self._dist._cdf(z, *self._shapes)

    def cdf_sf(self, z: np.ndarray, inside: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """
        Give ``F`` and ``1 - F`` at standardized multipliers, each accurate in its own tail.

        Parameters
        ----------
        z : ndarray, shape (q,)
            ``(xi - loc) / scale`` (outside the support: 0 and 1, or 1 and 0).
        inside : bool
            Every ``z`` is strictly inside the support (the caller checked).

        Returns
        -------
        tuple of ndarray, shape (q,)

        """
        dist, shapes = self._dist, self._shapes
        if inside:
            return dist._cdf(z, *shapes), dist._sf(z, *shapes)
        low, high = self.low, self.high
        clipped = np.clip(z, low, high)
        with np.errstate(all='ignore'):
            cdf = np.where(z <= low, 0.0, dist._cdf(clipped, *shapes))
            sf = np.where(z >= high, 0.0, dist._sf(clipped, *shapes))
        return np.where(z >= high, 1.0, cdf), np.where(z <= low, 1.0, sf)


class Detector:
    """
    The e-detector of :data:`COMPONENTS`: per-component CUSUM of log e-values.

    Parameters
    ----------
    rate : float
        False alarms allowed per ``window`` steps, in (0, 1).
    window : int
        Steps the rate is stated for (``T``).
    coordinates : int
        Random coordinates per step (``p``), for the serial bets' memory.

    """

    def __init__(self, rate: float, window: int, coordinates: int) -> None:
        self.rate = finite_number(rate, 'model_check_rate', low=0.0, strict_low=True, high=1.0)
        if self.rate >= 1.0:
            raise ConfigError('model_check_rate', f'expected a rate below 1, got {self.rate:g}')
        self.window = integer(window, 'model_check_window', low=1)
        j = len(COMPONENTS)
        self.threshold = math.log(j * self.window / self.rate)
        self.suspect = max(self.threshold - math.log(100.0), 0.0)
        # Every bet but the serial ones is linear in the features (log u, log(1-u), log v,
        # log w) of an observation.
        #: Per component: const, the coefficients of the features, rho (check_kernels.detect).
        self.bets = np.zeros((j, 6))
        for i, c in enumerate(COMPONENTS):
            if c.kind in ('low', 'high', 'two_sided'):
                self.bets[i, 0] = math.log(c.a)
                self.bets[i, 1 + {'low': 0, 'high': 1, 'two_sided': 2}[c.kind]] = c.a - 1.0
            elif c.kind == 'shell':          # beta(a, b) of w, and 1 - w = v
                self.bets[i, 0] = -float(scipy.special.betaln(c.a, c.b))
                self.bets[i, 4], self.bets[i, 3] = c.a - 1.0, c.b - 1.0
            else:
                self.bets[i, 5] = c.a
        self.previous = np.full(coordinates, np.nan)
        self.cusum = np.zeros(j)
        self.start = np.ones(j, dtype=np.int64)
        self.reset()

    def reset(self) -> None:
        """Forget all evidence."""
        self.cusum[:] = 0.0
        self.start[:] = 1
        self.previous[:] = np.nan
        #: Transitions added since the reset.
        self.transitions = 0
        #: The largest component's statistic now (0 when none is positive).
        self.statistic = 0.0
        self._best = -1

    @property
    def leader(self) -> str:
        """Name the component of the largest statistic ('' before any evidence)."""
        return COMPONENTS[self._best].name if self.statistic > 0.0 else ''

    @property
    def change(self) -> int:
        """Give the transition the leading statistic's window starts at (1 before evidence)."""
        return int(self.start[self._best]) if self.statistic > 0.0 else 1

    def update(self, cdf: np.ndarray, sf: np.ndarray, index: np.ndarray,
               exact_sf: bool = True) -> None:
        """
        Add one step's PITs to the CUSUM statistics.

        Parameters
        ----------
        cdf, sf : ndarray, shape (q,)
            ``U`` and ``1 - U`` of the step's observations (``q`` may be 0).
        index : ndarray of int64, shape (q,)
            Their coordinates (for the serial bets).
        exact_sf : bool
            False: ``sf`` is not read, ``1 - U`` is taken from ``U`` (every ``U`` is at most
            ``1 - 1e-10``).

        """
        self.transitions += 1
        self.statistic, self._best = detect(self.cusum, self.start, self.transitions, cdf, sf,
                                            exact_sf, index, self.previous, self.bets)


def check_unavailable(scenario: Scenario) -> str:
    """
    Say why the check cannot test the scenario's model ('' if it can).

    Parameters
    ----------
    scenario : Scenario
        The problem planned.

    Returns
    -------
    str

    """
    if scenario.noise_cov is not None:
        return ('the scenario has process noise: an innovation is then a convolution the '
                'check has no exact law of')
    model = scenario.model
    if model.laws is None or model.columns() is None:
        return ('its multipliers are not independent column multipliers of a known law (only '
                'column_multipliers models are checked)')
    if model.dims[2] > MAX_COORDINATES:
        return f'more than {MAX_COORDINATES} multipliers a step'
    return ''


class ModelCheck:
    """
    Sequential test of the planner's innovations against the scenario's random model.

    Parameters
    ----------
    scenario : Scenario
        The full-horizon problem (steps counted from its start).
    rate : float
        False alarms allowed per ``window`` steps.
    window : int
        Steps the rate is stated for.
    tolerance : float
        Relative band of an innovation's out-of-span part (module docstring).
    enabled : bool
        False: the check is off (every status says so).
    history : bool
        Keep the observed multipliers (the last :data:`HISTORY` transitions'), for
        :meth:`estimate` (``on_model_rejected: widen``).

    """

    def __init__(self, scenario: Scenario, rate: float = 1e-3, window: int = 10_000,
                 tolerance: float = 1e-7, enabled: bool = True, history: bool = False) -> None:
        self.scenario = scenario
        self.tolerance = finite_number(tolerance, 'model_check_tolerance', low=0.0,
                                       strict_low=True, high=1.0)
        model = scenario.model
        _, _, p = model.dims
        self.detector = Detector(rate, window, p)
        self.why_off = '' if enabled else 'switched off (model_check: off)'
        if not self.why_off:
            self.why_off = check_unavailable(scenario)
        #: Per step: the law table of check_kernels.innovation (loc, scale: rows 3, 4), the
        #: arrays the kernel reads, packed once, and the coordinates sharing each law.
        self._law = np.zeros((model.horizon, 8, p))
        self._steps: list[np.ndarray] = []
        self._groups: list[list[tuple[_Law, np.ndarray]]] = []
        self._history: deque[tuple[int, np.ndarray, np.ndarray]] | None = (
            deque(maxlen=HISTORY) if history else None)
        self._p = p
        self._std = np.zeros(p)
        self._index = np.zeros(p, dtype=np.int64)
        self.reset()
        if self.why_off:
            return
        dyn = np.concatenate([scenario.a, model.mean_matrix()], axis=2)   # (N, n, n + m)
        columns = model.columns()
        assert columns is not None                # check_unavailable said so
        cache: dict[int, _Law] = {}
        for k, step in enumerate(model.laws or ()):
            laws = [cache.setdefault(id(f), _Law(f)) for f in step]
            self._law[k] = np.array([[law.mean, law.reach, law.sigma, law.loc, law.scale,
                                      law.low, law.high, law.upper] for law in laws]).T
            cols = columns[k]
            pinv = np.zeros((2 ** p, p, scenario.n))
            full = np.ones(2 ** p, dtype=bool)
            for mask in range(1, 2 ** p):
                kept = [(mask >> col) & 1 == 1 for col in range(p)]
                sub = cols[:, kept]
                pinv[mask][kept] = np.linalg.pinv(sub)
                full[mask] = np.linalg.matrix_rank(sub) == sub.shape[1]
            self._steps.append(pack_step(dyn[k], np.abs(dyn[k]), cols, self._law[k], pinv,
                                         full))
            groups: dict[int, tuple[_Law, list[int]]] = {}
            for i, law in enumerate(laws):
                groups.setdefault(id(law), (law, []))[1].append(i)
            self._groups.append([(law, np.array(where)) for law, where in groups.values()])

    def reset(self) -> None:
        """Forget all evidence (a node's ``~/reset``; not an episode's start)."""
        self.detector.reset()
        self.steps = self.observations = self.rejected_after = 0
        self.change = 0           # the detector's change when it rejected (0: not rejected)
        if self._history is not None:
            self._history.clear()
        self.cause = ''
        self.residual = 0.0
        #: The PITs ``F(xi_hat)`` of the last transition's observed multipliers.
        self.last_pits = _NONE

    def status(self) -> CheckStatus:
        """Give the check's state now."""
        if self.why_off:
            return CheckStatus(Verdict.OFF, cause=self.why_off)
        stat = self.detector.statistic
        if self.rejected_after:
            verdict = Verdict.REJECTED
        elif stat >= self.detector.suspect:
            verdict = Verdict.SUSPECT
        else:
            verdict = Verdict.OK
        cause = self.cause if self.rejected_after else (
            self.detector.leader if verdict is Verdict.SUSPECT else '')
        return CheckStatus(verdict, stat, self.detector.threshold, self.steps, self.observations,
                           self.rejected_after, cause, self.residual)

    def observe(self, k: int, x: np.ndarray, u: np.ndarray, x_next: np.ndarray) -> CheckStatus:
        """
        Test one transition: state ``x`` at step ``k``, input ``u`` applied, ``x_next`` seen.

        Parameters
        ----------
        k : int
            Step of ``x``, ``0 <= k < N``.
        x : ndarray, shape (n,)
            State at step ``k``.
        u : ndarray, shape (m,)
            The input applied over step ``k``.
        x_next : ndarray, shape (n,)
            State at step ``k + 1``.

        Returns
        -------
        CheckStatus

        """
        if self.why_off:
            return self.status()
        residual, q, outside, upper = innovation(
            self._steps[k], np.asarray(x, dtype=float), np.asarray(u, dtype=float),
            np.asarray(x_next, dtype=float), self.tolerance, self._std, self._index)
        self.residual = float(residual)
        self.steps += 1
        if self.residual > 1.0 and not self.rejected_after:
            self.rejected_after = self.steps
            self.cause = (f'dynamics: an innovation {self.residual:.3g} times the tolerance '
                          'band outside what the model can produce (not its dynamics, or an '
                          'input not the one sent)')
        index = self._index[:q]
        if q:
            std = self._std[:q]
            if self._history is not None:
                law = self._law[k]
                self._history.append((self.steps, index.copy(),
                                      law[3, index] + law[4, index] * std))
            groups = self._groups[k]
            exact = True
            if len(groups) == 1 and not (outside or upper):
                cdf = sf = groups[0][0].cdf(std)     # 1 - F from F: it is above 1e-10
                exact = False
            elif len(groups) == 1:
                cdf, sf = groups[0][0].cdf_sf(std, not outside)
            else:
                cdf, sf = np.empty(q), np.empty(q)
                for one, where in groups:
                    take = np.isin(index, where)
                    cdf[take], sf[take] = one.cdf_sf(std[take], False)
            self.observations += q
        else:
            cdf = sf = _NONE
            exact = True
        self.last_pits = cdf
        self.detector.update(cdf, sf, index, exact)
        if not self.rejected_after and self.detector.statistic >= self.detector.threshold:
            self.rejected_after = self.steps
            self.cause = self.detector.leader
            self.change = self.detector.change
        return self.status()

    def observed(self, since: int, until: int | None = None, parity: int | None = None,
                 when: bool = False) -> list[np.ndarray]:
        """
        Give each axis's multipliers observed over transitions ``since .. until``.

        Parameters
        ----------
        since, until : int
            First and last transition (counted from 1 since the check's reset; ``until``
            None: the last one).
        parity : int, optional
            Only the transitions of that parity (0: even, 1: odd; a split that does not
            depend on the values).
        when : bool
            Give ``(transition, value)`` pairs instead of values.

        Returns
        -------
        list of ndarray
            One per input axis, shape (count,) or (count, 2) (empty without a history).

        """
        values: list[list[Any]] = [[] for _ in range(self._p)]
        for transition, index, xi in self._history or ():
            if (since <= transition and (until is None or transition <= until)
                    and (parity is None or transition % 2 == parity)):
                for axis, value in zip(index.tolist(), xi.tolist()):
                    values[axis].append((transition, value) if when else value)
        return [np.array(v, dtype=float).reshape((-1, 2) if when else (-1,)) for v in values]

    def estimate(self, delta: float, parity: int | None = None) -> Estimate | str:
        """
        Estimate the world's multipliers from what was observed since the change.

        Parameters
        ----------
        delta : float
            Failure probability of all the confidence bounds together.
        parity : int, optional
            Only the transitions of that parity (:meth:`observed`): the others are kept to
            certify on (``sampled`` with ``widen``).

        Returns
        -------
        Estimate or str
            :func:`~.widen.estimate` of the multipliers observed from the transition the
            detector located the change at, or why there is none (not rejected, rejected for
            the dynamics, no history kept, too few observations).

        """
        if not self.rejected_after:
            return 'the model is not rejected'
        if self.cause.startswith('dynamics'):
            return ('cannot widen: the dynamics, not the multipliers, depart from the model '
                    '(a wider law of B(k) does not cover them)')
        if self._history is None:
            return 'no observations kept (on_model_rejected is not widen)'
        since = self.change or 1
        return estimate(self.observed(since, parity=parity), since, delta)
