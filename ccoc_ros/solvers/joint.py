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
import importlib
import os
import sys
import tempfile
import time
from types import ModuleType
from typing import Any
import warnings

from ccoc_ros.bounds.base import RationalTailBound, TailBound
from ccoc_ros.model.moments import Moments
import numpy as np
from scipy.linalg import cho_factor, cho_solve
from scipy.linalg.lapack import dpotrf as _potrf

# Half-spaces whose risk is below this share of alpha are left out of derivatives (their
# gradient is of the same negligible order); the risk itself is always summed in full.
_NEGLIGIBLE = 1e-13
# The optimality phase keeps phi below alpha times this, so that the certificate, summing in
# another order, never finds the budget exceeded.
_BUDGET = 1.0 - 1e-9


@dataclass(frozen=True)
class RiskEval:
    """
    Total risk of a plan and its derivatives.

    Attributes
    ----------
    phi : float
        ``sum_i r(rho_i)`` (``inf`` when a deterministic half-space is violated).
    rho : ndarray, shape (M,)
        Supported multipliers (``inf`` where the std is zero).
    grad : ndarray, shape (n,) or None
        Gradient of ``phi`` in ``U`` (``n = N m``).
    hess : ndarray, shape (n, n) or None
        Hessian of ``phi``.

    """

    phi: float
    rho: np.ndarray
    grad: np.ndarray | None = None
    hess: np.ndarray | None = None


