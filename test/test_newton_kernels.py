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


"""The compiled Newton phases against the numpy ones and the plain risk formulas."""

import os
from pathlib import Path
import shutil
import subprocess
import sys
import time

from ccoc_ros import load_scenario
from ccoc_ros.bounds import get_bound
from ccoc_ros.bounds.base import TailBound
from ccoc_ros.closed_loop.dispersion import Dispersion
from ccoc_ros.solvers.compiled import compile_problem
from ccoc_ros.solvers.joint import kernels as newton_kernels, newton, risk
from ccoc_ros.solvers.joint.default import reduced_risk
from ccoc_ros.solvers.joint.newton import feasibility, JointProblem, optimality
import numpy as np
import pytest
from support.kernel_cache import seed
from support.plain_risk import plain_evaluate


def _joint(sc, x0, method, alpha, compiled=True):
    risk = reduced_risk(compile_problem(sc))
    low, high = sc.inputs.box()
    return JointProblem(risk, x0, get_bound(method), alpha, np.tile(low, sc.horizon),
                        np.tile(high, sc.horizon), compiled=compiled)


def _states(sc, count, seed=5):
    disp = Dispersion('uniform', [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])
    return [sc.x0 + disp.sample(seed, i) for i in range(count)]


def test_the_kernels_share_the_constants_of_the_numpy_phases():
    assert newton_kernels.NEGLIGIBLE == risk._NEGLIGIBLE
    assert newton_kernels.BUDGET == newton._BUDGET


@pytest.mark.parametrize('method', ['vp', 'cantelli', 'gaussian'])
def test_the_compiled_evaluation_is_the_plain_formula(method):
    sc = load_scenario('paper_beta')
    plan = compile_problem(sc).solve().inputs.ravel()
    rng = np.random.default_rng(3)
    for x0 in _states(sc, 3):
        jp = _joint(sc, x0, method, 0.1)
        mod, args = jp.kernel
        for scale in (0.0, 0.3, 1.5):     # at a plan, near it, far (rho below lam_min)
            u = plan * (1.0 + scale * rng.standard_normal(plan.size))
            for order in (0, 1, 2):
                phi, rho, grad, hess = mod.evaluate(*args, u, order)
                ref = plain_evaluate(jp.risk, u, x0, jp.bound, order=order, alpha=0.1)
                assert phi == pytest.approx(ref.phi, rel=1e-13)
                np.testing.assert_allclose(rho, ref.rho, rtol=1e-13)
                if order:
                    np.testing.assert_allclose(grad, ref.grad, rtol=1e-11,
                                               atol=1e-13 * np.max(np.abs(ref.grad)))
                if order > 1:
                    np.testing.assert_allclose(hess, ref.hess, rtol=1e-11,
                                               atol=1e-13 * np.max(np.abs(ref.hess)))


def test_a_sure_violation_is_infinite_risk_in_both():
    sc = load_scenario('paper_gamma')
    jp = _joint(sc, sc.x0, 'vp', 0.1)
    zero = np.zeros(sc.horizon * sc.m)        # no thrust: no std, the targets are missed
    mod, args = jp.kernel
    phi, rho, grad, _ = mod.evaluate(*args, zero, 2)
    ref = jp.risk.evaluate(zero, sc.x0, jp.bound, order=2)
    assert phi == ref.phi == np.inf and grad.size == 0 and np.all(rho == -np.inf)
    out = feasibility(jp, zero)
    assert out.phi == np.inf and out.iterations == 1


@pytest.mark.parametrize('case,method,alpha,horizon', [
    ('paper_gamma', 'vp', 0.15, None), ('paper_beta', 'cantelli', 0.05, None),
    ('paper_beta', 'vp', 0.05, None), ('paper_gamma', 'gaussian', 0.1, None),
    ('paper_gamma', 'vp', 0.15, 20), ('paper_beta', 'vp', 0.3, None),
    ('paper_gamma', 'cantelli', 0.8, None)])
def test_the_compiled_phases_are_the_numpy_phases(case, method, alpha, horizon):
    """Seeded dispersed states: the same iterations, plans and costs to rounding."""
    sc = load_scenario(case)
    if horizon:
        from ccoc_ros.tools.paper import paper_scenario
        sc = paper_scenario(case.split('_')[1], horizon)
    for x0 in _states(sc, 4):
        fast, slow = _joint(sc, x0, method, alpha), _joint(sc, x0, method, alpha, False)
        assert fast.kernel is not None and slow.kernel is None
        start = np.clip(fast.risk.start_plan(x0), fast.lower, fast.upper)
        f1, f2 = feasibility(fast, start), feasibility(slow, start)
        if f2.phi > 0.98 * alpha:
            # a stall at a local minimum above alpha: flat there, so rounding moves the plan
            assert f1.phi == pytest.approx(f2.phi, rel=1e-5)
            continue
        # equal to what rounding through a few shifted Newton systems leaves
        assert f1.iterations == f2.iterations
        assert f1.phi == pytest.approx(f2.phi, rel=1e-6)
        np.testing.assert_allclose(f1.u, f2.u, rtol=1e-5, atol=1e-9 * np.abs(f2.u).max())
        if f2.phi <= alpha * (1.0 - 1e-9):
            o1, o2 = optimality(fast, f2.u), optimality(slow, f2.u)
            first = min((o1, o2), key=lambda o: o.iterations)
            if o1.iterations != o2.iterations:
                # rounding on the stopping test only: the first to stop met the tolerance
                # (1e-9) by a hair, one iteration before the other
                assert abs(o1.iterations - o2.iterations) == 1 and 0.99e-9 < first.kkt <= 1e-9
            rel = 1e-11 if o1.iterations == o2.iterations else 1e-9
            assert float(o1.u @ o1.u) == pytest.approx(float(o2.u @ o2.u), rel=rel)
            assert o1.phi <= alpha * newton._BUDGET and o2.phi <= alpha * newton._BUDGET


