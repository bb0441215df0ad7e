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
The joint problem in ``(U, lam)``, solved in the reduced space of plans ``U``.

For a plan ``U`` the best multipliers are the largest it supports, ``lam_i = rho_i(U) =
(h_i - margin_i - E_i(U)) / sigma_i(U)``, so the joint problem is

    minimise  J(U)  s.t.  phi(U) = sum_i r(rho_i(U)) <= alpha,  U in the input box

and ``rho_i(U) >= lam_min``. Below the bound's ``r(lam_min)`` (VP: 1/6) ``phi <= alpha`` implies
that (the continued risk below ``lam_min`` is at least ``r(lam_min)``); at or above it the phases
accept only plans with every ``rho_i >= lam_min`` (:attr:`JointProblem.strict`). Every such plan
with ``phi(U) <= alpha`` is certified by ``lam = rho(U)``. Two phases, both Newton methods on the
exact risk function with its exact gradient and Hessian (the problem has ``N m`` unknowns):

- **feasibility**: minimise ``phi`` (extended below ``lam_min`` by its second-order Taylor
  polynomial, so that any start may be used) over the box, by projected Newton steps with an
  Armijo search, until ``phi <= alpha``; the least value reached is the answer when no certified
  plan is found.
- **optimality**: from a certified plan, sequential quadratic programming on the KKT system of
  the problem above (one general constraint, box handled by an active set), every accepted
  iterate restored onto ``phi <= alpha`` and certified, cost strictly decreasing, until the KKT
  residual vanishes: a first-order point of the joint problem.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
import time
from types import ModuleType
from typing import Any

from ccoc_ros.bounds.base import TailBound
from ccoc_ros.solvers.joint.risk import kernels, ReducedRisk, RiskEval
import numpy as np
from scipy.linalg import cho_factor, cho_solve
from scipy.linalg.lapack import dpotrf as _potrf

# The optimality phase keeps phi below alpha times this, so that the certificate, summing in
# another order, never finds the budget exceeded.
_BUDGET = 1.0 - 1e-9


