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
The reduced risk ``phi(U) = sum_i r(rho_i(U))`` of the joint problem, with exact derivatives.

For a plan ``U`` the best multipliers are the largest it supports, ``lam_i = rho_i(U) =
(h_i - margin_i - E_i(U)) / sigma_i(U)``; :class:`ReducedRisk` evaluates ``phi``, its gradient
and its Hessian (the tail bound continued below ``lam_min`` by its second-order Taylor
polynomial) for the Newton phases of :mod:`.newton`, and :func:`kernels` loads their compiled
mirror (:mod:`.kernels`, numba), which reads the arrays :meth:`ReducedRisk.kernel_args` packs.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import Any

from ccoc_ros.bounds.base import RationalTailBound, TailBound
from ccoc_ros.lazy import compiled_module
from ccoc_ros.model.moments import Moments
import numpy as np

# Half-spaces whose risk is below this share of alpha are left out of derivatives (their
# gradient is of the same negligible order); the risk itself is always summed in full.
_NEGLIGIBLE = 1e-13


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

        See :func:`ccoc_ros.solvers.joint.kernels.warm_up`: this keeps numba's import and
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
            :mod:`ccoc_ros.solvers.joint.kernels`.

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


def kernels() -> ModuleType | None:
    """
    Import the compiled phases (:func:`ccoc_ros.lazy.compiled_module`).

    Returns
    -------
    module or None
        :mod:`ccoc_ros.solvers.joint.kernels`, or None when it cannot be loaded (no writable
        folder for numba's cache: the numpy phases run, with one warning).

    """
    return compiled_module('ccoc_ros.solvers.joint.kernels',
                           'the default solve runs its numpy phases (5-10x slower)')