def test_a_deadline_runs_the_phases_an_iteration_a_call_to_the_same_end():
    sc = load_scenario('paper_beta')
    for x0 in _states(sc, 2):
        jp = _joint(sc, x0, 'vp', sc.alpha)
        start = np.clip(jp.risk.start_plan(x0), jp.lower, jp.upper)
        later = time.perf_counter() + 3600.0
        whole, chunked = feasibility(jp, start), feasibility(jp, start, deadline=later)
        assert whole.iterations == chunked.iterations
        np.testing.assert_array_equal(whole.u, chunked.u)
        o1, o2 = optimality(jp, whole.u), optimality(jp, whole.u, deadline=later)
        assert o1.iterations == o2.iterations
        assert float(o1.u @ o1.u) == pytest.approx(float(o2.u @ o2.u), rel=1e-12)
        # a deadline already passed: one iteration, then the phase stops
        assert feasibility(jp, start, deadline=time.perf_counter() - 1.0).iterations == 1


class _Rational2(TailBound):
    """A bound the kernels do not know: the numpy phases run it."""

    name = 'test_rational2'
    lam_min = 1.0
    gaussian_only = False

    def risk(self, lam):
        return 0.5 / (np.asarray(lam, float) ** 2 + 1.0)

    def slope(self, lam):
        lam = np.asarray(lam, float)
        return lam / (lam * lam + 1.0) ** 2

    def slope_derivative(self, lam):
        lam2 = np.asarray(lam, float) ** 2
        return (1.0 - 3.0 * lam2) / (lam2 + 1.0) ** 3

    def lam_for_risk(self, risk):
        return np.sqrt(np.maximum(0.5 / np.asarray(risk, float) - 1.0, 0.0))

    def slope_inverse(self, y, guess=None):
        raise NotImplementedError


def test_a_bound_without_a_compiled_tail_runs_the_numpy_phases():
    sc = load_scenario('paper_gamma')
    risk = reduced_risk(compile_problem(sc))
    low, high = sc.inputs.box()
    jp = JointProblem(risk, sc.x0, _Rational2(), 0.1, np.tile(low, sc.horizon),
                      np.tile(high, sc.horizon))
    assert jp.kernel is None
    out = feasibility(jp, np.clip(risk.start_plan(sc.x0), jp.lower, jp.upper))
    assert np.isfinite(out.phi) and out.iterations >= 1


def test_the_cold_start_is_the_least_squares_fit_of_the_last_step():
    sc = load_scenario('paper_beta')
    risk = reduced_risk(compile_problem(sc))
    mo = risk.moments
    last = mo.step == mo.step.max()
    for x0 in _states(sc, 3):
        rhs = risk.h_tight[last] - mo.e_x0[last] @ x0
        ref = np.linalg.lstsq(mo.e_u[last], rhs, rcond=None)[0]
        np.testing.assert_allclose(risk.start_plan(x0), ref, rtol=1e-9, atol=1e-15)


ROOT = Path(__file__).resolve().parents[1]
_SOLVE = ('import warnings; warnings.simplefilter("always")\n'
          'from ccoc_ros import load_scenario, solve\n'
          'sol = solve(load_scenario("paper_gamma"))\n'
          'import numba\n'
          'print(sol.status.value, repr(sol.cost), "cache=" + numba.config.CACHE_DIR)\n')


