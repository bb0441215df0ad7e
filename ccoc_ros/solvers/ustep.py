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
The U-step of alternate convex search: the SOCP in ``U`` with the multipliers ``lam`` fixed.

    minimise    J(U)
    subject to  u(k) in the input set,
                e_x0 x0 + e_u U + lam_i t_i <= h_i - margin_i,   t_i >= || [F_i U; c_i] ||_2.

Two interchangeable implementations, both built once per scenario and re-solved with new
``(lam, x0)``:

- :class:`CvxpyUStep`, general (any input set and cost): the problem is written once in cvxpy
  with ``x0`` and ``lam`` as parameters (DPP, checked), compiled once for Clarabel, and re-solved
  through cvxpy's cached parameter map.
- :class:`ClarabelUStep`, for box inputs and the quadratic cost (the paper's problem and the
  planner's): the same conic program, with the std epigraph eliminated
  (``|| F_i U || <= (h_i - E_i) / lam_i``, scaled so that a large ``lam_i`` keeps the data well
  conditioned), laid out once as Clarabel data; a re-solve only scales the stored mean rows by
  ``1 / lam_i``, rewrites ``b`` from ``x0`` and calls
  ``DefaultSolver.update``. It exists because cvxpy's per-solve overhead (~1 ms) would be half
  of the solve; the tests check that both give the same plan and multipliers.

Each ``F_i`` is compressed to its rank by a QR factorisation.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
import enum
import time
import warnings

from ccoc_ros.errors import SolverError
from ccoc_ros.model.moments import Moments
from ccoc_ros.model.problem import Cost, InputSetKind, Scenario
from ccoc_ros.solvers import conic
import clarabel
import numpy as np
import scipy.sparse as sp


class StepStatus(enum.Enum):
    """Outcome of one convex solve."""

    OPTIMAL = 'optimal'
    INFEASIBLE = 'infeasible'
    ERROR = 'error'


@dataclass(frozen=True)
class StepResult:
    """
    Result of one U-step.

    Attributes
    ----------
    status : StepStatus
    u : ndarray, shape (N, m) or None
    duals : ndarray, shape (M,) or None
        Multipliers of the half-space constraints (cost sensitivity to their right-hand side).
    cost : float
    solve_time : float
        Wall time of the solve, s.
    detail : str
        Solver status text.

    """

    status: StepStatus
    u: np.ndarray | None
    duals: np.ndarray | None
    cost: float
    solve_time: float
    detail: str = ''


def margin_of(h: np.ndarray) -> np.ndarray:
    """
    Tightening of each right-hand side, so that plans certify in floating point.

    Clarabel stops at a feasibility tolerance of about 1e-8; solving against ``h - margin``
    with a margin above it lets the check on the true ``h`` pass without changing the plan
    measurably.
    """
    return 1e-7 * np.maximum(1.0, np.abs(h))


def _compressed_factors(moments: Moments) -> list[np.ndarray]:
    """Each ``F_i`` reduced to ``R_i`` (rank x N m) with ``R_i^T R_i = F_i^T F_i``."""
    out = []
    for fi in moments.f:
        nz = fi[np.any(fi != 0.0, axis=1)]
        if nz.shape[0] == 0:
            out.append(np.zeros((0, fi.shape[1])))
            continue
        r = np.linalg.qr(nz, mode='r') if nz.shape[0] > nz.shape[1] else nz
        keep = np.abs(r).max(axis=1) > 1e-14 * max(1.0, np.abs(r).max())
        out.append(r[keep])
    return out


class UStep(abc.ABC):
    """
    The U-step program of one scenario, built once and re-solved with new ``(lam, x0)``.

    Parameters
    ----------
    scenario : Scenario
        The problem.
    moments : Moments
        Moment maps of ``scenario``.

    """

    def __init__(self, scenario: Scenario, moments: Moments) -> None:
        self.scenario = scenario
        self.moments = moments
        self._h_tight = moments.h - margin_of(moments.h)

    @abc.abstractmethod
    def solve(self, lam: np.ndarray, x0: np.ndarray,
              working: np.ndarray | None = None) -> StepResult:
        """
        Solve with given multipliers and initial state.

        Parameters
        ----------
        lam : ndarray, shape (M,)
            Multiplier of each half-space (standard deviations), positive.
        x0 : ndarray, shape (n,)
            Initial state.
        working : ndarray of bool, shape (M,), optional
            Half-spaces to start from (default: all). The result is the same, only faster when
            the guess holds the binding ones; an implementation may ignore it.

        Returns
        -------
        StepResult

        """


class CvxpyUStep(UStep):
    """Compiled U-step of one scenario in cvxpy (fixed horizon, targets and model)."""

    def __init__(self, scenario: Scenario, moments: Moments) -> None:
        import cvxpy as cp      # on use: a planner on box inputs never builds one (0.27 s)
        super().__init__(scenario, moments)
        horizon, m = scenario.horizon, scenario.m
        big_m = moments.size
        inputs = scenario.inputs
        if inputs.kind is InputSetKind.BOX:
            low, high = inputs.box()
            scale = float(max(np.max(np.abs(low)), np.max(np.abs(high)), 1e-12))
        else:
            scale = float(max(inputs.bound, 1e-12))
        self.scale = scale
        self.z = cp.Variable(horizon * m, name='U_scaled')        # U = scale * z
        # Per half-space: ||F_i U; c_i|| <= (h_i - margin_i - e_x0 x0 - e_u U) / lam_i, written
        # with rhs = (h - margin - e_x0 x0) / lam and inv_lam = 1 / lam as the parameters.
        self.rhs = cp.Parameter(big_m, name='rhs')
        self.inv_lam = cp.Parameter(big_m, nonneg=True, name='inv_lam')
        factors = _compressed_factors(moments)
        mean_u = moments.e_u * scale
        self._halfspaces = []
        cons = []
        for i, fi in enumerate(factors):
            head = self.rhs[i] - self.inv_lam[i] * (mean_u[i] @ self.z)
            parts = []
            if fi.shape[0]:
                parts.append(sp.csr_matrix(fi * scale) @ self.z)
            if moments.c[i] > 0:
                parts.append(np.array([moments.c[i]]))
            if parts:
                con = cp.SOC(head, parts[0] if len(parts) == 1 else cp.hstack(parts))
            else:
                con = head >= 0
            self._halfspaces.append(con)
        cons += self._halfspaces
        zk = cp.reshape(self.z, (horizon, m), order='C')
        if inputs.kind is InputSetKind.BOX:
            low, high = inputs.box()
            cons += [self.z >= np.tile(low, horizon) / scale,
                     self.z <= np.tile(high, horizon) / scale]
        else:
            cons.append(cp.norm(zk, inputs.order, axis=1)  # type: ignore[arg-type]
                        <= inputs.bound / scale)
        if scenario.cost is Cost.QUADRATIC:
            objective, self._cost_scale = cp.sum_squares(self.z), scale ** 2
        elif scenario.cost is Cost.FUEL_L1:
            objective, self._cost_scale = cp.norm1(self.z), scale
        else:
            objective, self._cost_scale = cp.sum(cp.norm(zk, 2, axis=1)), scale
        self.problem = cp.Problem(cp.Minimize(objective), list(cons))
        if not self.problem.is_dpp():
            raise SolverError('U-step is not DPP; it would be recompiled at every solve')
        self._set(np.full(big_m, 3.0), scenario.x0)
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', UserWarning)
            self.problem.solve(solver=cp.CLARABEL)  # compiles and caches the parameter map

    def _set(self, lam: np.ndarray, x0: np.ndarray) -> None:
        lam = np.asarray(lam, dtype=float)
        self.inv_lam.value = 1.0 / lam
        self.rhs.value = (self._h_tight - self.moments.e_x0 @ np.asarray(x0, dtype=float)) / lam

    def solve(self, lam: np.ndarray, x0: np.ndarray,
              working: np.ndarray | None = None) -> StepResult:
        """Solve the cvxpy program (``working`` is ignored: it holds every half-space)."""
        import cvxpy as cp
        lam = np.asarray(lam, dtype=float)
        self._set(lam, x0)
        start = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter('ignore', UserWarning)  # inaccurate: the certificate decides
                self.problem.solve(solver=cp.CLARABEL)
        except cp.SolverError as exc:
            return StepResult(StepStatus.ERROR, None, None, np.inf,
                              time.perf_counter() - start, str(exc))
        elapsed = time.perf_counter() - start
        status = self.problem.status
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and self.z.value is not None:
            u = np.asarray(self.z.value).reshape(self.scenario.horizon, self.scenario.m)
            u = u * self.scale
            duals = np.array([_head_dual(c.dual_value) for c in self._halfspaces])
            return StepResult(StepStatus.OPTIMAL, u, duals / lam * self._cost_scale,
                              float(self.problem.value) * self._cost_scale, elapsed, status)
        if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            return StepResult(StepStatus.INFEASIBLE, None, None, np.inf, elapsed, status)
        return StepResult(StepStatus.ERROR, None, None, np.inf, elapsed, str(status))


def _head_dual(dual: object) -> float:
    """Multiplier of a cone's scalar part (cvxpy gives SOC duals as [t, X])."""
    if isinstance(dual, (list, tuple)):
        dual = dual[0]
    return float(np.ravel(np.asarray(dual))[0])


_SOLVER_CACHE = 8        # Clarabel solvers kept per U-step (one per recent working set)
_WORKING_SHARE = 0.6     # working sets larger than this share of all half-spaces use them all


class ClarabelUStep(UStep):
    """
    The U-step for box inputs and ``J = U^T U`` as stored Clarabel data (fast re-solve).

    Variables are the stacked inputs scaled to the box half-width, ``z = U / s``. Rows: the box
    (non-negative, ``2 N m``), then one block per half-space: a second-order cone
    ``((h_i - margin_i - E_i) / lam_i, F_i U, c_i)`` where the std depends on ``U``, or one
    non-negative row ``h_i - margin_i - E_i`` where it is identically zero.

    A solve may be restricted to a working set of half-spaces (the ones near binding): the
    result is checked against every half-space, violated ones are added and the program solved
    again, so the answer is always the optimum of the full program (a relaxation's optimum that
    meets every constraint is optimal, and unique, the cost being strictly convex).

    Parameters
    ----------
    scenario : Scenario
        Must have a box input set and the quadratic cost.
    moments : Moments
        Moment maps of the scenario.

    """

    def __init__(self, scenario: Scenario, moments: Moments) -> None:
        if scenario.inputs.kind is not InputSetKind.BOX or scenario.cost is not Cost.QUADRATIC:
            raise ValueError('ClarabelUStep needs box inputs and the quadratic cost')
        super().__init__(scenario, moments)
        horizon, m = scenario.horizon, scenario.m
        nvar = horizon * m
        low, high = scenario.inputs.box()
        lower = np.tile(low, horizon)
        upper = np.tile(high, horizon)
        self.scale = s = float(max(np.max(np.abs(lower)), np.max(np.abs(upper)), 1e-12))
        factors = _compressed_factors(moments)
        big_m = moments.size
        self._box = sp.vstack([sp.identity(nvar), -sp.identity(nvar)], format='csr')
        self._box_b = np.concatenate([upper, -lower]) / s
        blocks, starts, sizes, cones = [], [], [], []
        self._soc = np.zeros(big_m, dtype=bool)
        noise_rows, noise_idx, row = [], [], 0
        for i, fi in enumerate(factors):
            parts = [sp.csr_matrix(moments.e_u[i] * s)]
            if fi.shape[0]:
                parts.append(sp.csr_matrix(-fi * s))
            if moments.c[i] > 0.0:
                parts.append(sp.csr_matrix((1, nvar)))
                noise_rows.append(row + 1 + fi.shape[0])
                noise_idx.append(i)
            blk = sp.vstack(parts, format='csr')
            self._soc[i] = blk.shape[0] > 1
            blocks.append(blk)
            starts.append(row)
            sizes.append(blk.shape[0])
            cones.append(clarabel.SecondOrderConeT(blk.shape[0]) if self._soc[i]
                         else clarabel.NonnegativeConeT(1))
            row += blk.shape[0]
        self._rows = sp.vstack(blocks, format='csr')
        self._rows.sort_indices()
        self._base = self._rows.data.copy()
        value_row = np.repeat(np.arange(self._rows.shape[0]), np.diff(self._rows.indptr))
        self._head = np.array(starts, dtype=int)
        head_owner = np.full(self._rows.shape[0], -1)
        head_owner[self._head[self._soc]] = np.nonzero(self._soc)[0]
        self._value_owner = head_owner[value_row]        # SOC head values are scaled by 1/lam
        self._scaled = self._value_owner >= 0
        self._block_rows = [np.arange(st, st + sz) for st, sz in zip(starts, sizes)]
        self._cones = cones
        self._noise_rows = np.array(noise_rows, dtype=int)
        self._noise_idx = np.array(noise_idx, dtype=int)
        # Every F_i stacked, for checking the std of all half-spaces at once.
        f_all = [f for f in factors if f.shape[0]]
        self._f_all = sp.csr_matrix(np.concatenate(f_all)) if f_all else sp.csr_matrix((0, nvar))
        self._f_owner = np.repeat(np.arange(big_m), [f.shape[0] for f in factors])
        self._p = sp.triu(2.0 * sp.identity(nvar, format='csc'), format='csc')
        self._q = np.zeros(nvar)
        self._settings = conic.settings()
        self._settings.presolve_enable = False   # keeps data updates allowed
        # Without equilibration a re-solve keeps no state from the previous data (with it,
        # Clarabel's update() reuses the first scaling, so answers would depend on history);
        # the data are already scaled (inputs to the box, cones by 1/lam). A failed solve is
        # retried once with equilibration on a fresh solver.
        self._settings.equilibrate_enable = False
        # Solvers by working set: a repeated set is re-solved with update(), no new setup.
        self._solvers: dict[bytes, clarabel.DefaultSolver] = {}
        self.last_rounds = 0

    def violated(self, u: np.ndarray, lam: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """
        Half-spaces whose tightened constraint ``E + lam std <= h - margin`` fails.

        Parameters
        ----------
        u : ndarray, shape (N, m)
            Plan, one row per step (input units, m/s for impulses).
        lam : ndarray, shape (M,)
            Multiplier of each half-space (standard deviations).
        x0 : ndarray, shape (n,)
            Initial state (default: the scenario's).

        Returns
        -------
        ndarray of bool, shape (M,)

        """
        flat = np.ravel(u)
        fu = self._f_all @ flat
        var = (np.bincount(self._f_owner, fu * fu, minlength=self.moments.size)
               + self.moments.c ** 2)
        mean = self.moments.e_x0 @ x0 + self.moments.e_u @ flat
        return mean + lam * np.sqrt(var) > self._h_tight

    def _layout(self, sel: np.ndarray) -> tuple[np.ndarray, np.ndarray, sp.csc_matrix]:
        """Rows, value permutation and CSC pattern of the program over half-spaces ``sel``."""
        rows = np.concatenate([self._block_rows[i] for i in sel]) if sel.size else np.zeros(0, int)
        box_nnz = self._box.nnz
        coded_rows = self._rows.copy()
        coded_rows.data = np.arange(box_nnz, box_nnz + coded_rows.nnz, dtype=float) + 1.0
        coded_box = self._box.copy()
        coded_box.data = np.arange(box_nnz, dtype=float) + 1.0
        pattern = sp.vstack([coded_box, coded_rows[rows]], format='csc')
        pattern.sort_indices()
        perm = pattern.data.astype(np.int64) - 1
        return rows, perm, pattern

    def _solve_set(self, sel: np.ndarray, values: np.ndarray, b_all: np.ndarray):
        key = sel.tobytes()
        entry = self._solvers.pop(key, None)
        if entry is None:
            rows, perm, pattern = self._layout(sel)
            pattern.data = values[perm]
            b = np.concatenate([self._box_b, b_all[rows]])
            cones = [clarabel.NonnegativeConeT(self._box.shape[0])] + [self._cones[i] for i in sel]
            solver = clarabel.DefaultSolver(self._p, self._q, pattern, b, cones, self._settings)
            entry = (solver, rows, perm, pattern, cones)
        else:
            solver, rows, perm, pattern, cones = entry
            pattern.data = values[perm]
            b = np.concatenate([self._box_b, b_all[rows]])
            solver.update(A=pattern.data, b=b)
        self._solvers[key] = entry               # most recent last
        while len(self._solvers) > _SOLVER_CACHE:
            self._solvers.pop(next(iter(self._solvers)))
        sol = solver.solve()
        if str(sol.status) not in ('Solved', 'AlmostSolved', 'PrimalInfeasible'):
            retry = conic.settings()
            retry.presolve_enable = False
            sol = clarabel.DefaultSolver(self._p, self._q, pattern, b, cones, retry).solve()
        return sol, rows

    def solve(self, lam: np.ndarray, x0: np.ndarray,
              working: np.ndarray | None = None) -> StepResult:
        """Solve over a working set, adding the half-spaces its answer violates, until none."""
        lam = np.asarray(lam, dtype=float)
        x0 = np.asarray(x0, dtype=float)
        start = time.perf_counter()
        big_m = self.moments.size
        data = self._base.copy()
        data[self._scaled] /= lam[self._value_owner[self._scaled]]
        values = np.concatenate([self._box.data, data])
        rhs = self._h_tight - self.moments.e_x0 @ x0
        b_all = np.zeros(self._rows.shape[0])
        b_all[self._head] = np.where(self._soc, rhs / lam, rhs)
        if self._noise_idx.size:
            b_all[self._noise_rows] = self.moments.c[self._noise_idx]
        member = np.ones(big_m, dtype=bool) if working is None else np.array(working, dtype=bool)
        if np.count_nonzero(member) > _WORKING_SHARE * big_m:
            member[:] = True      # a small saving is not worth a second solver set-up
        self.last_rounds = 0
        while True:
            self.last_rounds += 1
            sel = np.nonzero(member)[0]
            try:
                sol, rows = self._solve_set(sel, values, b_all)
            except BaseException as exc:  # Clarabel raises PanicException, no Exception subclass
                if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                    raise
                self._solvers.clear()
                return StepResult(StepStatus.ERROR, None, None, np.inf,
                                  time.perf_counter() - start, str(exc))
            status = str(sol.status)
            if status in ('PrimalInfeasible', 'AlmostPrimalInfeasible'):
                return StepResult(StepStatus.INFEASIBLE, None, None, np.inf,
                                  time.perf_counter() - start, status)
            if status not in ('Solved', 'AlmostSolved'):
                return StepResult(StepStatus.ERROR, None, None, np.inf,
                                  time.perf_counter() - start, status)
            u = np.asarray(sol.x) * self.scale
            bad = self.violated(u, lam, x0) & ~member
            if not np.any(bad):
                break
            member |= bad
        z = np.asarray(sol.z)[self._box.shape[0]:]
        duals = np.zeros(big_m)
        pos = np.searchsorted(rows, self._head[sel])
        heads = z[pos]
        duals[sel] = np.where(self._soc[sel], heads / lam[sel], heads)
        return StepResult(StepStatus.OPTIMAL, u.reshape(self.scenario.horizon, self.scenario.m),
                          duals * self.scale ** 2, float(u @ u), time.perf_counter() - start,
                          status)


def make_ustep(scenario: Scenario, moments: Moments) -> UStep:
    """Build the fastest U-step implementation that supports the scenario."""
    if scenario.inputs.kind is InputSetKind.BOX and scenario.cost is Cost.QUADRATIC:
        return ClarabelUStep(scenario, moments)
    return CvxpyUStep(scenario, moments)