def _free(u: np.ndarray, g: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Variables not held at a bound by the gradient ``g`` (descent pushes them outward)."""
    tol = 1e-12 * np.maximum(1.0, np.abs(upper - lower))
    return ~(((u <= lower + tol) & (g > 0.0)) | ((u >= upper - tol) & (g < 0.0)))


def _block(h: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Rows and columns ``free`` of ``h`` (``h`` itself when every variable is free)."""
    return h if free.all() else h[np.ix_(free, free)]


def _pd(h: np.ndarray, shift: bool) -> np.ndarray:
    """
    Return a symmetric positive-definite modification of ``h``: ``h - floor I`` when that is one.

    ``h - floor I`` is kept when it has a Cholesky factor (every eigenvalue of ``h`` above
    ``floor``, ``1e-10`` times the largest absolute row sum, which bounds the greatest
    eigenvalue): the test's factor is then the Newton system's, and the kernels factorise once;
    the step moves by ~1e-10 of itself. Otherwise, with ``shift``, ``h + tau I`` for the least
    ``tau`` of a doubling
    sequence from ``max(-min diag h, 0) + 1e-3 top`` with a Cholesky factor (Nocedal and
    Wright, Algorithm 3.3: the feasibility phase, where it took a third of the Newton steps
    the eigendecomposition took at N = 40); without, the absolute eigenvalues floored (the
    optimality phase: shifted steps stalled it on the Gaussian bound). Raises ``LinAlgError``
    on a non-finite ``h``.
    """
    if not np.all(np.isfinite(h)):
        raise np.linalg.LinAlgError('non-finite Hessian')
    n = h.shape[0]
    if n == 0:
        return h
    top = float(np.max(np.sum(np.abs(h), axis=1)))
    eye = np.eye(n)
    kept = h - max(1e-10 * top, 1e-300) * eye
    if _potrf(kept, lower=1)[1] == 0:
        return kept
    if not shift:
        vals, vecs = np.linalg.eigh(h)
        vals = np.maximum(np.abs(vals), max(1e-10 * float(np.max(np.abs(vals))), 1e-300))
        return (vecs * vals) @ vecs.T
    tau = max(-float(np.min(np.diag(h))), 0.0) + max(1e-3 * top, 1e-300)
    for _ in range(1100):
        shifted = h + tau * eye
        if _potrf(shifted, lower=1)[1] == 0:
            return shifted
        tau *= 2.0
    raise np.linalg.LinAlgError('no positive-definite shift')


@dataclass(frozen=True)
class PhaseResult:
    """
    Outcome of a phase.

    Attributes
    ----------
    u : ndarray, shape (n,)
        Last accepted plan.
    phi : float
        Its total risk.
    iterations : int
        Newton iterations taken.
    kkt : float
        First-order residual at ``u`` (relative; optimality phase only, else ``nan``).
    evaluation : RiskEval or None
        The risk of ``u`` with its gradient and Hessian, when the phase has it (the next
        phase starts from it instead of evaluating the same plan again).

    """

    u: np.ndarray
    phi: float
    iterations: int
    kkt: float = float('nan')
    evaluation: RiskEval | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class JointProblem:
    """
    What both phases work on: the risk function at one initial state, bound, level and box.

    Attributes
    ----------
    risk : ReducedRisk
        The risk function of the compiled problem.
    x0 : ndarray, shape (state dimension,)
        Initial state.
    bound : TailBound
        Tail bound turning a std into a risk.
    alpha : float
        Joint violation probability allowed.
    lower, upper : ndarray, shape (n,)
        Input box, stacked over the steps.

    """

    risk: ReducedRisk
    x0: np.ndarray
    bound: TailBound
    alpha: float
    lower: np.ndarray
    upper: np.ndarray
    compiled: bool = True

    @cached_property
    def kernel(self) -> tuple[ModuleType, tuple[Any, ...]] | None:
        """Return the compiled phases and their leading arguments (None: the numpy phases run)."""
        if not self.compiled:
            return None
        args = self.risk.kernel_args(self.x0, self.bound, self.alpha)
        mod = kernels() if args is not None else None
        return None if mod is None or args is None else (mod, args)

    @cached_property
    def strict(self) -> bool:
        """
        Tell whether ``lam_i >= lam_min`` must be checked apart from the budget.

        Below the bound's :attr:`~ccoc_ros.bounds.base.TailBound.max_risk` (VP: 1/6) the
        budget implies it (the continued risk below ``lam_min`` is at least that); at or above
        it a plan within the budget may still have a half-space below ``lam_min``, which no
        certificate accepts: the phases then accept only plans with every ``rho_i >=
        lam_min``.
        """
        return self.alpha >= self.bound.max_risk

    def admissible(self, rho: np.ndarray) -> bool:
        """
        Tell whether every supported multiplier is at or above ``lam_min`` where that matters.

        Parameters
        ----------
        rho : ndarray, shape (M,)
            Supported multipliers of a plan (``inf`` where the std is zero).

        Returns
        -------
        bool

        """
        return not self.strict or bool(np.all(rho >= self.bound.lam_min))

    def admits(self, u: np.ndarray) -> bool:
        """
        Tell whether a plan's supported multipliers are admissible (:meth:`admissible`).

        Evaluates the plan only where that matters (:attr:`strict`).

        Parameters
        ----------
        u : ndarray, shape (n,)
            Stacked plan, as :meth:`rho` takes it.

        Returns
        -------
        bool

        """
        return not self.strict or self.admissible(self.rho(u)[1])

    @cached_property
    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """Return ``lower`` and ``upper`` as contiguous float arrays (the kernels' types)."""
        return (np.ascontiguousarray(self.lower, dtype=float),
                np.ascontiguousarray(self.upper, dtype=float))

    def rho(self, u: np.ndarray) -> tuple[float, np.ndarray]:
        """
        Evaluate the total risk of a plan and the multipliers it supports.

        Parameters
        ----------
        u : ndarray, shape (n,)
            Stacked plan.

        Returns
        -------
        tuple
            ``phi`` (float) and ``rho`` (M,).

        """
        if self.kernel is not None:
            mod, args = self.kernel
            phi, rho, _, _ = mod.evaluate(*args, np.ascontiguousarray(u, dtype=float), 0)
            return float(phi), rho
        ev = self.risk.evaluate(u, self.x0, self.bound, alpha=self.alpha)
        return ev.phi, ev.rho


def feasibility(problem: JointProblem, u0: np.ndarray, *, max_iterations: int = 60,
                target: float = 0.98, deadline: float | None = None) -> PhaseResult:
    """
    Drive the total risk down from ``u0`` until ``phi <= target * alpha`` or a local minimum.

    Parameters
    ----------
    problem : JointProblem
        Risk function, initial state, bound, alpha and input box.
    u0 : ndarray, shape (n,)
        Start plan (inside the box).
    max_iterations : int
        Most Newton iterations.
    target : float
        Stop once ``phi`` is below this share of ``alpha``.
    deadline : float, optional
        ``time.perf_counter()`` value after which no new iteration starts.

    Returns
    -------
    PhaseResult
        ``phi`` is the (continued) total risk of ``u``.

    """
    if problem.kernel is not None:
        mod, args = problem.kernel
        u, total = np.ascontiguousarray(u0, dtype=float), 0
        # Without a deadline one call runs the phase; with one, one iteration a call.
        chunk = max_iterations if deadline is None else 1
        while True:
            u, phi, it, done = mod.feasibility(*args, u, *problem.box, target,
                                               min(chunk, max_iterations - total))
            total += it
            if (done or total >= max_iterations or deadline is None
                    or time.perf_counter() > deadline):
                return PhaseResult(u, float(phi), total)
    risk, x0, bound, alpha = problem.risk, problem.x0, problem.bound, problem.alpha
    lower, upper = problem.lower, problem.upper
    u = np.clip(u0, lower, upper)
    ev = risk.evaluate(u, x0, bound, order=2, alpha=alpha)
    it = 0
    for it in range(1, max_iterations + 1):
        if (ev.phi <= target * alpha and problem.admissible(ev.rho)) or (
                deadline is not None and time.perf_counter() > deadline):
            break
        assert ev.grad is not None and ev.hess is not None
        free = _free(u, ev.grad, lower, upper)
        d = np.zeros_like(u)
        if np.any(free):
            try:
                d[free] = -np.linalg.solve(_pd(_block(ev.hess, free), True), ev.grad[free])
            except np.linalg.LinAlgError:
                break
        slope = float(ev.grad @ d)
        if not slope < 0.0:
            break
        t, accepted = 1.0, None
        while t > 1e-10:
            trial = np.clip(u + t * d, lower, upper)
            tev = risk.evaluate(trial, x0, bound, order=0, alpha=alpha)
            if tev.phi <= ev.phi + 1e-4 * float(ev.grad @ (trial - u)):
                accepted = trial
                break
            t *= 0.5
        if accepted is None:
            break
        if ev.phi - tev.phi <= 1e-14 * max(ev.phi, 1e-300):
            u = accepted
            ev = risk.evaluate(u, x0, bound, order=2, alpha=alpha)
            break
        u = accepted
        ev = risk.evaluate(u, x0, bound, order=2, alpha=alpha)
    return PhaseResult(u, ev.phi, it, evaluation=ev if ev.hess is not None else None)


def optimality(problem: JointProblem, u0: np.ndarray, *, max_iterations: int = 50,
               tolerance: float = 1e-9, deadline: float | None = None,
               evaluation: RiskEval | None = None) -> PhaseResult:
    """
    SQP from a certified plan to a first-order point of ``min U^T U  s.t.  phi(U) <= alpha``.

    Parameters
    ----------
    problem : JointProblem
        Risk function, initial state, bound, alpha and input box.
    u0 : ndarray, shape (n,)
        Certified start plan (``phi(u0) <= alpha``).
    max_iterations : int
        Most SQP iterations.
    tolerance : float
        Relative KKT residual at which the search stops.
    deadline : float, optional
        ``time.perf_counter()`` value after which no new iteration starts.
    evaluation : RiskEval, optional
        ``risk.evaluate(u0, order=2)`` when the caller has it (``u0`` inside the box).

    Returns
    -------
    PhaseResult
        Every accepted iterate has ``phi <= alpha``, and the cost never rose.

    """
    if problem.kernel is not None:
        mod, args = problem.kernel
        u, nu, step, total = np.ascontiguousarray(u0, dtype=float), float('nan'), 1.0, 0
        chunk = max_iterations if deadline is None else 1
        while True:
            u, phi, it, kkt, nu, step, done = mod.optimality(
                *args, u, *problem.box, min(chunk, max_iterations - total), tolerance, nu, step)
            total += it
            if (done or total >= max_iterations or deadline is None
                    or time.perf_counter() > deadline):
                return PhaseResult(u, float(phi), total, float(kkt))
    risk, x0, bound, alpha = problem.risk, problem.x0, problem.bound, problem.alpha
    lower, upper = problem.lower, problem.upper
    cap = alpha * _BUDGET
    u = np.clip(u0, lower, upper)
    ev = evaluation
    if ev is None or ev.hess is None or not np.array_equal(u, u0):
        ev = risk.evaluate(u, x0, bound, order=2, alpha=alpha)
    if not ev.phi <= cap or not problem.admissible(ev.rho):
        return PhaseResult(u, ev.phi, 0)        # not certified: returned as it is
    assert ev.grad is not None and ev.hess is not None
    # The constraint is written log phi(U) <= log cap: the log of a sum of inverse-square-like
    # tails is far closer to linear in U, so the SQP model holds over longer steps. Where the
    # risk is negligible (a Gaussian tail far out underflows to 0, or every std is zero) the
    # constraint is flat there: the step is the pure cost step, cut back until phi <= cap.
    target = np.log(cap * (1.0 - 1e-10))
    a = _log_gradient(ev.grad, ev.phi)
    nu = max(-float(a @ (2.0 * u)) / max(float(a @ a), 1e-300), 0.0)
    cost = float(u @ u)
    kkt = float('nan')
    it = 0
    # Each search starts at twice the last step accepted (at most 1): far from the optimum the
    # SQP model holds over short steps only, and the halvings down to them cost evaluations.
    step = 1.0
    for it in range(1, max_iterations + 1):
        assert ev.grad is not None and ev.hess is not None
        g = 2.0 * u
        a = _log_gradient(ev.grad, ev.phi)                        # grad log phi
        free = _free(u, g + nu * a, lower, upper)
        nf = int(np.sum(free))
        kkt = _residual(g, a, nu, free, ev.phi, cap)
        if nf == 0 or kkt <= tolerance or (deadline is not None
                                           and time.perf_counter() > deadline):
            break
        af = a[free]
        d, z = np.zeros_like(u), np.zeros_like(u)
        if not np.any(af):      # negligible risk: the constraint is flat, pure cost step
            d[free], curv, nu_new = -u[free], 0.0, 0.0
        else:
            hess_log = _block(ev.hess, free) / ev.phi - np.outer(af, af)
            try:
                factor = cho_factor(_pd(2.0 * np.eye(nf) + nu * hess_log, False), lower=True)
            except np.linalg.LinAlgError:      # a degenerate Hessian (e.g. not finite): stop
                break
            # The KKT system [[H, a], [a^T, 0]] (d, nu) = (-g, t) by its Schur complement; z =
            # H^-1 a also serves the restoration (the correction of least model cost).
            y, zf = cho_solve(factor, -g[free]), cho_solve(factor, af)
            curv = float(af @ zf)
            if not curv > 0.0:
                break
            nu_new = (float(af @ y) - (target - np.log(ev.phi))) / curv
            z[free] = zf
            if nu_new < 0.0:     # the risk constraint would not bind: pure cost step
                d[free] = y
                nu_new = 0.0
            else:
                d[free] = y - nu_new * zf
        accepted = _search(problem, u, d, z, curv, cap, cost, min(1.0, 2.0 * step))
        if accepted is None:
            break
        u, ev, step = accepted
        new_cost = float(u @ u)
        gain, cost, nu = cost - new_cost, new_cost, nu_new
        if gain <= 1e-13 * cost:
            break
    else:
        assert ev.grad is not None
        a = _log_gradient(ev.grad, ev.phi)
        kkt = _residual(2.0 * u, a, nu, _free(u, 2.0 * u + nu * a, lower, upper), ev.phi, cap)
    return PhaseResult(u, ev.phi, it, kkt)


def _log_gradient(grad: np.ndarray, phi: float) -> np.ndarray:
    """Gradient of ``log phi``; zero where ``phi`` is (every tail negligible or underflowed)."""
    return grad / phi if phi > 0.0 else np.zeros_like(grad)


def _residual(g: np.ndarray, a: np.ndarray, nu: float, free: np.ndarray, phi: float,
              cap: float) -> float:
    """Relative KKT residual: stationarity on the free variables and complementarity."""
    scale = max(float(np.linalg.norm(g)), 1e-300)
    stationarity = float(np.linalg.norm((g + nu * a)[free])) / scale
    complementarity = 0.0
    if nu > 0.0:
        gap = max(np.log(cap) - np.log(max(phi, 1e-300)), 0.0)
        complementarity = nu * gap * float(np.linalg.norm(a)) / scale
    return max(stationarity, complementarity)


def _search(problem: JointProblem, u: np.ndarray, d: np.ndarray, z: np.ndarray, curv: float,
            cap: float, cost: float,
            t0: float = 1.0) -> tuple[np.ndarray, RiskEval, float] | None:
    """
    Backtrack along ``d`` from step ``t0``, restoring ``phi <= cap``: the first cheaper plan.

    A trial just outside the budget (``cap < phi <= 2 cap``) is moved back along ``-z``, ``z =
    H^-1 grad log phi`` of the SQP model (the correction that costs the model least: a
    second-order correction), by secant steps on ``log phi`` from the model's slope ``curv =
    grad log phi . z``: risk evaluations only. A flat step (``curv = 0``, no risk to restore
    along) is only cut back.

    Returns the plan, its evaluation (order 2) and the step accepted, or None.
    """
    risk, x0, bound, alpha = problem.risk, problem.x0, problem.bound, problem.alpha
    lower, upper = problem.lower, problem.upper
    aim = np.log(cap * (1.0 - 1e-9))
    t = t0
    for _ in range(12):
        trial = np.clip(u + t * d, lower, upper)
        ev = risk.evaluate(trial, x0, bound, order=0, alpha=alpha)
        phi, rho = ev.phi, ev.rho
        if curv > 0.0 and cap < phi <= 2.0 * cap:   # (far outside, a shorter step is cheaper)
            base, s, excess, slope = trial, 0.0, np.log(phi) - aim, -curv
            for _ in range(4):
                s_next = s - excess / slope
                moved = np.clip(base - s_next * z, lower, upper)
                ev = risk.evaluate(moved, x0, bound, order=0, alpha=alpha)
                phi_next = ev.phi
                if not 0.0 < phi_next < np.inf:
                    break
                excess_next = np.log(phi_next) - aim
                if excess_next != excess and (excess_next - excess) / (s_next - s) < 0.0:
                    slope = (excess_next - excess) / (s_next - s)
                s, excess, trial, phi, rho = s_next, excess_next, moved, phi_next, ev.rho
                if phi <= cap:
                    break
        if phi <= cap and problem.admissible(rho) and float(trial @ trial) < cost:
            return trial, risk.evaluate(trial, x0, bound, order=2, alpha=alpha), t
        t *= 0.5
    return None
