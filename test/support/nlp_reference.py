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
Independent reference for the joint problem: IPOPT (CasADi) on ``(U, lam)`` together.

A test helper, not part of the package. It solves

    minimise cost(U)  over U and lam (one per random half-space)
    s.t.     E_i(U) + lam_i sigma_i(U) <= h_i,  lam_i >= lam_min,  sum_i r(lam_i) <= alpha,
             U in the input set,  E_i(U) <= h_i for the deterministic half-spaces,

with the exact moments of :class:`ccoc_ros.model.moments.Moments` (``E_i = e_x0[i] x0 +
e_u[i] U``, ``sigma_i = sqrt(||f[i] U||^2 + c[i]^2)``), from several starts, and keeps the
cheapest plan that passes :func:`certify_plan`, a certificate recomputed here in numpy (the
risk functions too) without the package's solver code: ``lam_i := rho_i(U) = (h_i - E_i) /
sigma_i``, ``rho_i >= lam_min``, ``E + lam sigma <= h`` up to a relative 1e-9, ``sum r(lam_i)
<= alpha``, ``U`` in the input set. When no start certifies, the feasibility NLP
(:func:`least_risk_nlp`: minimise ``sum r`` subject to ``rho_i >= lam_min``) says how close a
plan comes. Everything compiled is kept in memory only (one CasADi build per scenario
structure and bound); nothing is written to disk.

