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

"""The check of a plan on draws: its counts against a plain float64 count, its buffers."""

from ccoc_ros import load_scenario
from ccoc_ros.closed_loop.dispersion import Dispersion
from ccoc_ros.errors import ConfigError
from ccoc_ros.solvers.compiled import compile_problem
from ccoc_ros.solvers.sampled.draws import (
    check, data_draws, model_draws, parts_of, SampleDraws)
import numpy as np
import pytest


def _plain(problem, u, x0, draws, part):
    """Count violations the straightforward way: realised values in float64, then compare."""
    mo = problem.moments
    xi = np.asarray(draws.xi, dtype=float)
    bad = mo.realised(u, x0, xi, draws.noise) > mo.h[None]
    of_row = part[mo.step - 1]
    per = [int(np.count_nonzero(bad[:, of_row == j].any(axis=1))) for j in range(part.max() + 1)]
    return per, int(np.count_nonzero(bad.any(axis=1)))


@pytest.mark.parametrize('name', ['paper_beta', 'paper_gamma'])
def test_counts_match_a_plain_float64_count_on_model_and_recorded_draws(name):
    sc = load_scenario(name)
    problem = compile_problem(sc)
    disp = Dispersion('uniform', [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])
    rng = np.random.default_rng(5)
    for i in range(4):
        x0 = sc.x0 + disp.sample(1, i)
        sol = problem.solve(method='sampled', x0=x0, split_first=bool(i % 2))
        part = parts_of(sc.horizon, bool(i % 2))
        # a float32 check of the same size first: its buffers must not serve the float64 one
        drawn = model_draws(problem, rng, 20_000, keep=True)
        single = SampleDraws(drawn.xi.astype(np.float32), drawn.noise)
        check(problem, sol.inputs, x0, single, part)
        mine = check(problem, sol.inputs, x0, drawn, part)
        assert (list(mine.per_part), mine.joint) == _plain(problem, sol.inputs, x0, drawn, part)
        assert mine.per_part.sum() >= mine.joint > 0
        recorded = sc.model.sample(rng, 8_000)       # C-ordered draws, as recorded ones are
        cal, val = data_draws(problem, recorded, rng)
        mine = check(problem, sol.inputs, x0, val, part)
        assert (list(mine.per_part), mine.joint) == _plain(problem, sol.inputs, x0, val, part)


@pytest.mark.parametrize('name', ['paper_beta', 'paper_gamma'])
def test_the_rows_left_out_are_rows_no_draw_violates_and_the_counts_do_not_move(name):
    """
    The screening of check, against the plain count on plans that make many rows near-active.

    Random plans in the box, the sampled plans and plans scaled to put half-spaces at their
    bounds; float64 draws (the plain count) and float32 ones (a float32 count of every row).
    """
    sc = load_scenario(name)
    problem = compile_problem(sc)
    mo = problem.moments
    rng = np.random.default_rng(17)
    drawn = model_draws(problem, rng, 5_000, keep=True)
    single = SampleDraws(drawn.xi.astype(np.float32), None)
    low, high = sc.inputs.box()
    sampled = problem.solve(method='sampled').inputs
    plans = [rng.uniform(low, high, size=sampled.shape) * rng.uniform(0.0, 1.0)
             for _ in range(12)] + [sampled * f for f in (0.9, 1.0, 1.1, 1.3)]
    left_out = 0
    for u in plans:
        for split in (False, True):
            part = parts_of(sc.horizon, split)
            mine = check(problem, u, sc.x0, drawn, part)
            assert (list(mine.per_part), mine.joint) == _plain(problem, u, sc.x0, drawn, part)
            # float32: every row's values in float32, the same tests
            values = (mo.sample_map(u).T.astype(np.float32)
                      @ single.xi.reshape(single.size, -1).T)
            bad = values > (mo.h - mo.mean(u, sc.x0)).astype(np.float32)[:, None]
            of_row = part[mo.step - 1]
            per = [int(np.count_nonzero(bad[of_row == j].any(axis=0)))
                   for j in range(part.max() + 1)]
            ours = check(problem, u, sc.x0, single, part)
            assert (list(ours.per_part), ours.joint) == (per, int(np.count_nonzero(
                bad.any(axis=0))))
        bound = np.abs(mo.sample_map(u).T) @ drawn.reach
        left_out += int(np.count_nonzero(mo.h - mo.mean(u, sc.x0) > bound * 1.001))
    assert left_out > 0           # the screening was exercised, not only the full product


