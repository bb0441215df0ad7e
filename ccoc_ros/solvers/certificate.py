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
Certificates: of a plan (:func:`certify`), and of infeasibility (:func:`proof_reason`).

A plan is returned only if it passes :func:`certify`, checked on the final ``U`` in floating
point, not on the solver's view of it. ``INFEASIBLE`` is claimed only when the program with
every multiplier at :meth:`~ccoc_ros.bounds.base.TailBound.least_lam` has no solution, and that
is verified in floating point by a Farkas ray on the program with the true right-hand sides
(:func:`infeasibility_verified`; :func:`proof_reason` says so): a solver's status, or the
infeasibility of the tightened program the U-step solves, proves nothing by itself.
"""

from __future__ import annotations

from ccoc_ros.bounds.base import TailBound
from ccoc_ros.model.moments import Moments
from ccoc_ros.solvers import conic
from ccoc_ros.solvers.result import Certificate
import numpy as np


def certify(moments: Moments, x0: np.ndarray, u: np.ndarray, lam: np.ndarray,
            bound: TailBound, alpha: float) -> Certificate:
    """
    Check a plan against the reformulated joint chance constraint, in floating point.

    Certified when, for every half-space with ``std > 0``, ``E + lam std <= h`` and
    ``lam >= lam_min``; for every half-space with ``std == 0``, ``E <= h``; and
    ``sum r(lam) <= alpha`` over the half-spaces with ``std > 0``.

    Parameters
    ----------
    moments : Moments
        Moment maps of the scenario.
    x0 : ndarray, shape (n,)
        Initial state.
    u : ndarray, shape (N, m)
        Plan, one row per step (input units, m/s for impulses).
    lam : ndarray, shape (M,)
        Multiplier of each half-space (standard deviations).
    bound : TailBound
        Tail bound turning a std into a risk.
    alpha : float
        Joint violation probability allowed.

    Returns
    -------
    Certificate

    """
    mean = moments.mean(u, x0)
    std = moments.std(u)
    random = std > 0.0
    risk = np.where(random, bound.risk(lam), 0.0)
    total = float(np.sum(risk))
    reason = ''
    bad = np.nonzero(random & (mean + lam * std > moments.h))[0]
    det = np.nonzero(~random & (mean > moments.h))[0]
    low = np.nonzero(random & (lam < bound.lam_min))[0]
    if not np.all(np.isfinite(u)):
        reason = 'plan has non-finite entries'
    elif det.size:
        reason = f'deterministic half-space {int(det[0])} violated'
    elif bad.size:
        i = int(bad[0])
        reason = (f'half-space {i} (step {int(moments.step[i])}): E + lam std exceeds h by '
                  f'{mean[i] + lam[i] * std[i] - moments.h[i]:.3g}')
    elif low.size:
        reason = f'lambda below the bound minimum {bound.lam_min:.6g} at half-space {int(low[0])}'
    elif total > alpha:
        reason = f'risk bound {total:.6g} exceeds alpha {alpha:.6g}'
    return Certificate(certified=reason == '', reason=reason, risk_bound=total, risk=risk,
                       mean=mean, std=std)


def proof_reason(lam: float) -> str:
    """Reason text of a proven infeasibility."""
    return ('infeasible for every risk allocation: the lam_min program has no solution (no '
            f'plan meets E + {lam:.4g} std <= h on all half-spaces, and every certified '
            f'allocation needs lam >= {lam:.4g})')


def infeasibility_verified(moments: Moments, x0: np.ndarray, lam: float, low: np.ndarray,
                           high: np.ndarray) -> bool:
    """
    Prove in floating point that no plan in the box meets ``E + lam std <= h`` everywhere.

    The program is written against the true ``h`` (not the U-step's tightened one) as
    ``A U + s = b``, ``s`` in the nonnegative cone (the deterministic half-spaces, the box) and
    one second-order cone per random half-space, ``((h_i - E_i(U)) / lam, F_i U, c_i)``.
    Clarabel's dual point (whatever its status says) is a Farkas ray when the sound dual bound
    of the feasibility problem at it (:func:`~ccoc_ros.solvers.dual_bound.dual_bound`) is
    positive: then no ``U`` in the box satisfies the constraints.

    Parameters
    ----------
    moments, x0
        As in :func:`certify`.
    lam : float
        The multiplier of every half-space, > 0.
    low, high : ndarray, shape (N m,)
        The input box, stacked over the steps (finite).

    Returns
    -------
    bool
        True only with a verified ray; False when the solve fails or the ray does not verify.

    """
    import clarabel
    import scipy.sparse as sp
    from ccoc_ros.solvers.dual_bound import dual_bound
    if not (lam > 0.0 and np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        return False
    big_m, n = moments.e_u.shape
    f = moments.f.reshape(big_m, -1, n)
    base = moments.h - moments.e_x0 @ np.asarray(x0, float)
    random = np.any(f != 0.0, axis=(1, 2)) | (moments.c > 0.0)
    fixed = np.flatnonzero(~random)
    eye = np.eye(n)
    blocks = [moments.e_u[fixed], eye, -eye]
    rhs = [base[fixed], high, -low]
    soc = []
    for i in np.flatnonzero(random):
        rows = f[i][np.any(f[i] != 0.0, axis=1)]
        noise = [np.zeros((1, n))] if moments.c[i] > 0.0 else []
        blocks += [moments.e_u[i][None] / lam, -rows, *noise]
        rhs += [np.array([base[i] / lam]), np.zeros(rows.shape[0]),
                *([np.array([moments.c[i]])] if noise else [])]
        soc.append(1 + rows.shape[0] + len(noise))
    a = sp.csc_matrix(np.vstack(blocks))
    b = np.concatenate(rhs)
    linear = fixed.size + 2 * n
    cones = [clarabel.NonnegativeConeT(linear)] + [clarabel.SecondOrderConeT(d) for d in soc]
    settings = conic.settings()
    zero = np.zeros(n)
    try:
        sol = clarabel.DefaultSolver(sp.csc_matrix((n, n)), zero, a, b, cones, settings).solve()
    except BaseException as exc:    # Clarabel raises PanicException, no Exception subclass
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        return False
    z = np.asarray(sol.z, float)
    if z.size != b.size or not np.all(np.isfinite(z)):
        return False
    return dual_bound(zero, zero, a, b, z, linear, soc, low, high) > 0.0