>>> from ccoc_ros import load_scenario
>>> sc = load_scenario('paper_gamma')
>>> res = solve_joint_nlp(sc, sc.x0, sc.alpha, 'vp')
>>> res.certified, round(res.cost, 8)
(True, 0.00089297)
"""

from __future__ import annotations

from dataclasses import dataclass, field
import time
from typing import Any, Callable, Sequence

import casadi as ca
from ccoc_ros.model.problem import Cost, InputSetKind, Scenario
from ccoc_ros.solvers.compiled import compile_problem
import numpy as np
from scipy.special import erfc

#: Starts of :func:`solve_joint_nlp` by default (``random`` may repeat; each draws anew).
#: ``least_risk`` (which includes ``maxmin``) runs as well whenever none of them certifies.
DEFAULT_STARTS = ('zero', 'uniform', 'relaxed', 'random', 'random')
#: Every start :func:`solve_joint_nlp` knows (and ``user``, the ``u0`` argument).
ALL_STARTS = ('zero', 'uniform', 'relaxed', 'maxmin', 'least_risk', 'random', 'random')

#: Relative slack of the certificate's ``E + lam sigma <= h``.
CERT_RTOL = 1e-9

# What the NLP solves against, so that its answers certify in floating point: h is tightened
# by H_MARGIN max(1, |h|) (the package's U-step uses 1e-7) and alpha by the factor
# (1 - ALPHA_MARGIN). Both move the optimum by a few parts in 1e8.
H_MARGIN = 1e-8
ALPHA_MARGIN = 1e-8
# sigma is smoothed as sqrt(||f U||^2 + c^2 + SIGMA_EPS^2) (>= sigma: conservative), so that
# its derivatives exist at U = 0.
SIGMA_EPS = 1e-6
# Largest multiplier the NLP uses (risk 4.4e-7 per half-space for VP), and largest t of the
# max-min program.
LAM_CAP = 1e3
T_CAP = 100.0

# IPOPT settings of the joint program (tight: its answers are the reference) and of the
# auxiliary ones (feasibility, max-min: starts and the least-risk figure, whose objectives
# flatten out where rho is large, so they stop at a looser tolerance).
_IPOPT = {
    'ipopt.print_level': 0, 'ipopt.sb': 'yes', 'print_time': False,
    'ipopt.tol': 1e-10, 'ipopt.constr_viol_tol': 1e-10, 'ipopt.acceptable_tol': 1e-7,
    'ipopt.acceptable_constr_viol_tol': 1e-9, 'ipopt.max_iter': 200,
    'ipopt.bound_relax_factor': 0.0, 'ipopt.mu_strategy': 'adaptive',
}
_IPOPT_AUX = {**_IPOPT, 'ipopt.tol': 1e-8, 'ipopt.acceptable_tol': 1e-5,
              'ipopt.acceptable_iter': 3, 'ipopt.max_iter': 150}


@dataclass(frozen=True)
class RiskFunction:
    """
    A one-sided tail bound written out twice, in numpy and in CasADi (not the package's code).

    Attributes
    ----------
    name : str
        Bound name as the package registers it.
    lam_min : float
        Smallest admissible multiplier.
    numpy : callable
        ``r(lam)`` on arrays.
    casadi : callable
        ``r(lam)`` on CasADi expressions.
    inverse : callable
        ``lam`` with ``r(lam) = risk`` (numpy).

    """

    name: str
    lam_min: float
    numpy: Callable[[np.ndarray], np.ndarray]
    casadi: Callable[[Any], Any]
    inverse: Callable[[np.ndarray], np.ndarray]


def _rational(a: float) -> tuple[Callable, Callable]:
    return (lambda lam: a / (lam * lam + 1.0),
            lambda risk: np.sqrt(np.maximum(a / np.asarray(risk, float) - 1.0, 0.0)))


def _gaussian_inverse(risk: np.ndarray) -> np.ndarray:
    from scipy.special import erfcinv
    return np.sqrt(2.0) * erfcinv(2.0 * np.asarray(risk, float))


_VP, _VP_INV = _rational(4.0 / 9.0)
_CANTELLI, _CANTELLI_INV = _rational(1.0)

#: The three bounds of the package, by name.
RISKS = {
    'vp': RiskFunction('vp', float(np.sqrt(5.0 / 3.0)), _VP, _VP, _VP_INV),
    'cantelli': RiskFunction('cantelli', float(1.0 / np.sqrt(3.0)), _CANTELLI, _CANTELLI,
                             _CANTELLI_INV),
    'gaussian': RiskFunction('gaussian', 0.0,
                             lambda lam: 0.5 * erfc(np.asarray(lam, float) / np.sqrt(2.0)),
                             # casadi has erf, not erfc: absolute error ~1e-16, fine here
                             lambda lam: 0.5 * (1.0 - ca.erf(lam / np.sqrt(2.0))),
                             _gaussian_inverse),
}


def risk_function(bound: str | Any) -> RiskFunction:
    """Return the risk function of a bound name (or of an object with a ``name``)."""
    name = bound if isinstance(bound, str) else bound.name
    return RISKS[name.lower()]


@dataclass(frozen=True)
class PlanCertificate:
    """
    Outcome of :func:`certify_plan`.

    Attributes
    ----------
    certified : bool
        All checks passed.
    reason : str
        First failed check ('' when certified).
    risk_bound : float
        ``sum r(rho_i)`` over the random half-spaces (inf when some ``rho_i < lam_min``).
    lambdas : ndarray, shape (M,)
        ``rho_i(U)`` (inf on deterministic half-spaces).
    feasible : bool
        ``rho_i >= lam_min`` everywhere, deterministic rows and inputs admissible (the risk
        budget aside).

    """

    certified: bool
    reason: str
    risk_bound: float
    lambdas: np.ndarray
    feasible: bool


def certify_plan(scenario: Scenario, x0: np.ndarray, u: np.ndarray, alpha: float,
                 bound: str | Any, moments: Any = None) -> PlanCertificate:
    """
    Check a plan in floating point with ``lam_i := rho_i(U)``, independently of the package.

    Parameters
    ----------
    scenario : Scenario
        The problem (its input set and, unless ``moments`` is given, its moments).
    x0 : ndarray, shape (n,)
        Initial state.
    u : ndarray, shape (N, m) or (N m,)
        Plan.
    alpha : float
        Joint risk budget.
    bound : str
        Tail bound name (``vp``, ``cantelli``, ``gaussian``).
    moments : Moments, optional
        Moment maps (default: the compiled scenario's).

    Returns
    -------
    PlanCertificate

    """
    rf = risk_function(bound)
    mom = compile_problem(scenario).moments if moments is None else moments
    uu = np.asarray(u, float).ravel()
    x0 = np.asarray(x0, float)
    mean = mom.e_x0 @ x0 + mom.e_u @ uu
    fu = mom.f @ uu
    std = np.sqrt(np.einsum('ij,ij->i', fu, fu) + mom.c ** 2)
    random = std > 0.0
    with np.errstate(divide='ignore', invalid='ignore'):
        rho = np.where(random, (mom.h - mean) / np.where(random, std, 1.0), np.inf)
    lam = rho
    spread = np.abs(np.where(random, lam, 0.0)) * std
    slack = CERT_RTOL * np.maximum.reduce([np.ones_like(mean), np.abs(mom.h), np.abs(mean),
                                           spread])
    reason = ''
    if not np.all(np.isfinite(uu)):
        reason = 'non-finite plan'
    elif not _admissible(scenario, uu.reshape(scenario.horizon, scenario.m)):
        reason = 'plan outside the input set'
    elif np.any(~random & (mean > mom.h + slack)):
        reason = f'deterministic half-space {int(np.argmax(~random & (mean > mom.h)))} violated'
    elif np.any(random & (rho < rf.lam_min)):
        i = int(np.argmax(random & (rho < rf.lam_min)))
        reason = f'rho {rho[i]:.6g} < lam_min {rf.lam_min:.6g} at half-space {i}'
    elif np.any(random & (mean + lam * std > mom.h + slack)):
        reason = 'E + lam sigma > h'
    feasible = reason == ''
    total = float(np.sum(rf.numpy(lam[random]))) if feasible else float('inf')
    if feasible and not total <= alpha:
        reason = f'risk bound {total:.6g} exceeds alpha {alpha:.6g}'
    return PlanCertificate(reason == '', reason, total, lam, feasible)


def _admissible(scenario: Scenario, u: np.ndarray) -> bool:
    inputs = scenario.inputs
    if inputs.kind is InputSetKind.BOX:
        return bool(np.all(u >= inputs.lower) and np.all(u <= inputs.upper))
    norms = np.linalg.norm(u, inputs.order, axis=1)
    return bool(np.all(norms <= inputs.bound * (1.0 + 1e-12)))


@dataclass
class StartOutcome:
    """
    What one start of the multistart gave.

    Attributes
    ----------
    name : str
        Start name (``zero``, ``uniform``, ``relaxed``, ``maxmin``, ``least_risk``,
        ``random``, ``user``).
    status : str
        IPOPT's return status of the joint solve ('' when the start had no plan).
    cost : float
        Cost of the joint solve's plan (inf when it did not certify).
    certified : bool
        The joint solve's plan passed :func:`certify_plan`.
    risk_bound : float
        Its ``sum r(rho)``.
    iterations : int
        IPOPT iterations of the joint solve.
    time_s : float
        Wall time of this start (its auxiliary solve included).
    inputs : ndarray or None
        Plan of the joint solve, shape (N, m).

    """

    name: str
    status: str = ''
    cost: float = float('inf')
    certified: bool = False
    risk_bound: float = float('inf')
    iterations: int = 0
    time_s: float = 0.0
    inputs: np.ndarray | None = None


@dataclass
class NlpResult:
    """
    Answer of :func:`solve_joint_nlp`.

    Attributes
    ----------
    certified : bool
        Some plan passed :func:`certify_plan`.
    cost : float
        Cost of the best certified plan (inf when none).
    inputs : ndarray or None
        Best certified plan, shape (N, m).
    lambdas : ndarray or None
        Its ``rho_i(U)``, shape (M,).
    risk_bound : float
        Its ``sum r(rho)``; when nothing certifies, the least total risk found.
    least_risk : float
        Least ``sum r`` found by the feasibility NLP (nan when it was not run; inf when no
        plan reaches ``rho >= lam_min``).
    max_min_lambda : float
        Largest ``min_i rho_i(U)`` found (nan when not run).
    wall_time_s : float
        Wall time of the whole multistart.
    kkt_residual : float
        Stationarity residual ``||grad L||_inf`` of the best plan's joint solve (scaled cost;
        nan when the best plan did not come from a joint solve).
    best_start : str
        Start that gave the best plan.
    starts : list of StartOutcome
        Every start's result, in order.

    """

    certified: bool
    cost: float
    inputs: np.ndarray | None
    lambdas: np.ndarray | None
    risk_bound: float
    least_risk: float
    max_min_lambda: float
    wall_time_s: float
    kkt_residual: float
    best_start: str
    starts: list[StartOutcome] = field(default_factory=list)

    @property
    def local_optima(self) -> list[float]:
        """Distinct certified costs over the starts (relative 1e-6 apart), ascending."""
        out: list[float] = []
        for c in sorted(s.cost for s in self.starts if s.certified):
            if not out or c > out[-1] * (1.0 + 1e-6):
                out.append(c)
        return out


@dataclass
class LeastRiskResult:
    """
    Answer of :func:`least_risk_nlp`.

    Attributes
    ----------
    least_risk : float
        Least ``sum r(rho_i)`` over the plans found with ``rho_i >= lam_min`` (inf: none).
    inputs : ndarray or None
        That plan, shape (N, m).
    max_min_lambda : float
        Largest ``min_i rho_i(U)`` found. Where it is >= 0 the max-min problem is
        quasi-concave (its super-level sets are second-order cones), so a converged IPOPT
        answer is global there; a value < lam_min then says that no plan has ``rho >=
        lam_min``, which :func:`lam_min_socp_status` can confirm with a conic certificate.
    max_min_inputs : ndarray or None
        The max-min plan.
    wall_time_s : float
        Wall time.

    """

    least_risk: float
    inputs: np.ndarray | None
    max_min_lambda: float
    max_min_inputs: np.ndarray | None
    wall_time_s: float


class JointNlp:
    """
    The CasADi programs of one scenario structure and bound, built once; x0 and alpha vary.

    Three IPOPT programs share the constraint rows: the joint one (``x = (U, lam)``, cost;
    with ``lam`` fixed by its bounds and no budget it is the convex U-step), the feasibility
    one (``sum r(lam)``) and the max-min one (``x = (U, t)``, maximise ``t``).

    Parameters
    ----------
    scenario : Scenario
        The problem (quadratic cost; box or 2/inf-norm input set).
    bound : str
        Tail bound name.

    """

    def __init__(self, scenario: Scenario, bound: str | Any) -> None:
        if scenario.cost is not Cost.QUADRATIC:
            raise NotImplementedError('the reference NLP handles the quadratic cost only')
        self.scenario = scenario
        self.rf = risk_function(bound)
        self.moments = mom = compile_problem(scenario).moments
        nu, n = mom.e_u.shape[1], mom.e_x0.shape[1]
        self.nu, self.n = nu, n
        self.random = np.any(mom.f != 0.0, axis=(1, 2)) | (mom.c > 0.0)
        self.rows_r = np.nonzero(self.random)[0]
        self.rows_d = np.nonzero(~self.random)[0]
        mr = self.mr = self.rows_r.size
        self.h_tight = mom.h - H_MARGIN * np.maximum(1.0, np.abs(mom.h))
        inputs = scenario.inputs
        if inputs.kind is InputSetKind.BOX:
            lo = np.tile(inputs.lower, scenario.horizon)
            hi = np.tile(inputs.upper, scenario.horizon)
            norm_rows = 0
        elif inputs.order == np.inf:
            lo = np.full(nu, -inputs.bound)
            hi = np.full(nu, inputs.bound)
            norm_rows = 0
        elif inputs.order == 2:
            lo, hi = np.full(nu, -inputs.bound), np.full(nu, inputs.bound)
            norm_rows = scenario.horizon
        else:
            raise NotImplementedError('the reference NLP handles box, 2- and inf-norm inputs')
        self.u_lo, self.u_hi = lo, hi
        self.cost_scale = 1.0 / max(1e-12, 0.01 * float(np.sum(np.maximum(-lo, hi) ** 2)))

        u = ca.SX.sym('u', nu)
        lam = ca.SX.sym('lam', mr)
        t = ca.SX.sym('t')
        x0 = ca.SX.sym('x0', n)
        alpha = ca.SX.sym('alpha')
        mean = ca.mtimes(ca.sparsify(ca.DM(mom.e_x0)), x0) + \
            ca.mtimes(ca.sparsify(ca.DM(mom.e_u)), u)
        sig = []
        for i in self.rows_r:
            fi = mom.f[i][np.any(mom.f[i] != 0.0, axis=1)]
            q = ca.sumsqr(ca.mtimes(ca.sparsify(ca.DM(fi)), u)) if fi.size else 0.0
            sig.append(ca.sqrt(q + mom.c[i] ** 2 + SIGMA_EPS ** 2))
        sigma = ca.vertcat(*sig) if sig else ca.SX(0, 1)
        mean_r = mean[self.rows_r.tolist()] if mr else ca.SX(0, 1)
        mean_d = mean[self.rows_d.tolist()] if self.rows_d.size else ca.SX(0, 1)
        hr, hd = self.h_tight[self.rows_r], self.h_tight[self.rows_d]
        extra = []
        if norm_rows:
            uk = ca.reshape(u, scenario.m, scenario.horizon)
            # (1 - 1e-9): IPOPT's constraint tolerance must not carry a plan out of the set.
            radius2 = (inputs.bound * (1.0 - 1e-9)) ** 2
            extra = [ca.sum1(uk[:, k] ** 2) - radius2 for k in range(norm_rows)]
        self.n_extra = len(extra)
        risk_sum = ca.sum1(self.rf.casadi(lam)) if mr else ca.SX(0)
        cost = self.cost_scale * ca.sumsqr(u)
        rows = [mean_r + lam * sigma - hr, mean_d - hd, *extra]

        def build(x, f, g, name, opts):
            nlp = {'x': x, 'p': ca.vertcat(x0, alpha), 'f': f, 'g': g}
            solver = ca.nlpsol(name, 'ipopt', nlp, opts)
            lg = ca.SX.sym('lg', g.shape[0])
            lx = ca.SX.sym('lx', x.shape[0])
            kkt = ca.Function(f'{name}_kkt', [x, nlp['p'], lg, lx],
                              [ca.gradient(f + ca.dot(lg, g), x) + lx])
            return solver, kkt

        self.joint, self.joint_kkt = build(ca.vertcat(u, lam), cost,
                                           ca.vertcat(*rows, risk_sum - alpha), 'joint',
                                           _IPOPT)
        self.feas, _ = build(ca.vertcat(u, lam), risk_sum, ca.vertcat(*rows), 'least_risk',
                             _IPOPT_AUX)
        self.maxmin, _ = build(ca.vertcat(u, t), -t,
                               ca.vertcat(mean_r + t * sigma - hr, mean_d - hd, *extra),
                               'maxmin', _IPOPT_AUX)
        self.n_rows = mr + self.rows_d.size + self.n_extra

    # -- helpers -------------------------------------------------------------------------------

    def rho(self, u: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """``rho_i(U)`` of the random half-spaces as the NLP sees them (smoothed sigma)."""
        mom = self.moments
        uu = np.ravel(u)
        mean = mom.e_x0[self.rows_r] @ x0 + mom.e_u[self.rows_r] @ uu
        fu = mom.f[self.rows_r] @ uu
        std = np.sqrt(np.einsum('ij,ij->i', fu, fu) + mom.c[self.rows_r] ** 2 + SIGMA_EPS ** 2)
        return (self.h_tight[self.rows_r] - mean) / std

    def _lam_start(self, u: np.ndarray, x0: np.ndarray, alpha: float) -> np.ndarray:
        # rho clipped to [lam_min, lam of the even split]: larger starting multipliers (rho is
        # about 1e6 where sigma(U) is near 0) leave IPOPT on the kink of the std.
        top = max(float(self.rf.inverse(np.array(min(alpha, 0.5) / max(self.mr, 1)))),
                  self.rf.lam_min)
        return np.clip(self.rho(u, x0), self.rf.lam_min, top)

    def _run(self, solver: Any, x_init: np.ndarray, lbx: np.ndarray, ubx: np.ndarray,
             x0: np.ndarray, alpha: float, n_g: int) -> tuple[np.ndarray, dict, dict]:
        out = solver(x0=x_init, lbx=lbx, ubx=ubx, lbg=-np.inf * np.ones(n_g),
                     ubg=np.zeros(n_g), p=np.concatenate([x0, [alpha]]))
        stats = solver.stats()
        return np.array(out['x']).ravel(), out, stats

    def _clip(self, u: np.ndarray) -> np.ndarray:
        return np.clip(u, self.u_lo, self.u_hi)

    # -- programs ------------------------------------------------------------------------------

    def solve_joint(self, u_init: np.ndarray, x0: np.ndarray, alpha: float,
                    lam_fixed: np.ndarray | None = None,
                    lam_init: np.ndarray | None = None) -> tuple[np.ndarray, str, int, float]:
        """
        Joint solve from ``u_init`` (or, with ``lam_fixed``, the convex U-step, no budget).

        Returns
        -------
        u : ndarray, shape (N m,)
        status : str
        iterations : int
        kkt : float
            ``||grad L||_inf`` at the answer.

        """
        lam_lo = np.full(self.mr, self.rf.lam_min)
        lam_hi = np.full(self.mr, LAM_CAP)
        a = alpha * (1.0 - ALPHA_MARGIN)
        if lam_fixed is not None:
            lam_lo = lam_hi = np.broadcast_to(lam_fixed, (self.mr,)).astype(float)
            lam0 = lam_lo
            a = 1e9    # budget off
        else:
            lam0 = self._lam_start(u_init, x0, alpha) if lam_init is None else lam_init
        x_init = np.concatenate([np.ravel(u_init), lam0])
        lbx = np.concatenate([self.u_lo, lam_lo])
        ubx = np.concatenate([self.u_hi, lam_hi])
        xs, out, stats = self._run(self.joint, x_init, lbx, ubx, x0, a, self.n_rows + 1)
        kkt = self.joint_kkt(out['x'], np.concatenate([x0, [a]]), out['lam_g'], out['lam_x'])
        return (self._clip(xs[:self.nu]), stats['return_status'], int(stats['iter_count']),
                float(np.max(np.abs(np.array(kkt)))) if self.nu else 0.0)

    def solve_least_risk(self, u_init: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, str]:
        """Feasibility solve: minimise ``sum r(lam)`` subject to the rows, from ``u_init``."""
        x_init = np.concatenate([np.ravel(u_init), self._lam_start(u_init, x0, 0.5)])
        lbx = np.concatenate([self.u_lo, np.full(self.mr, self.rf.lam_min)])
        ubx = np.concatenate([self.u_hi, np.full(self.mr, LAM_CAP)])
        xs, _, stats = self._run(self.feas, x_init, lbx, ubx, x0, 0.0, self.n_rows)
        return self._clip(xs[:self.nu]), stats['return_status']

    def solve_maxmin(self, u_init: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, float, str]:
        """Max-min solve: maximise ``t`` with ``E + t sigma <= h``, from ``u_init``."""
        t0 = float(np.clip(np.min(self.rho(u_init, x0), initial=T_CAP), -10.0, T_CAP))
        x_init = np.concatenate([np.ravel(u_init), [t0]])
        lbx = np.concatenate([self.u_lo, [-T_CAP]])
        ubx = np.concatenate([self.u_hi, [T_CAP]])
        xs, _, stats = self._run(self.maxmin, x_init, lbx, ubx, x0, 0.0, self.n_rows)
        u = self._clip(xs[:self.nu])
        rho = self.rho(u, x0)
        return u, float(np.min(rho, initial=T_CAP)), stats['return_status']


_CACHE: dict[tuple[str, str], JointNlp] = {}


def joint_nlp(scenario: Scenario, bound: str | Any) -> JointNlp:
    """Return the CasADi programs of a scenario and bound (built on first use, kept in memory)."""
    key = (scenario.fingerprint(), risk_function(bound).name)
    nlp = _CACHE.get(key)
    if nlp is None:
        nlp = _CACHE[key] = JointNlp(scenario, bound)
    return nlp


def least_risk_nlp(scenario: Scenario, x0: np.ndarray | None, bound: str | Any, *,
                   seed: int = 0, random_starts: int = 1) -> LeastRiskResult:
    """
    Feasibility NLP: the least ``sum r(rho_i(U))`` over plans with ``rho_i >= lam_min``.

    First the convex U-step with every ``lam_i = lam_min`` (the cheapest plan with ``rho >=
    lam_min``), then the max-min-lambda plan from it (or from zero when it has none), then the
    feasibility NLP from both and from seeded random plans. Each plan's risk is recomputed by
    :func:`certify_plan`.

    Parameters
    ----------
    scenario : Scenario
        The problem.
    x0 : ndarray, shape (n,), optional
        Initial state (default: the scenario's).
    bound : str
        Tail bound name.
    seed : int
        Seed of the random starts.
    random_starts : int
        Number of random starts.

    Returns
    -------
    LeastRiskResult

    """
    start = time.perf_counter()
    nlp = joint_nlp(scenario, bound)
    x0 = scenario.x0 if x0 is None else np.asarray(x0, float)
    rng = np.random.default_rng(seed)
    zero = np.zeros(nlp.nu)
    relaxed = nlp.solve_joint(zero, x0, 1.0, lam_fixed=nlp.rf.lam_min)[0]
    feasible = certify_plan(scenario, x0, relaxed, np.inf, bound, nlp.moments).feasible
    mm_u, _, _ = nlp.solve_maxmin(relaxed if feasible else zero, x0)
    inits = [mm_u, relaxed] + [_random_plan(nlp, rng) for _ in range(random_starts)]
    best, best_u = float('inf'), None
    for u0 in inits:
        u, _ = nlp.solve_least_risk(u0, x0)
        for cand in (u, u0):
            cert = certify_plan(scenario, x0, cand, np.inf, bound, nlp.moments)
            if cert.feasible and cert.risk_bound < best:
                best, best_u = cert.risk_bound, cand
    mm_true = certify_plan(scenario, x0, mm_u, np.inf, bound, nlp.moments)
    mm_lam = float(np.min(mm_true.lambdas[nlp.random], initial=np.inf))
    return LeastRiskResult(best, None if best_u is None else best_u.reshape(scenario.horizon, -1),
                           mm_lam, mm_u.reshape(scenario.horizon, -1),
                           time.perf_counter() - start)


def _random_plan(nlp: JointNlp, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(nlp.u_lo, nlp.u_hi)


def solve_joint_nlp(scenario: Scenario, x0: np.ndarray | None = None, alpha: float | None = None,
                    bound: str | Any = 'vp', starts: Sequence[str] = DEFAULT_STARTS, *,
                    u0: np.ndarray | None = None, seed: int = 0) -> NlpResult:
    """
    Solve the joint problem by multistart IPOPT and keep the cheapest certified plan.

    Parameters
    ----------
    scenario : Scenario
        The problem.
    x0 : ndarray, shape (n,), optional
        Initial state (default: the scenario's).
    alpha : float, optional
        Joint risk budget (default: the scenario's).
    bound : str
        Tail bound name (``vp``, ``cantelli``, ``gaussian``).
    starts : sequence of str
        Starting plans, in order: ``zero``; ``uniform`` (the convex U-step with the budget
        spread evenly, ``r(lam_i) = alpha / M``); ``relaxed`` (the U-step with every
        ``lam_i = lam_min``, the cheapest plan with ``rho >= lam_min``); ``maxmin`` (the plan
        of largest ``min_i rho_i``); ``least_risk`` (the plan of :func:`least_risk_nlp`);
        ``random`` (a seeded uniform draw in the input box, new at each occurrence). Each
        start's plan is a candidate too, then the joint NLP runs from it. When none
        certifies, ``least_risk`` runs as well (if it was not among them).
    u0 : ndarray, shape (N, m), optional
        A further start (e.g. the package's own plan), run last as ``user``.
    seed : int
        Seed of the random starts.

    Returns
    -------
    NlpResult

    """
    t_start = time.perf_counter()
    nlp = joint_nlp(scenario, bound)
    rf = nlp.rf
    x0 = scenario.x0 if x0 is None else np.asarray(x0, float)
    alpha = scenario.alpha if alpha is None else float(alpha)
    rng = np.random.default_rng(seed)
    zero = np.zeros(nlp.nu)
    outcomes: list[StartOutcome] = []
    best: dict[str, Any] = {'cost': float('inf'), 'u': None, 'start': '', 'kkt': float('nan'),
                            'cert': None}
    least = {'risk': float('nan'), 'maxmin': float('nan')}

    def consider(u: np.ndarray, name: str, kkt: float) -> PlanCertificate:
        cert = certify_plan(scenario, x0, u, alpha, rf.name, nlp.moments)
        cost = float(np.sum(u * u))
        if cert.certified and cost < best['cost']:
            best.update(cost=cost, u=u, start=name, kkt=kkt, cert=cert)
        return cert

    def start_plan(name: str) -> np.ndarray:
        if name == 'zero':
            return zero
        if name == 'uniform':
            lam_u = max(float(rf.inverse(np.array(alpha / max(nlp.mr, 1)))), rf.lam_min)
            return nlp.solve_joint(zero, x0, alpha, lam_fixed=lam_u)[0]
        if name == 'relaxed':
            return nlp.solve_joint(zero, x0, alpha, lam_fixed=rf.lam_min)[0]
        if name == 'maxmin':
            u, _, _ = nlp.solve_maxmin(zero, x0)
            lam = certify_plan(scenario, x0, u, np.inf, rf.name, nlp.moments).lambdas
            t = float(np.min(lam[nlp.random], initial=np.inf))
            least['maxmin'] = t if np.isnan(least['maxmin']) else max(t, least['maxmin'])
            return u
        if name == 'least_risk':
            lr = least_risk_nlp(scenario, x0, rf.name, seed=seed, random_starts=1)
            least['risk'], least['maxmin'] = lr.least_risk, lr.max_min_lambda
            return zero if lr.inputs is None else np.ravel(lr.inputs)
        if name == 'random':
            return _random_plan(nlp, rng)
        if name == 'user':
            return np.ravel(np.asarray(u0, float))
        raise ValueError(f'unknown start {name!r}; expected one of {", ".join(ALL_STARTS)}')

    def run(name: str, label: str) -> None:
        t0 = time.perf_counter()
        init = start_plan(name)
        consider(init, f'{label} (start plan)', float('nan'))
        u, status, iters, kkt = nlp.solve_joint(init, x0, alpha)
        cert = consider(u, label, kkt)
        outcomes.append(StartOutcome(
            label, status, float(np.sum(u * u)) if cert.certified else float('inf'),
            cert.certified, cert.risk_bound, iters, time.perf_counter() - t0,
            u.reshape(scenario.horizon, -1)))

    names = list(starts) + (['user'] if u0 is not None else [])
    for k, name in enumerate(names):     # repeated starts are labelled random#1, random#2...
        label = f'{name}#{names[:k + 1].count(name)}' if names.count(name) > 1 else name
        run(name, label)
    if best['u'] is None and 'least_risk' not in names:
        run('least_risk', 'least_risk')
    wall = time.perf_counter() - t_start
    if best['u'] is None:
        return NlpResult(False, float('inf'), None, None, least['risk'], least['risk'],
                         least['maxmin'], wall, float('nan'), '', outcomes)
    cert = best['cert']
    return NlpResult(True, best['cost'], best['u'].reshape(scenario.horizon, -1), cert.lambdas,
                     cert.risk_bound, least['risk'], least['maxmin'], wall, best['kkt'],
                     best['start'], outcomes)


def mean_lp_feasible(scenario: Scenario, x0: np.ndarray | None = None) -> bool:
    """
    Tell whether some admissible plan puts every mean inside its half-space (HiGHS LP).

    ``rho_i >= lam_min >= 0`` needs ``E_i <= h_i``, so an infeasible LP proves that no plan
    exists for any bound and any alpha. Box input sets only.
    """
    from scipy.optimize import linprog
    if scenario.inputs.kind is not InputSetKind.BOX:
        raise NotImplementedError('box input sets only')
    mom = compile_problem(scenario).moments
    x0 = scenario.x0 if x0 is None else np.asarray(x0, float)
    lo = np.tile(scenario.inputs.lower, scenario.horizon)
    hi = np.tile(scenario.inputs.upper, scenario.horizon)
    res = linprog(np.zeros(lo.size), A_ub=mom.e_u, b_ub=mom.h - mom.e_x0 @ x0,
                  bounds=list(zip(lo, hi)), method='highs')
    if res.status not in (0, 2):
        raise RuntimeError(f'LP failed: {res.message}')
    return res.status == 0


def lam_min_socp_status(scenario: Scenario, x0: np.ndarray | None, bound: str | Any) -> str:
    """
    Conic status of ``{U admissible: E_i + lam_min sigma_i <= h_i for every i}`` (Clarabel).

    A convex feasibility problem: ``infeasible`` (with Clarabel's certificate) proves that no
    plan has ``rho_i >= lam_min`` everywhere, hence none for any alpha. Box input sets only.

    Returns
    -------
    str
        cvxpy's status (``optimal`` when such a plan exists, ``infeasible`` when none).

    """
    import cvxpy as cp
    if scenario.inputs.kind is not InputSetKind.BOX:
        raise NotImplementedError('box input sets only')
    rf = risk_function(bound)
    mom = compile_problem(scenario).moments
    x0 = scenario.x0 if x0 is None else np.asarray(x0, float)
    u = cp.Variable(mom.e_u.shape[1])
    lo = np.tile(scenario.inputs.lower, scenario.horizon)
    hi = np.tile(scenario.inputs.upper, scenario.horizon)
    rhs = mom.h - mom.e_x0 @ x0
    cons = [u >= lo, u <= hi]
    for i in range(mom.size):
        fi = mom.f[i][np.any(mom.f[i] != 0.0, axis=1)]
        if fi.size == 0 and mom.c[i] == 0.0:
            cons.append(mom.e_u[i] @ u <= rhs[i])
            continue
        stack = cp.hstack([fi @ u, np.array([mom.c[i]])]) if fi.size else np.array([mom.c[i]])
        cons.append(mom.e_u[i] @ u + rf.lam_min * cp.norm(stack, 2) <= rhs[i])
    prob = cp.Problem(cp.Minimize(0), cons)
    prob.solve(solver=cp.CLARABEL)
    return str(prob.status)
