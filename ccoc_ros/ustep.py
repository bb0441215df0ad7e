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

from dataclasses import dataclass
import enum
import time
import warnings

from ccoc_ros.errors import SolverError
from ccoc_ros.moments import Moments
from ccoc_ros.problem import Cost, InputSetKind, Scenario
import clarabel
import cvxpy as cp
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


class CvxpyUStep:
    """
    Compiled U-step of one scenario in cvxpy (fixed horizon, targets and model).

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
        horizon, m, n = scenario.horizon, scenario.m, scenario.n
        big_m = moments.size
        self.u = cp.Variable(horizon * m, name='U')
        self.t = cp.Variable(big_m, name='std')
        self.x0 = cp.Parameter(n, name='x0')
        self.lam = cp.Parameter(big_m, nonneg=True, name='lam')
        factors = _compressed_factors(moments)
        cons = []
        ranks = np.array([f.shape[0] for f in factors])
        for rank in np.unique(ranks):
            idx = np.nonzero(ranks == rank)[0]
            rows = []
            if rank > 0:
                stacked = sp.csr_matrix(np.concatenate([factors[i] for i in idx], axis=0))
                rows.append(cp.reshape(stacked @ self.u, (int(rank), idx.size), order='F'))
            if np.any(moments.c[idx] > 0) or rank == 0:
                rows.append(moments.c[idx][None, :])
            x = rows[0] if len(rows) == 1 else cp.vstack(rows)
            cons.append(cp.SOC(self.t[idx], x, axis=0))
        self._margin = margin_of(moments.h)
        self.halfspaces = (moments.e_x0 @ self.x0 + sp.csr_matrix(moments.e_u) @ self.u
                           + cp.multiply(self.lam, self.t) <= moments.h - self._margin)
        cons.append(self.halfspaces)
        uk = cp.reshape(self.u, (horizon, m), order='C')
        inputs = scenario.inputs
        if inputs.kind is InputSetKind.BOX:
            cons += [self.u >= np.tile(inputs.lower, horizon), self.u <=
                     np.tile(inputs.upper, horizon)]
        else:
            cons.append(cp.norm(uk, inputs.order, axis=1) <= inputs.bound)
        if scenario.cost is Cost.QUADRATIC:
            objective = cp.sum_squares(self.u)
        elif scenario.cost is Cost.FUEL_L1:
            objective = cp.norm1(self.u)
        else:
            objective = cp.sum(cp.norm(uk, 2, axis=1))
        self.problem = cp.Problem(cp.Minimize(objective), cons)
        if not self.problem.is_dpp():
            raise SolverError('U-step is not DPP; it would be recompiled at every solve')
        self.x0.value = scenario.x0
        self.lam.value = np.full(big_m, 3.0)
        self.problem.solve(solver=cp.CLARABEL)  # compiles and caches the parameter map

    def solve(self, lam: np.ndarray, x0: np.ndarray) -> StepResult:
        """
        Solve with given multipliers and initial state.

        Parameters
        ----------
        lam : ndarray, shape (M,)
            Non-negative multipliers.
        x0 : ndarray, shape (n,)
            Initial state (default: the scenario's).

        Returns
        -------
        StepResult

        """
        self.lam.value = np.asarray(lam, dtype=float)
        self.x0.value = np.asarray(x0, dtype=float)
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
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and self.u.value is not None:
            u = np.asarray(self.u.value).reshape(self.scenario.horizon, self.scenario.m)
            return StepResult(StepStatus.OPTIMAL, u, np.asarray(self.halfspaces.dual_value),
                              float(self.problem.value), elapsed, status)
        if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            return StepResult(StepStatus.INFEASIBLE, None, None, np.inf, elapsed, status)
        return StepResult(StepStatus.ERROR, None, None, np.inf, elapsed, str(status))


class ClarabelUStep:
    """
    The U-step for box inputs and ``J = U^T U`` as stored Clarabel data (fast re-solve).

    Variables are the stacked inputs scaled to the box half-width, ``z = U / s``. Cones, in
    order: the box (non-negative, ``2 N m`` rows), one second-order cone per half-space with
    ``std`` depending on ``U`` (``((h_i - margin_i - E_i) / lam_i, F_i U, c_i)``), and
    non-negative rows for half-spaces whose std is identically zero.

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
        self.scenario = scenario
        self.moments = moments
        horizon, m = scenario.horizon, scenario.m
        nvar = horizon * m
        lower = np.tile(scenario.inputs.lower, horizon)
        upper = np.tile(scenario.inputs.upper, horizon)
        self.scale = float(max(np.max(np.abs(lower)), np.max(np.abs(upper)), 1e-12))
        s = self.scale
        factors = _compressed_factors(moments)
        h_tight = moments.h - margin_of(moments.h)
        blocks = [sp.identity(nvar, format='csr'), -sp.identity(nvar, format='csr')]
        b_parts = [upper / s, -lower / s]
        cones = [clarabel.NonnegativeConeT(2 * nvar)]
        self._soc_idx = []      # half-space index of each SOC, in order
        self._soc_head = []     # row of each SOC's scalar part
        # for every row: half-space whose 1/lam scales it (-1: none)
        lam_rows: list[np.ndarray] = []
        noise_rows = []         # (row, half-space) for the process-noise constant
        row = 2 * nvar
        lam_rows.append(np.full(2 * nvar, -1))
        det = []
        for i, fi in enumerate(factors):
            has_noise = moments.c[i] > 0.0
            if fi.shape[0] == 0 and not has_noise:
                det.append(i)
                continue
            head = sp.csr_matrix(moments.e_u[i] * s)
            parts = [head]
            if fi.shape[0]:
                parts.append(sp.csr_matrix(-fi * s))
            if has_noise:
                parts.append(sp.csr_matrix((1, nvar)))
                noise_rows.append((row + 1 + fi.shape[0], i))
            blk = sp.vstack(parts, format='csr')
            blocks.append(blk)
            b_parts.append(np.zeros(blk.shape[0]))
            lam_rows.append(np.concatenate([[i], np.full(blk.shape[0] - 1, -1)]))
            cones.append(clarabel.SecondOrderConeT(blk.shape[0]))
            self._soc_idx.append(i)
            self._soc_head.append(row)
            row += blk.shape[0]
        self._det_idx = np.array(det, dtype=int)
        self._det_rows = np.arange(row, row + len(det))
        if det:
            blocks.append(sp.csr_matrix(moments.e_u[det] * s))
            b_parts.append(np.zeros(len(det)))
            lam_rows.append(np.full(len(det), -1))
            cones.append(clarabel.NonnegativeConeT(len(det)))
        self._soc_idx = np.array(self._soc_idx, dtype=int)
        self._soc_head = np.array(self._soc_head, dtype=int)
        self._noise = np.array(noise_rows, dtype=int).reshape(-1, 2)
        a = sp.vstack(blocks, format='csc')
        a.sort_indices()
        self._a = a
        self._a_base = a.data.copy()
        row_of_value = a.indices
        lam_of_row = np.concatenate(lam_rows)
        self._value_lam = lam_of_row[row_of_value]           # half-space scaling each value
        self._scaled = self._value_lam >= 0
        self._b = np.concatenate(b_parts)
        self._h_tight = h_tight
        self._cones = cones
        self._p = sp.triu(2.0 * sp.identity(nvar, format='csc'), format='csc')
        self._q = np.zeros(nvar)
        self._settings = clarabel.DefaultSettings()
        self._settings.verbose = False
        self._settings.presolve_enable = False   # keeps data updates allowed
        self._settings.max_threads = 1
        # Without equilibration a re-solve keeps no state from the previous data (with it,
        # Clarabel's update() reuses the first scaling, so answers would depend on history);
        # the data are already scaled (inputs to the box, cones by 1/lam). A failed solve is
        # retried once with equilibration on a fresh solver.
        self._settings.equilibrate_enable = False
        self._solver: clarabel.DefaultSolver | None = None

    def _data(self, lam: np.ndarray, x0: np.ndarray) -> tuple[sp.csc_matrix, np.ndarray]:
        a = self._a
        data = self._a_base.copy()
        data[self._scaled] /= lam[self._value_lam[self._scaled]]
        a.data = data
        b = self._b.copy()
        rhs = self._h_tight - self.moments.e_x0 @ x0
        b[self._soc_head] = rhs[self._soc_idx] / lam[self._soc_idx]
        if self._det_idx.size:
            b[self._det_rows] = rhs[self._det_idx]
        if self._noise.size:
            b[self._noise[:, 0]] = self.moments.c[self._noise[:, 1]]
        return a, b

    def solve(self, lam: np.ndarray, x0: np.ndarray) -> StepResult:
        """
        Solve with given multipliers and initial state.

        Parameters
        ----------
        lam : ndarray, shape (M,)
            Multiplier of each half-space (standard deviations).
        x0 : ndarray, shape (n,)
            Initial state (default: the scenario's).

        Returns
        -------
        StepResult

        """
        lam = np.asarray(lam, dtype=float)
        x0 = np.asarray(x0, dtype=float)
        start = time.perf_counter()
        a, b = self._data(lam, x0)
        try:
            if self._solver is None:
                self._solver = clarabel.DefaultSolver(
                    self._p, self._q, a, b, self._cones, self._settings)
            else:
                self._solver.update(A=a.data, b=b)
            sol = self._solver.solve()
            if str(sol.status) not in ('Solved', 'AlmostSolved', 'PrimalInfeasible'):
                retry = clarabel.DefaultSettings()
                retry.verbose, retry.presolve_enable, retry.max_threads = False, False, 1
                sol = clarabel.DefaultSolver(self._p, self._q, a, b, self._cones, retry).solve()
        except BaseException as exc:  # Clarabel raises PanicException, not an Exception subclass
            if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                raise
            self._solver = None
            return StepResult(StepStatus.ERROR, None, None, np.inf,
                              time.perf_counter() - start, str(exc))
        elapsed = time.perf_counter() - start
        status = str(sol.status)
        if status in ('Solved', 'AlmostSolved'):
            z = np.asarray(sol.z)
            duals = np.zeros(self.moments.size)
            duals[self._soc_idx] = z[self._soc_head] / lam[self._soc_idx]
            if self._det_idx.size:
                duals[self._det_idx] = z[self._det_rows]
            u = np.asarray(sol.x) * self.scale
            return StepResult(
                StepStatus.OPTIMAL,
                u.reshape(
                    self.scenario.horizon,
                    self.scenario.m),
                duals *
                self.scale ** 2,
                float(
                    u @ u),
                elapsed,
                status)
        if status in ('PrimalInfeasible', 'AlmostPrimalInfeasible'):
            return StepResult(StepStatus.INFEASIBLE, None, None, np.inf, elapsed, status)
        return StepResult(StepStatus.ERROR, None, None, np.inf, elapsed, status)


def make_ustep(scenario: Scenario, moments: Moments) -> 'ClarabelUStep | CvxpyUStep':
    """Build the fastest U-step implementation that supports the scenario."""
    if scenario.inputs.kind is InputSetKind.BOX and scenario.cost is Cost.QUADRATIC:
        return ClarabelUStep(scenario, moments)
    return CvxpyUStep(scenario, moments)
