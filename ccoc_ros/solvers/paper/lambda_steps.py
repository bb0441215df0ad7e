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
Lambda-steps of the alternate convex search: how the risk budget is split over half-spaces.

With the plan ``U`` fixed, every half-space ``i`` has a mean ``E_i``, a std ``sigma_i`` and the
largest multiplier the plan supports, ``rho_i = (h_i - E_i) / sigma_i``. Both steps below
choose ``lam`` with ``sum_i r(lam_i) <= alpha`` using the exact risk function ``r`` of the
bound; each reduces to a monotone one-dimensional root search on a Lagrange multiplier ``nu``
(scipy.optimize.brentq) around a vectorised per-half-space solve.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ccoc_ros.bounds.base import RationalTailBound, TailBound
import numpy as np
from scipy.optimize import brentq


# The lambda-steps aim a hair below alpha so that the certificate, which sums the risks in
# another order, never finds the budget exceeded by one rounding error.
_BUDGET = 1.0 - 1e-12


def lam_cap(bound: TailBound, alpha: float, size: int) -> float:
    """
    Largest multiplier used: it spends ``1e-3 alpha / M``, a negligible share of the budget.

    Capping keeps the U-step well scaled when a half-space is far from binding.
    """
    return float(bound.lam_for_risk(np.array(1e-3 * alpha / max(size, 1))))


@dataclass(frozen=True)
class RiskBudget:
    """
    What the lambda-steps of one search may spend, fixed for the search.

    Attributes
    ----------
    bound : TailBound
        Tail bound turning a std into a risk.
    alpha : float
        Joint violation probability allowed.
    cap : float
        Largest multiplier used (:func:`lam_cap`).

    """

    bound: TailBound
    alpha: float
    cap: float


def _solve_nu(total_risk, alpha: float, nu0: float) -> float:
    """
    Find ``nu > 0`` with ``total_risk(nu) == alpha`` (``total_risk`` decreasing in ``nu``).

    Returns a ``nu`` on the feasible side (``total_risk(nu) <= alpha``).
    """
    def f(log_nu: float) -> float:
        return total_risk(np.exp(log_nu)) - alpha

    lo = hi = np.log(max(nu0, 1e-300))
    while f(hi) > 0.0:
        hi += 2.0
        if hi > 700.0:
            return float(np.exp(hi))
    while f(lo) <= 0.0:
        lo -= 2.0
        if lo < -700.0:
            return float(np.exp(hi))
    root = brentq(f, lo, hi, xtol=1e-13, rtol=1e-13)
    step = 1e-12
    while f(root) > 0.0:
        root = min(root + step, hi)
        step *= 10.0
    return float(np.exp(root))