def _read_only_run(tmp_path, also_tmp):
    """Solve in a mount namespace where the package copy, HOME (and maybe /tmp) are read-only."""
    if os.geteuid() != 0 or not shutil.which('unshare') or subprocess.run(
            ['unshare', '-m', 'true'], capture_output=True).returncode != 0:
        pytest.skip('needs root and unshare -m to make read-only mounts')
    pkg, home, tmp = tmp_path / 'pkg', tmp_path / 'home', tmp_path / 'tmp'
    for folder in (home, tmp):
        folder.mkdir()
    shutil.copytree(ROOT / 'ccoc_ros', pkg / 'ccoc_ros',
                    ignore=shutil.ignore_patterns('__pycache__'))
    shutil.copytree(ROOT / 'config', pkg / 'config')
    mounts = [pkg, home] + ([tmp] if also_tmp else [])
    script = ' && '.join(f'mount --bind {m} {m} && mount -o remount,bind,ro {m}' for m in mounts)
    env = dict(os.environ, HOME=str(home), TMPDIR=str(tmp), PYTHONPATH=str(pkg))
    env.pop('NUMBA_CACHE_DIR', None)
    if not also_tmp:
        # where the cache moves, the checkout's entries but one: the run loads them and
        # compiles (and writes) feasibility alone, not all sixteen kernels (~20 s of CPU)
        seed(pkg, tmp / f'ccoc_ros-numba-{os.getuid()}', skip=('feasibility',))
    # with /tmp read-only too, no temporary directory is usable (TMPDIR, /tmp, /var/tmp, cwd)
    extra = (' && mount --bind /tmp /tmp && mount -o remount,bind,ro /tmp'
             ' && mount --bind /var/tmp /var/tmp && mount -o remount,bind,ro /var/tmp'
             if also_tmp else '')
    run = subprocess.run(['unshare', '-m', 'sh', '-c',
                          f"{script}{extra} && cd {pkg} && {sys.executable} -c '{_SOLVE}'"],
                         env=env, capture_output=True, text=True, timeout=600)
    return run, tmp


def test_a_read_only_install_moves_the_kernel_cache_to_the_temporary_folder(tmp_path):
    """No writable package folder or home: numba's cache goes to TMPDIR, the solve is the same."""
    run, tmp = _read_only_run(tmp_path, also_tmp=False)
    assert run.returncode == 0, run.stdout + run.stderr
    status, cost, folder = run.stdout.split()
    assert status == 'solved' and float(cost) == pytest.approx(0.8929650810e-3, rel=1e-9)
    assert folder == f'cache={tmp}/ccoc_ros-numba-{os.getuid()}'
    written = (tmp / f'ccoc_ros-numba-{os.getuid()}').rglob('kernels.feasibility-*.nbi')
    assert any(written), 'nothing cached'
    assert 'Warning' not in run.stderr


def test_no_writable_folder_at_all_runs_the_numpy_phases_with_one_warning(tmp_path):
    run, _ = _read_only_run(tmp_path, also_tmp=True)
    assert run.returncode == 0, run.stdout + run.stderr
    status, cost, folder = run.stdout.split()
    assert status == 'solved' and float(cost) == pytest.approx(0.8929650810e-3, rel=1e-9)
    assert folder == 'cache='
    warned = [line for line in run.stderr.splitlines() if 'RuntimeWarning' in line]
    assert len(warned) == 1 and 'numpy phases' in warned[0] and 'NUMBA_CACHE_DIR' in warned[0]


@pytest.mark.parametrize('case', ['paper_gamma', 'paper_beta'])
def test_a_plan_of_negligible_risk_is_left_by_the_cost_step_in_both(case):
    """
    The cold start of a one-step tail: every Gaussian tail is negligible there, or underflows.

    Both phases leave it for the same KKT point on the budget, far cheaper than the start (the
    optimality phase used to return it as it was: issue 24), or for no thrust at all where
    the mean lands inside the targets without it.
    """
    sc = load_scenario(case)
    tail = sc.tail(sc.horizon - 1)
    # about where a closed loop stands with one step left: the VP plan's mean, dispersed
    arrival = sc.mean_trajectory(compile_problem(sc).solve().inputs, sc.x0)[-2]
    disp = Dispersion('uniform', [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])
    thrust = 0
    for x0 in [arrival + disp.sample(8, i) for i in range(4)]:
        fast, slow = _joint(tail, x0, 'gaussian', 0.05), _joint(tail, x0, 'gaussian', 0.05, False)
        start = np.clip(fast.risk.start_plan(x0), fast.lower, fast.upper)
        # negligible risk (below 1e-13 alpha: no gradient) or none at all (underflow)
        assert fast.rho(start)[0] <= risk._NEGLIGIBLE * 0.05
        o1, o2 = optimality(fast, start), optimality(slow, start)
        assert float(o1.u @ o1.u) == pytest.approx(float(o2.u @ o2.u), rel=1e-9, abs=1e-300)
        if not np.any(o2.u):
            assert o1.phi == o2.phi == 0.0        # no thrust, no std: the mean lands inside
            continue
        thrust += 1
        for out in (o1, o2):
            assert 0.05 * (1.0 - 1e-6) <= out.phi <= 0.05 * newton._BUDGET   # budget spent
            assert float(out.u @ out.u) < 0.1 * float(start @ start)
            # a first-order point: the phase started there stops at once, where it is
            again = optimality(fast, out.u)
            assert again.iterations <= 1 and again.kkt <= 1e-9
            assert float(again.u @ again.u) == pytest.approx(float(out.u @ out.u), rel=1e-12)
    assert thrust >= 2