def test_a_reused_validation_buffer_is_the_next_draw_and_kept_draws_stay():
    sc = load_scenario('paper_beta')
    problem = compile_problem(sc)
    rng = np.random.default_rng(0)
    kept = model_draws(problem, rng, 1000, keep=True)
    first = model_draws(problem, rng, 1000, keep=False)
    copy = first.xi.copy()
    second = model_draws(problem, rng, 1000, keep=False)
    assert np.shares_memory(first.xi, second.xi) and not np.array_equal(copy, second.xi)
    assert not np.shares_memory(kept.xi, second.xi)
    # centred draws of the model's law
    big = model_draws(problem, rng, 100_000, keep=True)
    assert np.allclose(big.xi.mean(axis=0), 0.0, atol=3e-4)
    assert np.allclose(big.xi.var(axis=0), sc.model.cov[:, [0, 1, 2], [0, 1, 2]], rtol=0.03)


def test_a_campaign_shares_one_calibration_and_validates_each_episode_apart():
    """The planner passes the campaign's seed for the calibration, the episode's for the rest."""
    from ccoc_ros.closed_loop.episode import fly_episode
    from ccoc_ros.closed_loop.planner import PlannerConfig, RecedingHorizonPlanner
    from ccoc_ros.closed_loop.simulator import Simulator
    sc = load_scenario('paper_beta')
    planner = RecedingHorizonPlanner(sc, PlannerConfig(method='sampled', sample_seed=4),
                                     precompile=False)
    problem = planner._problem(0)
    kept, seeds = [], []
    for episode in (0, 1):
        fly_episode(planner, Simulator(sc, 0), seed=0, episode=episode)
        kept.append(problem.local_cache['sampled_calibration'])
        seeds.append(planner.sample_seed)
    assert kept[0] is kept[1] and kept[0][0] == 4           # drawn once, on the base seed
    assert seeds[0] != seeds[1]                              # validation streams apart


@pytest.mark.parametrize('field, value', [('calibration_seed', -1), ('calibration_seed', 'x'),
                                          ('calibration_seed', 1.5), ('search_hint', 0.4)])
def test_a_bad_calibration_seed_or_hint_is_an_error_naming_it(field, value):
    problem = compile_problem(load_scenario('paper_beta'))
    with pytest.raises(ConfigError, match=field):
        problem.solve(method='sampled', **{field: value})


@pytest.mark.parametrize('dtype, hair', [
    (np.float64, 1e-12), (np.float64, -1e-12), (np.float64, -1e-14), (np.float64, 1e-6),
    (np.float64, -1e-6), (np.float32, 1e-4), (np.float32, -1e-4)])
def test_a_draw_at_the_screening_bound_is_counted_as_the_plain_count_counts_it(dtype, hair):
    """
    One draw puts a half-space a hair past, or a hair short of, its right-hand side.

    The draw attains the row's screening bound, so the row is left out only when the hair
    is short by more than the slack (-1e-14 is inside it: the row is computed). A hair within
    the rounding of the product itself (an exact tie) may go either way in any float count.
    """
    sc = load_scenario('paper_beta')
    problem = compile_problem(sc)
    mo = problem.moments
    u = problem.solve(method='sampled').inputs
    coef, limit = mo.sample_map(u).T, mo.h - mo.mean(u, sc.x0)
    row = int(np.argmax(np.where(limit > 0, np.abs(coef).sum(axis=1) / limit, -np.inf)))
    t = limit[row] * (1.0 + hair) / np.abs(coef[row]).sum()
    xi = np.zeros((50, coef.shape[1]))
    xi[7] = np.sign(coef[row]) * t          # the draw that attains sum |coef| t, its reach
    draws = SampleDraws(xi.reshape(50, sc.horizon, -1).astype(dtype), None)
    part = parts_of(sc.horizon, False)
    values = coef.astype(dtype) @ draws.xi.reshape(50, -1).T
    bad = values > limit.astype(dtype)[:, None]
    mine = check(problem, u, sc.x0, draws, part)
    assert mine.joint == int(np.count_nonzero(bad.any(axis=0)))
    assert mine.joint == (1 if bad[row, 7] else 0)
