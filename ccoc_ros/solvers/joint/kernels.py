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
The two Newton phases of :mod:`ccoc_ros.solvers.joint`, compiled by numba.

The same algorithm as :func:`~ccoc_ros.solvers.joint.newton.feasibility` and
:func:`~ccoc_ros.solvers.joint.newton.optimality` (which stay the reference and the path of a bound
with no compiled tail), written as loops over the half-spaces so that one call runs a whole
phase: the numpy version spends its time in the overhead of a few hundred small array calls
per iteration (arrays of a few dozen rows), which compiled code does not have.

Imported only by :func:`ccoc_ros.solvers.joint.risk.kernels` (numba takes ~0.4 s to import); the
functions are compiled once and cached on disk (``cache=True``), so a later process only
loads them.

Tails: ``tail = (kind, a, b, lam_min)``, kind 0 a rational bound ``a / (b (lam^2 + 1))`` (VP,
Cantelli), kind 1 the Gaussian ``1 - Phi(lam)``; below ``lam_min`` both are continued by their
second-order Taylor polynomial, as in :meth:`~ccoc_ros.solvers.joint.risk.ReducedRisk.evaluate`.
The problem arrays: ``e_u`` (M, n) mean map of the plan, ``base`` (M,) right-hand sides less
the margin and the initial state's mean, ``c2`` (M,) squared noise std, ``p4`` (M, N, m, m)
the std factor ``P_ij`` by step, ``width`` (M,) int64 the columns of the plan a half-space
reads (the inputs before its step: every array of the row is zero beyond them).
"""

from __future__ import annotations

import math

from numba import njit, types
from numba.np.linalg import _BLAS, _LAPACK, ensure_blas, ensure_lapack
import numpy as np

RATIONAL, GAUSSIAN = 0, 1
# LAPACK as numba's own np.linalg calls it (scipy's LAPACK through numba's helper library, by
# symbol name, so the kernels stay cacheable), without np.linalg's error handling, which made
# the first process spend ~40 s compiling: dpotrf (Cholesky) and dsyevd (eigh).
ensure_lapack()
ensure_blas()
_POTRF = _LAPACK().numba_xxpotrf(types.float64)
_SYEVD = _LAPACK().numba_ez_xxxevd(types.float64)
_GEMM = _BLAS().numba_xxgemm(types.float64)
_KIND, _UPPER, _VECTORS = ord('d'), ord('U'), ord('V')
_PLAIN, _TRANSPOSED = ord('N'), ord('T')
PARTS = 3
# The constants of newton.py and risk.py (kept equal by test_newton_kernels).
NEGLIGIBLE = 1e-13
BUDGET = 1.0 - 1e-9
_INV_SQRT2 = 1.0 / math.sqrt(2.0)
_INV_SQRT2PI = 1.0 / math.sqrt(2.0 * math.pi)


@njit(cache=True)
def _tail_at(tail, lam):
    """Risk, slope magnitude and slope derivative of the tail at ``lam`` (no continuation)."""
    if tail[0] == RATIONAL:
        scale = 2.0 * tail[1] / tail[2]
        lam2 = lam * lam
        q = lam2 + 1.0
        return (tail[1] / (tail[2] * q), scale * lam / (q * q),
                scale * (1.0 - 3.0 * lam2) / (q * q * q))
    pdf = math.exp(-0.5 * lam * lam) * _INV_SQRT2PI
    return 0.5 * math.erfc(lam * _INV_SQRT2), pdf, -lam * pdf


@njit(cache=True)
def _tail(tail, lam):
    """Risk and its first two derivatives in ``lam``, Taylor-continued below ``lam_min``."""
    lo = tail[3]
    if lam < lo:
        r0, s0, sd0 = _tail_at(tail, lo)
        t = lam - lo
        c0 = max(-sd0, 0.0)
        return r0 - s0 * t + 0.5 * c0 * t * t, -s0 + c0 * t, c0
    r, s, sd = _tail_at(tail, lam)
    return r, -s, -sd


@njit(cache=True)
def _admissible(tail, alpha, rho):
    """Tell whether every ``rho_i >= lam_min`` where alpha does not imply it (``strict``)."""
    if alpha < _tail_at(tail, tail[3])[0]:
        return True
    for i in range(rho.size):
        if rho[i] < tail[3]:
            return False
    return True


@njit(cache=True)
def _indices(mask):
    count = 0
    for c in range(mask.size):
        count += mask[c]
    out = np.empty(count, dtype=np.int64)
    k = 0
    for c in range(mask.size):
        if mask[c]:
            out[k] = c
            k += 1
    return out


@njit(cache=True)
def evaluate(e_u, base, c2, p4, width, tail, alpha, u, order):
    """
    Return ``phi``, ``rho`` and, with ``order`` 1 or 2, the gradient and the Hessian.

    Arrays not computed are returned empty. ``phi`` is ``inf`` (every ``rho`` ``-inf``) when a
    deterministic half-space (zero std) is violated.
    """
    big_m, n = e_u.shape
    m = p4.shape[2]
    slack = base - e_u @ u
    store = order > 0               # P_i U is kept for the derivatives only
    pu = np.empty((big_m if store else 0, n))
    std = np.empty(big_m)
    rho = np.empty(big_m)
    risk = np.empty(big_m)
    d1 = np.empty(big_m)
    d2 = np.empty(big_m)
    keep = np.zeros(big_m, dtype=np.bool_)
    phi = 0.0
    for i in range(big_m):
        var = c2[i]
        for j in range(width[i] // m):      # the steps before the half-space's
            for a in range(m):
                s = 0.0
                for b in range(m):
                    s += p4[i, j, a, b] * u[j * m + b]
                if store:
                    pu[i, j * m + a] = s
                var += u[j * m + a] * s
        std[i] = math.sqrt(var)
    for i in range(big_m):
        if std[i] > 0.0:
            rho[i] = slack[i] / std[i]
            risk[i], d1[i], d2[i] = _tail(tail, rho[i])
            phi += risk[i]
            keep[i] = risk[i] > NEGLIGIBLE * alpha or rho[i] < tail[3]
        elif slack[i] < 0.0:
            return math.inf, np.full(big_m, -math.inf), np.empty(0), np.empty((0, 0))
        else:
            rho[i] = math.inf
    if order == 0:
        return phi, rho, np.empty(0), np.empty((0, 0))
    idx = _indices(keep)
    k = idx.size
    grad = np.zeros(n)
    if k == 0:
        return phi, rho, grad, np.zeros((n, n)) if order > 1 else np.empty((0, 0))
    if order == 1:
        for r in range(k):
            i = idx[r]
            inv = 1.0 / std[i]
            for c in range(width[i]):
                grad[c] -= d1[i] * (e_u[i, c] + rho[i] * pu[i, c] * inv) * inv
        return phi, rho, grad, np.empty((0, 0))
    # H = X^T C X with X = (drho; dsigma) by half-space and C = [[r'', -w], [-w, -wq]], plus
    # sum_i wq_i blockdiag_j P_ij: one product per group of half-spaces of equal width (a
    # half-space at step j reads the first j m columns), about a third of the whole product
    # at N = 40; each group's rows of X and C X are written straight into its own arrays.
    hess = np.zeros((n, n))
    one = np.ones(1)
    groups = n // m + 1
    count = np.zeros(groups, dtype=np.int64)
    for r in range(k):
        count[width[idx[r]] // m] += 1
    for g in range(1, groups):
        size, cols = count[g], g * m
        if size == 0:
            continue
        xg = np.empty((2 * size, cols))
        cg = np.empty((2 * size, cols))
        q = 0
        for r in range(k):
            i = idx[r]
            if width[i] // m != g:
                continue
            inv = 1.0 / std[i]
            w = d1[i] * inv
            wq = -w * rho[i] * inv
            for c in range(cols):
                ds = pu[i, c] * inv
                dr = -(e_u[i, c] + rho[i] * ds) * inv
                grad[c] += d1[i] * dr
                xg[q, c] = dr
                xg[size + q, c] = ds
                cg[q, c] = d2[i] * dr - w * ds
                cg[size + q, c] = -w * dr - wq * ds
            for j in range(g):
                for a in range(m):
                    for b in range(m):
                        hess[j * m + a, j * m + b] += wq * p4[i, j, a, b]
            q += 1
        # The lower triangle of hess[:cols, :cols] += xg^T cg, by dgemm into hess itself, in
        # PARTS bands of rows, each up to its last column (2/3 of the whole block at 3 parts).
        # Column-major, a C-order array is its transpose: band [r0, r1) is the product
        # hess^T[:r1, r0:r1] += cg^T[:r1] (xg^T[r0:r1])^T.
        for part in range(PARTS):
            r0, r1 = (g * part // PARTS) * m, (g * (part + 1) // PARTS) * m
            if r1 > r0 and _GEMM(_KIND, _PLAIN, _TRANSPOSED, r1, r1 - r0, 2 * size, one.ctypes,
                                 cg.ctypes, cols, xg[:, r0:].ctypes, cols, one.ctypes,
                                 hess[r0:].ctypes, n) != 0:
                raise RuntimeError('dgemm failed')
    for a in range(n):              # the upper triangle from the lower
        for c in range(a):
            hess[c, a] = hess[a, c]
    return phi, rho, grad, hess


@njit(cache=True)
def _clip(u, lower, upper):
    out = np.empty(u.size)
    for c in range(u.size):
        out[c] = min(max(u[c], lower[c]), upper[c])
    return out


@njit(cache=True)
def _free(u, g, lower, upper):
    """Variables not held at a bound by the gradient ``g`` (descent pushes them outward)."""
    out = np.empty(u.size, dtype=np.bool_)
    for c in range(u.size):
        tol = 1e-12 * max(1.0, abs(upper[c] - lower[c]))
        out[c] = not ((u[c] <= lower[c] + tol and g[c] > 0.0)
                      or (u[c] >= upper[c] - tol and g[c] < 0.0))
    return out


@njit(cache=True)
def _block(h, idx):
    out = np.empty((idx.size, idx.size))
    for r in range(idx.size):
        for c in range(idx.size):
            out[r, c] = h[idx[r], idx[c]]
    return out


@njit(cache=True)
def _chol(a, shift):
    """
    Return ``(ok, L)``: ``L`` holds the Cholesky factor of ``a + shift I`` in its lower triangle.

    ``a`` is symmetric, so its C-order array is its Fortran-order transpose: LAPACK's upper
    factor of that is the lower factor here (the strict upper triangle is left as it was).
    """
    n = a.shape[0]
    low = a.copy()
    for k in range(n):
        low[k, k] += shift
    if n == 0:
        return True, low
    return _POTRF(_KIND, _UPPER, n, low.ctypes, n) == 0, low


@njit(cache=True)
def _chol_solve(low, b):
    """Solve ``L L^T x = b``."""
    n = b.size
    y = b.copy()
    for i in range(n):
        s = y[i]
        for k in range(i):
            s -= low[i, k] * y[k]
        y[i] = s / low[i, i]
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= low[k, i] * y[k]
        y[i] = s / low[i, i]
    return y


@njit(cache=True)
def _pd(h, shift):
    """
    Return ``(ok, factor)``: the Cholesky factor of the modification of :func:`.newton._pd`.

    ``ok`` is False where the numpy version raises (a non-finite ``h``, no shift found).
    """
    n = h.shape[0]
    top = 0.0
    for r in range(n):
        row = 0.0
        for c in range(n):
            if not math.isfinite(h[r, c]):
                return False, h
            row += abs(h[r, c])
        top = max(top, row)
    ok, low = _chol(h, -max(1e-10 * top, 1e-300))
    if ok:
        return ok, low
    if not shift:
        # dsyevd on the C-order copy: its rows come back as the eigenvectors
        rows = h.copy()
        vals = np.empty(n)
        if _SYEVD(_KIND, _VECTORS, _UPPER, n, rows.ctypes, n, vals.ctypes) != 0:
            return False, h
        big = 0.0
        for k in range(n):
            big = max(big, abs(vals[k]))
        floor = max(1e-10 * big, 1e-300)
        for k in range(n):
            vals[k] = max(abs(vals[k]), floor)
        return _chol(rows.T @ (rows * vals[:, None]), 0.0)
    least = 0.0
    for r in range(n):
        least = min(least, h[r, r])
    tau = -least + max(1e-3 * top, 1e-300)
    for _ in range(1100):
        ok, low = _chol(h, tau)
        if ok:
            return ok, low
        tau *= 2.0
    return False, h


@njit(cache=True)
def feasibility(e_u, base, c2, p4, width, tail, alpha, u0, lower, upper, target,
                max_iterations):
    """
    Run the feasibility phase (see :func:`ccoc_ros.solvers.joint.newton.feasibility`).

    Returns ``(u, phi, iterations, done)``: ``done`` is False when the phase stopped only
    because ``max_iterations`` ran out (the caller may go on from ``u``).
    """
    u = _clip(u0, lower, upper)
    phi, rho, grad, hess = evaluate(e_u, base, c2, p4, width, tail, alpha, u, 2)
    it = 0
    for it in range(1, max_iterations + 1):
        if (phi <= target * alpha and _admissible(tail, alpha, rho)) or grad.size == 0:
            return u, phi, it, True
        idx = _indices(_free(u, grad, lower, upper))
        d = np.zeros(u.size)
        if idx.size:
            ok, low = _pd(_block(hess, idx), True)
            if not ok:
                return u, phi, it, True
            d[idx] = _chol_solve(low, -grad[idx])
        if not grad @ d < 0.0:
            return u, phi, it, True
        t = 1.0
        accepted = False
        trial = u
        tphi = phi
        while t > 1e-10:
            trial = _clip(u + t * d, lower, upper)
            tphi = evaluate(e_u, base, c2, p4, width, tail, alpha, trial, 0)[0]
            if tphi <= phi + 1e-4 * (grad @ (trial - u)):
                accepted = True
                break
            t *= 0.5
        if not accepted:
            return u, phi, it, True
        stalled = phi - tphi <= 1e-14 * max(phi, 1e-300)
        u = trial
        phi, rho, grad, hess = evaluate(e_u, base, c2, p4, width, tail, alpha, u, 2)
        if stalled:
            return u, phi, it, True
    return u, phi, it, False


@njit(cache=True)
def _residual(g, a, nu, free, phi, cap):
    """Relative KKT residual: stationarity on the free variables and complementarity."""
    scale = max(np.sqrt(g @ g), 1e-300)
    stat = 0.0
    for c in range(g.size):
        if free[c]:
            v = g[c] + nu * a[c]
            stat += v * v
    comp = 0.0
    if nu > 0.0:
        comp = nu * max(math.log(cap) - math.log(max(phi, 1e-300)), 0.0) * np.sqrt(a @ a) / scale
    return max(np.sqrt(stat) / scale, comp)


@njit(cache=True)
def _log_gradient(grad, phi):
    """Gradient of ``log phi``; zero where ``phi`` is (see :func:`.newton._log_gradient`)."""
    if phi > 0.0:
        return grad / phi
    return np.zeros(grad.size)


@njit(cache=True)
def _search(e_u, base, c2, p4, width, tail, alpha, u, d, z, curv, cap, cost, lower, upper, t0):
    """Backtrack along ``d`` from ``t0``: ``(ok, plan, step)`` as :func:`.newton._search`."""
    aim = math.log(cap * (1.0 - 1e-9))
    t = t0
    for _ in range(12):
        trial = _clip(u + t * d, lower, upper)
        phi, rho, _, _ = evaluate(e_u, base, c2, p4, width, tail, alpha, trial, 0)
        if curv > 0.0 and cap < phi <= 2.0 * cap:   # restoration: secant steps along -z
            start, s, excess, slope = trial, 0.0, math.log(phi) - aim, -curv
            for _ in range(4):
                s_next = s - excess / slope
                moved = _clip(start - s_next * z, lower, upper)
                phi_next, rho_next, _, _ = evaluate(e_u, base, c2, p4, width, tail, alpha,
                                                    moved, 0)
                if not 0.0 < phi_next < math.inf:
                    break
                excess_next = math.log(phi_next) - aim
                if excess_next != excess and (excess_next - excess) / (s_next - s) < 0.0:
                    slope = (excess_next - excess) / (s_next - s)
                s, excess, trial, phi, rho = s_next, excess_next, moved, phi_next, rho_next
                if phi <= cap:
                    break
        if phi <= cap and _admissible(tail, alpha, rho) and trial @ trial < cost:
            return True, trial, t
        t *= 0.5
    return False, u, t


@njit(cache=True)
def optimality(e_u, base, c2, p4, width, tail, alpha, u0, lower, upper, max_iterations,
               tolerance, nu0, step0):
    """
    Run the optimality phase (see :func:`ccoc_ros.solvers.joint.newton.optimality`).

    ``nu0`` is the multiplier to go on with (``nan``: the least-squares estimate at ``u0``),
    ``step0`` the last step accepted (1 to begin with).
    Returns ``(u, phi, iterations, kkt, nu, step, done)``; ``done`` as in :func:`feasibility`.
    """
    cap = alpha * BUDGET
    u = _clip(u0, lower, upper)
    phi, rho, grad, hess = evaluate(e_u, base, c2, p4, width, tail, alpha, u, 2)
    if not phi <= cap or grad.size == 0 or not _admissible(tail, alpha, rho):
        return u, phi, 0, math.nan, 0.0, step0, True
    target = math.log(cap * (1.0 - 1e-10))
    a = _log_gradient(grad, phi)
    nu = nu0
    if math.isnan(nu):
        nu = max(-(a @ (2.0 * u)) / max(a @ a, 1e-300), 0.0)
    cost = u @ u
    step = step0
    kkt = math.nan
    it = 0
    for it in range(1, max_iterations + 1):
        g = 2.0 * u
        a = _log_gradient(grad, phi)
        free = _free(u, g + nu * a, lower, upper)
        idx = _indices(free)
        nf = idx.size
        kkt = _residual(g, a, nu, free, phi, cap)
        if nf == 0 or kkt <= tolerance:
            return u, phi, it, kkt, nu, step, True
        af = a[idx]
        d = np.zeros(u.size)
        zn = np.zeros(u.size)
        if not np.any(af != 0.0):   # negligible risk: the constraint is flat, pure cost step
            d[idx] = -u[idx]
            curv = 0.0
            nu_new = 0.0
        else:
            hess_log = _block(hess, idx) / phi
            for r in range(nf):
                for c in range(nf):
                    hess_log[r, c] = nu * (hess_log[r, c] - af[r] * af[c])
                hess_log[r, r] += 2.0
            ok, low = _pd(hess_log, False)
            if not ok:
                return u, phi, it, kkt, nu, step, True
            # The KKT system [[H, a], [a^T, 0]] (d, nu) = (-g, t) by its Schur complement.
            y = _chol_solve(low, -g[idx])
            z = _chol_solve(low, af)
            curv = af @ z
            if not curv > 0.0:
                return u, phi, it, kkt, nu, step, True
            nu_new = (af @ y - (target - math.log(phi))) / curv
            zn[idx] = z
            if nu_new < 0.0:     # the risk constraint would not bind: pure cost step
                d[idx] = y
                nu_new = 0.0
            else:
                d[idx] = y - nu_new * z
        ok, trial, step = _search(e_u, base, c2, p4, width, tail, alpha, u, d, zn, curv, cap,
                                  cost, lower, upper, min(1.0, 2.0 * step))
        if not ok:
            return u, phi, it, kkt, nu, step, True
        u = trial
        phi, _, grad, hess = evaluate(e_u, base, c2, p4, width, tail, alpha, u, 2)
        new_cost = u @ u
        gain = cost - new_cost
        cost = new_cost
        nu = nu_new
        if gain <= 1e-13 * cost:
            return u, phi, it, kkt, nu, step, True
    g = 2.0 * u
    a = _log_gradient(grad, phi)
    kkt = _residual(g, a, nu, _free(u, g + nu * a, lower, upper), phi, cap)
    return u, phi, it, kkt, nu, step, False


def warm_up() -> float:
    """
    Compile (or load from the disk cache) every kernel, on a small made-up problem.

    numba compiles a function at its first call for the argument types (float64 arrays of
    these dimensions, as :meth:`~ccoc_ros.solvers.joint.risk.ReducedRisk.kernel_args` gives), or
    loads it from its cache next to this file: one call of each phase, one iteration each.

    Returns
    -------
    float
        Seconds taken.

    """
    import time
    start = time.perf_counter()
    big_m, horizon, m = 4, 2, 2
    n = horizon * m
    rng = np.random.default_rng(0)
    e_u = rng.standard_normal((big_m, n))
    p4 = np.zeros((big_m, horizon, m, m))
    p4[:, :, 0, 0] = p4[:, :, 1, 1] = 1e-2
    args = (e_u, np.ones(big_m), np.full(big_m, 1e-4), p4, np.full(big_m, n, dtype=np.int64),
            np.array([float(RATIONAL), 4.0, 9.0, math.sqrt(5.0 / 3.0)]), 0.1)
    u, lower, upper = np.full(n, 0.1), np.full(n, -1.0), np.full(n, 1.0)
    evaluate(*args, u, 2)
    feasibility(*args, u, lower, upper, 0.98, 1)
    optimality(*args, u, lower, upper, 1, 1e-9, math.nan, 1.0)
    return time.perf_counter() - start


if __name__ == '__main__':
    print(f'ccoc_ros kernels ready in {warm_up():.1f} s')
