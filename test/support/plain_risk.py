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
The reduced risk of :mod:`ccoc_ros.solvers.joint` written plainly: the tests' reference.

The same formulas as ``ReducedRisk.evaluate``, one numpy expression each over the half-spaces
kept, without its fused layout; the tests check the fast path against it.
"""

from ccoc_ros.bounds.base import TailBound
from ccoc_ros.solvers.joint.risk import _NEGLIGIBLE, ReducedRisk, RiskEval
import numpy as np


def plain_evaluate(reduced: ReducedRisk, u: np.ndarray, x0: np.ndarray, bound: TailBound, *,
                   order: int = 0, alpha: float = 1.0) -> RiskEval:
    """
    Evaluate ``phi`` and its derivatives as ``reduced.evaluate(u, x0, bound, ...)`` does.

    ``reduced`` is the reduced risk of a compiled problem (its layouts are read); the other
    arguments and the result are those of ``ReducedRisk.evaluate``.
    """
    mo = reduced.moments
    mean = mo.mean(u, x0)
    ub = u.reshape(reduced._shape)
    pu = np.einsum('ijab,jb->ija', reduced._p, ub)                    # (M, N, m)
    var = np.einsum('ija,ja->i', pu, ub) + mo.c ** 2
    std = np.sqrt(var)
    slack = reduced.h_tight - mean
    random = std > 0.0
    if np.any(~random & (slack < 0.0)):
        return RiskEval(float('inf'), np.full(mo.size, -np.inf))
    with np.errstate(divide='ignore', invalid='ignore'):
        rho = np.where(random, slack / std, np.inf)
    lam = np.where(random, rho, bound.lam_min + 1.0)
    risk, d1, d2 = reduced._risk(lam, bound, order)
    risk = np.where(random, risk, 0.0)
    phi = float(np.sum(risk))
    if order == 0:
        return RiskEval(phi, rho)
    idx = np.nonzero(random & ((risk > _NEGLIGIBLE * alpha) | (lam < bound.lam_min)))[0]
    if idx.size == 0:         # every risk negligible: phi is flat here
        n = u.size
        return RiskEval(phi, rho, np.zeros(n), np.zeros((n, n)) if order > 1 else None)
    s_i, r_i, d1_i = std[idx], rho[idx], d1[idx]
    ds = pu[idx].reshape(idx.size, -1) / s_i[:, None]                # grad sigma
    drho = -(mo.e_u[idx] + r_i[:, None] * ds) / s_i[:, None]
    grad = drho.T @ d1_i
    if order == 1:
        return RiskEval(phi, rho, grad)
    # Hessian: sum_i r'' drho drho^T + r' (-(ds drho^T + drho ds^T) / s - rho H_sigma / s),
    # with H_sigma = (Q - ds ds^T) / s and Q_i = blockdiag_j P_ij.
    w = d1_i / s_i
    hess = (drho.T * d2[idx]) @ drho
    cross = (ds.T * w) @ drho
    hess -= cross + cross.T
    wq = -w * r_i / s_i
    hess -= (ds.T * wq) @ ds
    blocks = np.einsum('i,ijab->jab', wq, reduced._p[idx])             # (N, m, m)
    horizon, m = reduced._shape
    view = hess.reshape(horizon, m, horizon, m)
    view[np.arange(horizon), :, np.arange(horizon), :] += blocks
    return RiskEval(phi, rho, grad, 0.5 * (hess + hess.T))