class ReducedRisk:
    """
    ``phi(U) = sum_i r(rho_i(U))`` with exact derivatives, for one compiled problem.

    Parameters
    ----------
    moments : Moments
        Moment maps of the scenario.
    h_tight : ndarray, shape (M,)
        Right-hand sides less the certificate margin.

    """

    def __init__(self, moments: Moments, h_tight: np.ndarray) -> None:
        self.moments = moments
        self.h_tight = h_tight
        big_m, horizon, p, m = moments.w.shape
        self._shape = (horizon, m)
        # The std factor is block diagonal in the steps (xi_j independent across steps):
        # sigma_i^2 = sum_j u_j^T P_ij u_j + c_i^2 with P_ij = F_ij^T F_ij, (M, N, m, m).
        f = moments.f.reshape(big_m, horizon, p, horizon, m)
        diag = f[:, np.arange(horizon), :, np.arange(horizon), :]        # (N, M, p, m)
        self._p = np.einsum('jiam,jian->ijmn', diag, diag)
        # What the fused evaluation reads, laid out once: P by step (N, M m, m), for one batched
        # product giving every P_ij u_j; P flattened per half-space (M, N m m) for the
        # std-curvature term of the Hessian; c^2.
        self._p_steps = np.ascontiguousarray(self._p.transpose(1, 0, 2, 3).reshape(
            horizon, big_m * m, m))
        self._p_flat = np.ascontiguousarray(self._p.reshape(big_m, horizon * m * m))
        self._c2 = moments.c ** 2
        self._dims = (big_m, horizon, p, m)
        self._diag_rows = np.arange(horizon)
        self._p4 = np.ascontiguousarray(self._p)
        self._e_u = np.ascontiguousarray(moments.e_u)
        # Columns each half-space reads: up to its last step with a nonzero mean or std factor.
        used = (moments.e_u != 0.0).reshape(big_m, horizon, m).any(axis=2)
        used |= (self._p != 0.0).any(axis=(2, 3))
        last_step = np.where(used.any(axis=1), horizon - np.argmax(used[:, ::-1], axis=1), 0)
        self._width = np.ascontiguousarray(last_step * m, dtype=np.int64)
        # The cold start: the least-norm plan whose mean sits where the last step's half-spaces
        # are most slack (the least-squares fit of E_i(U) = h_i over those rows: the centre of
        # a target box given as +- pairs).
        last = moments.step == int(np.max(moments.step, initial=0))
        self._last = np.flatnonzero(last)
        self._fit = np.linalg.pinv(moments.e_u[last]) if last.any() else np.zeros((0, 0))

    def warm_up(self) -> None:
        """
        Load (or, in the first process, compile) the compiled phases before the first solve.

        See :func:`ccoc_ros.solvers.newton_kernels.warm_up`: this keeps numba's import and
        compilation out of the first plan's solve time.
        """
        mod = kernels()
        if mod is not None:
            mod.warm_up()

    def start_plan(self, x0: np.ndarray) -> np.ndarray:
        """
        Return the cold start of the feasibility phase: a closed form, no program solved.

        Parameters
        ----------
        x0 : ndarray, shape (state dimension,)
            Initial state.

        Returns
        -------
        ndarray, shape (n,)
            The least-norm plan putting the mean of the last step's half-spaces nearest their
            right-hand sides (not clipped to the input box).

        """
        mo = self.moments
        if not self._last.size:
            return np.zeros(mo.e_u.shape[1])
        rows = self._last
        return self._fit @ (self.h_tight[rows] - mo.e_x0[rows] @ x0)

    def kernel_args(self, x0: np.ndarray, bound: TailBound,
                    alpha: float) -> tuple[Any, ...] | None:
        """
        Return the leading arguments of the compiled phases, or None for a bound they lack.

        Parameters
        ----------
        x0 : ndarray, shape (state dimension,)
            Initial state.
        bound : TailBound
            Tail bound (its :attr:`~ccoc_ros.bounds.base.TailBound.compiled_tail`).
        alpha : float
            Joint violation probability allowed.

        Returns
        -------
        tuple or None
            ``(e_u, base, c2, p4, width, tail, alpha)`` of
            :mod:`ccoc_ros.solvers.newton_kernels`.

        """
        form = bound.compiled_tail
        mod = None if form is None else kernels()
        if form is None or mod is None:
            return None
        kind = {'rational': mod.RATIONAL, 'gaussian': mod.GAUSSIAN}[form[0]]
        tail = np.array([float(kind), form[1], form[2], bound.lam_min])
        base = np.ascontiguousarray(self.h_tight - self.moments.e_x0 @ np.asarray(x0, float))
        return self._e_u, base, self._c2, self._p4, self._width, tail, float(alpha)

    def evaluate(self, u: np.ndarray, x0: np.ndarray, bound: TailBound, *, order: int = 0,
                 alpha: float = 1.0) -> RiskEval:
        """
        Evaluate ``phi`` and, with ``order`` 1 or 2, its gradient and Hessian.

        Below ``lam_min`` the risk is continued by its second-order Taylor polynomial there,
        which keeps decreasing in ``lam`` and exceeds ``r(lam_min) >= alpha``: so ``phi <=
        alpha`` certifies the plan, and the feasibility phase may start anywhere. (The bounds'
        formulas are even in ``lam``: without the continuation a plan missing a target by
        many standard deviations would look safe.)

        Parameters
        ----------
        u : ndarray, shape (n,)
            Stacked plan ``U``.
        x0 : ndarray, shape (state dimension,)
            Initial state.
        bound : TailBound
            Tail bound turning a std into a risk.
        order : int
            Derivatives wanted (0, 1 or 2).
        alpha : float
            Scale of the risks left out of the derivatives.

        Returns
        -------
        RiskEval

        Notes
        -----
        One pass over layouts made once: ``P_ij`` by step (one batched product gives every
        ``P_i U``, and so every variance ``U^T P_i U``), the risk and its
        derivatives of a rational bound in closed form, and the Hessian as one product
        ``X^T C X`` of the stacked ``(drho, dsigma)`` rows. The tests check it against the plain
        form of the same formulas (``test/support/plain_risk.py``).

        """
        mo = self.moments
        big_m, horizon, p, m = self._dims
        mean = mo.e_x0 @ x0 + mo.e_u @ u
        ub = u.reshape(horizon, m)
        pu_steps = np.matmul(self._p_steps, ub[:, :, None]).reshape(horizon, big_m, m)
        var = np.matmul(pu_steps, ub[:, :, None]).sum(axis=0)[:, 0]      # U^T P_i U
        var += self._c2
        std = np.sqrt(var)
        slack = self.h_tight - mean
        random = std > 0.0
        every = bool(random.all())
        if not every and bool(np.any(~random & (slack < 0.0))):
            return RiskEval(float('inf'), np.full(mo.size, -np.inf))
        if every:
            rho = slack / std
            lam = rho
        else:
            with np.errstate(divide='ignore', invalid='ignore'):
                rho = np.where(random, slack / std, np.inf)
            lam = np.where(random, rho, bound.lam_min + 1.0)
        risk, d1, d2 = _risk_fast(lam, bound, order)
        if not every:
            risk = np.where(random, risk, 0.0)
        phi = float(risk.sum())
        if order == 0:
            return RiskEval(phi, rho)
        keep = risk > _NEGLIGIBLE * alpha
        keep |= lam < bound.lam_min
        if not every:
            keep &= random
        idx = np.flatnonzero(keep)
        n = u.size
        if idx.size == 0:         # every risk negligible: phi is flat here
            return RiskEval(phi, rho, np.zeros(n), np.zeros((n, n)) if order > 1 else None)
        pu = pu_steps.transpose(1, 0, 2).reshape(big_m, n)               # P_i U, (M, N m)
        whole = idx.size == big_m
        s_i = std if whole else std[idx]
        r_i = rho if whole else rho[idx]
        d1_i = d1 if whole else d1[idx]
        inv = 1.0 / s_i
        ds = (pu if whole else pu[idx]) * inv[:, None]                    # grad sigma
        drho = mo.e_u if whole else mo.e_u[idx]
        drho = -(drho + r_i[:, None] * ds) * inv[:, None]
        grad = d1_i @ drho
        if order == 1:
            return RiskEval(phi, rho, grad)
        # Hessian: sum_i r'' drho drho^T + r' (-(ds drho^T + drho ds^T) / s - rho H_sigma / s),
        # with H_sigma = (Q - ds ds^T) / s and Q_i = blockdiag_j P_ij; as X^T C X with
        # X = (drho; ds) and C = [[r'', -w], [-w, -wq]] diagonal blocks, w = r' / s.
        w = d1_i * inv
        wq = -w * r_i * inv
        d2_i = d2 if whole else d2[idx]
        x = np.concatenate([drho, ds])
        cx = np.concatenate([d2_i[:, None] * drho - w[:, None] * ds,
                             -w[:, None] * drho - wq[:, None] * ds])
        hess = x.T @ cx
        blocks = (wq @ (self._p_flat if whole else self._p_flat[idx])).reshape(horizon, m, m)
        view = hess.reshape(horizon, m, horizon, m)
        rows = self._diag_rows
        view[rows, :, rows, :] += blocks
        hess = hess + hess.T
        hess *= 0.5
        return RiskEval(phi, rho, grad, hess)

    @staticmethod
    def _risk(lam: np.ndarray, bound: TailBound,
              order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Risk, its first and second derivative in ``lam`` (Taylor-continued below)."""
        lo = bound.lam_min
        below = lam < lo
        at = np.where(below, lo, lam)
        risk = bound.risk(at)
        d1 = -bound.slope(at) if order else np.zeros_like(lam)
        d2 = -bound.slope_derivative(at) if order > 1 else np.zeros_like(lam)
        if np.any(below):
            t = np.where(below, lam - lo, 0.0)
            r0 = float(bound.risk(np.array(lo)))
            g0 = -float(bound.slope(np.array(lo)))
            c0 = max(-float(bound.slope_derivative(np.array(lo))), 0.0)
            risk = np.where(below, r0 + g0 * t + 0.5 * c0 * t * t, risk)
            d1 = np.where(below, g0 + c0 * t, d1)
            d2 = np.where(below, c0, d2)
        return risk, d1, d2


def _risk_fast(lam: np.ndarray, bound: TailBound,
               order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return :meth:`ReducedRisk._risk` of ``lam``, in closed form for a rational bound.

    A :class:`~ccoc_ros.bounds.base.RationalTailBound` at or above ``lam_min`` everywhere (the
    common case) takes the formulas of its risk, slope and slope derivative in a few
    operations; any other bound, or a ``lam`` below ``lam_min``, the general path.
    """
    if not isinstance(bound, RationalTailBound) or bool((lam < bound.lam_min).any()):
        return ReducedRisk._risk(lam, bound, order)
    lam2 = lam * lam
    q = lam2 + 1.0
    risk = bound.numerator / (bound.denominator * q)
    if not order:
        return risk, risk, risk
    scale = 2.0 * bound.numerator / bound.denominator
    q2 = q * q
    d1 = -(scale * lam / q2)
    if order < 2:
        return risk, d1, d1
    d2 = -(scale * (1.0 - 3.0 * lam2) / (q2 * q))
    return risk, d1, d2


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
            Stacked plan.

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


def kernels() -> ModuleType | None:
    """
    Import the compiled phases (numba; on first use, so that ``import ccoc_ros`` stays light).

    numba caches the machine code next to the module, or else under the user's cache folder;
    where neither is writable (a read-only install, no writable home) it refuses to import a
    cached function, so the cache moves to a folder of the system's temporary directory. Where
    no folder can hold it, the numpy phases run (with one warning).

    Returns
    -------
    module or None
        :mod:`ccoc_ros.solvers.newton_kernels`, or None when it cannot be loaded.

    """
    name = 'ccoc_ros.solvers.newton_kernels'
    if name in sys.modules or not _KERNEL_FAILURE:
        try:
            return importlib.import_module(name)
        except RuntimeError as exc:             # numba: "cannot cache function ..."
            if 'cannot cache' not in str(exc):
                raise
            sys.modules.pop(name, None)
            import numba
            folder = f'ccoc_ros-numba-{os.getuid()}'
            try:
                folder = os.path.join(tempfile.gettempdir(), folder)
                os.makedirs(folder, exist_ok=True)
                numba.config.CACHE_DIR = folder  # type: ignore[attr-defined]
                return importlib.import_module(name)
            except (OSError, RuntimeError) as again:
                sys.modules.pop(name, None)
                _KERNEL_FAILURE.append(f'{exc}; {folder}: {again}')
                warnings.warn("ccoc_ros: no writable folder for numba's cache "
                              f'({_KERNEL_FAILURE[0]}); the default solve runs its numpy '
                              'phases (5-10x slower). Set NUMBA_CACHE_DIR to a writable folder.',
                              RuntimeWarning, stacklevel=2)
    return None


#: Why the compiled phases could not be loaded (empty: they can, or were not tried).
_KERNEL_FAILURE: list[str] = []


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