def _slopes(bound: TailBound) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Return ``lam -> (slope, slope_derivative)``, in one pass for a rational bound."""
    if not isinstance(bound, RationalTailBound):
        return lambda lam: (bound.slope(lam), bound.slope_derivative(lam))
    scale = 2.0 * bound.numerator / bound.denominator

    def both(lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lam2 = lam * lam
        q = lam2 + 1.0
        q2 = q ** 2
        return scale * lam / q2, scale * (1.0 - 3.0 * lam2) / (q2 * q)

    return both


def paper_start(rho: np.ndarray,
                budget: RiskBudget) -> tuple[np.ndarray, np.ndarray, float]:
    """
    Give what the authors' lambda-step starts from (``rho``, ``budget`` as in :func:`paper_step`).

    Returns
    -------
    base : ndarray, shape (M,)
        ``rho`` clipped to ``[lam_min, cap]``: the step's answer when it fits the budget.
    rho_c : ndarray, shape (M,)
        ``rho`` capped at ``cap``.
    alpha : float
        The budget the step allocates (``alpha`` with its safety factor).

    """
    cap = budget.cap
    return (np.minimum(np.maximum(rho, budget.bound.lam_min), cap), np.minimum(rho, cap),
            budget.alpha * _BUDGET)


def paper_step(rho: np.ndarray, budget: RiskBudget) -> np.ndarray:
    """
    Take the authors' lambda-step, with the exact risk function.

    ``minimise sum_i s_i^2  s.t.  E_i + (lam_i - s_i) sigma_i <= h_i, s >= 0,
    sum_i r(lam_i) <= alpha, lam_i >= lam_min``: the least-squares violation of the current plan
    by a budget-feasible ``lam``. At the optimum ``lam_i = rho_i + s_i`` with
    ``2 s_i = nu |r'(lam_i)|``. When the plan already fits the budget, ``lam_i = rho_i``.

    Parameters
    ----------
    rho : ndarray, shape (M,)
        Multipliers the plan supports (``inf`` where the std is zero).
    budget : RiskBudget
        Bound, joint violation probability allowed and largest multiplier.

    Returns
    -------
    ndarray, shape (M,)

    """
    bound, cap = budget.bound, budget.cap
    base, rho_c, alpha = paper_start(rho, budget)
    if np.sum(bound.risk(base)) <= alpha:
        return base

    previous: np.ndarray | None = None
    slopes = _slopes(bound)

    def lam_of(nu: float) -> np.ndarray:
        nonlocal previous
        # Root of phi(lam) = 2 (lam - rho) - nu g(lam) on [base, base + nu g(base) / 2], where
        # phi(base) < 0; elsewhere lam = base. The Newton iteration runs on those half-spaces
        # alone: the others have no root in the bracket and would only spin in bisection.
        g_base = bound.slope(base)
        out = base.copy()
        need = 2.0 * (base - rho_c) < nu * g_base
        if not need.any():
            return np.minimum(out, cap)
        b, r = base[need], rho_c[need]
        lo = b.copy()
        hi = b + 0.5 * nu * g_base[need]
        # Start from the roots of the previous nu of the root search (close by, as nu
        # converges), else from the bracket's lower end.
        lam = lo.copy() if previous is None else np.minimum(np.maximum(previous[need], lo), hi)
        for _ in range(60):
            slope, curvature = slopes(lam)
            phi = 2.0 * (lam - r) - nu * slope
            lo = np.where(phi < 0.0, lam, lo)
            hi = np.where(phi >= 0.0, lam, hi)
            dphi = 2.0 - nu * curvature
            step = phi / dphi
            new = lam - step
            # A Newton step within the tolerance is taken as it is: at the root, rounding may
            # put it a hair outside the bracket, and a bisection from there would crawl back.
            tol = 1e-14 * np.maximum(lam, 1.0)
            done = np.abs(step) <= tol
            new = np.where(((new <= lo) | (new >= hi)) & ~done, 0.5 * (lo + hi), new)
            if np.all(np.abs(new - lam) <= tol):
                lam = new
                break
            lam = new
        out[need] = lam
        previous = out.copy()
        return np.minimum(out, cap)

    nu = _solve_nu(lambda nu: float(np.sum(bound.risk(lam_of(nu)))), alpha, 1.0)
    return lam_of(nu)


def improved_step(weight: np.ndarray, upper: np.ndarray, budget: RiskBudget,
                  lower: np.ndarray | None = None) -> np.ndarray:
    """
    Move risk to the binding half-spaces without leaving the current plan infeasible.

    ``minimise sum_i w_i lam_i  s.t.  sum_i r(lam_i) <= alpha,  lower_i <= lam_i <= upper_i``,
    where ``w_i = mu_i sigma_i`` is the U-step's cost sensitivity to ``lam_i`` (dual ``mu_i`` of
    the half-space times its std) and ``upper_i >= `` the current ``lam_i`` is the most the
    current plan supports. As every ``lam_i`` stays at or below what the plan supports, the
    plan stays feasible for the next U-step, so the cost cannot rise (Ono & Williams' iterative
    risk allocation, solved exactly: ``w_i = nu |r'(lam_i)|`` on the binding set).

    Parameters
    ----------
    weight : ndarray, shape (M,)
        Non-negative sensitivities.
    upper : ndarray, shape (M,)
        Upper limits, each ``>= lower`` (at most ``budget.cap``, as the callers clip them).
    budget : RiskBudget
        Bound and joint violation probability allowed (the cap is the caller's to apply).
    lower : ndarray, shape (M,), optional
        Lower limits (default: the bound's ``lam_min``); a trust region when given.

    Returns
    -------
    ndarray, shape (M,)

    """
    bound = budget.bound
    alpha = budget.alpha * _BUDGET
    active = weight > 1e-9 * np.max(weight, initial=0.0)   # interior-point duals are never 0
    if not np.any(active) or np.sum(bound.risk(upper)) > alpha:
        return upper.copy()

    w_act, up_act = weight[active], upper[active]
    base_risk = float(np.sum(bound.risk(upper[~active])))  # inactive ones sit at their upper
    floor = max(bound.lam_min, 1e-9)   # Gaussian: lam_min = 0 would break log(lam)
    lam_min = np.full(up_act.shape, floor) if lower is None else np.maximum(lower[active], floor)
    g_min, g_up = bound.slope(lam_min), bound.slope(up_act)
    log_w = np.log(w_act)
    log_lam_min, log_up = np.log(lam_min), np.log(up_act)
    # Joint Newton on t = log lam (active half-spaces) and s = log nu for
    #   log g(lam_i) = log w_i - s  (unclipped i),   sum_i r(lam_i) = alpha,
    # with the clipped set re-read from the bounds every iteration (g is decreasing).
    if bound.tail is None:
        s = float(np.median(log_w - np.log(g_up)))
    else:
        # Tail asymptotics g ~ c lam^-3, r ~ k lam^-2 give sum_i r = alpha in closed form.
        c, k = bound.tail
        room = max(alpha - base_risk, 1e-300)
        s = float(-1.5 * np.log(room / (k * np.sum((w_act / c) ** (2.0 / 3.0)))))
    t = np.log(up_act)
    for _ in range(60):
        y = np.exp(log_w - s)
        at_min, at_up = y >= g_min, y <= g_up
        free = ~(at_min | at_up)
        lam = np.exp(t)
        lam = np.where(at_min, lam_min,
                       np.where(at_up, up_act, np.minimum(np.maximum(lam, lam_min), up_act)))
        t = np.log(lam)
        total = base_risk + float(np.sum(bound.risk(lam)))
        if not np.any(free):
            s += 1.0 if total > alpha else -1.0
            continue
        lf = lam[free]
        g = bound.slope(lf)
        resid = np.log(g) - (log_w[free] - s)                  # F_i
        dpsi = lf * bound.slope_derivative(lf) / g               # d log g / d t  (< 0)
        drisk = -g * lf                                          # d r / d t
        ratio = drisk / dpsi
        ds = (total - alpha - float(np.sum(ratio * resid))) / float(np.sum(ratio))
        ds = min(max(ds, -2.0), 2.0)
        t_new = t.copy()
        t_new[free] = t[free] + (-resid - ds) / dpsi
        t_new = np.minimum(np.maximum(t_new, log_lam_min), log_up)
        if abs(ds) <= 1e-13 and np.all(np.abs(resid) <= 1e-12):
            break
        s += ds
        t = t_new
    # Exact lam for the final nu, then make sure the budget holds in floating point.
    for bump in (0.0, 1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2, 1.0):
        y = np.exp(log_w - (s + bump))
        lam = np.minimum(np.maximum(bound.slope_inverse(y, np.exp(t)), lam_min), up_act)
        if base_risk + float(np.sum(bound.risk(lam))) <= alpha:
            out = upper.copy()
            out[active] = lam
            return out
    return upper.copy()   # cannot happen: risk(upper) <= alpha was checked above
