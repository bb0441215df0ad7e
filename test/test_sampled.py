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
The sampled method: Clopper-Pearson certificates, the paper's states and a dispersed set.

Every claim is checked against an independent answer: scipy.stats for the bound, the exact
binomial law for its coverage, a 10^6-draw Monte Carlo of its own seed stream for the plans,
and the VP plans of the same states for the fuel saved.
"""

import math

from ccoc_ros import load_scenario
from ccoc_ros.analysis.montecarlo import monte_carlo
from ccoc_ros.bounds import get_bound, parse_bound
from ccoc_ros.bounds.sampled import clopper_pearson_upper, draws_needed
from ccoc_ros.errors import BoundError, ConfigError
from ccoc_ros.solvers.compiled import compile_problem
from ccoc_ros.solvers.sampled.search import LADDER
import numpy as np
import pytest
from scipy.stats import binom, binomtest

ALPHA = 0.15
CONFIDENCE = 1.0 - 1e-6


@pytest.mark.parametrize('k, n, beta', [(0, 85, 1e-6), (1, 100, 0.05), (13, 100, 1e-6),
                                        (2661, 20000, 5e-7), (19999, 20000, 0.01)])
def test_clopper_pearson_upper_matches_scipy(k, n, beta):
    test = binomtest(k, n, alternative='less')
    ci = test.proportion_ci(confidence_level=1 - beta, method='exact')
    assert clopper_pearson_upper(k, n, beta) == pytest.approx(ci.high, rel=1e-9, abs=1e-12)
    assert clopper_pearson_upper(n, n, beta) == 1.0


@pytest.mark.parametrize('p, n, beta', [(0.1, 200, 0.05), (0.15, 1000, 0.01), (0.02, 500, 0.1)])
def test_the_bound_covers_a_known_bernoulli(p, n, beta):
    # Exactly: the probability over the binomial law that the bound falls below p.
    ks = np.arange(n + 1)
    below = np.array([clopper_pearson_upper(int(k), n, beta) < p for k in ks])
    assert float(binom.pmf(ks[below], n, p).sum()) <= beta
    # And by simulation with its own seed: the miss rate is within its own 99.9% interval.
    draws = np.random.default_rng(7).binomial(n, p, size=4000)
    misses = sum(clopper_pearson_upper(int(k), n, beta) < p for k in draws)
    assert binomtest(int(misses), 4000).proportion_ci(0.999).low <= beta


def test_draws_needed_is_the_least_that_can_certify():
    for alpha, beta in [(0.15, 1e-6), (0.05, 1e-3), (0.01, 1e-9)]:
        n = draws_needed(alpha, beta)
        assert n == math.ceil(math.log(beta) / math.log(1 - alpha))
        assert clopper_pearson_upper(0, n, beta) <= alpha < clopper_pearson_upper(0, n - 1, beta)
    n = draws_needed(0.15, 1e-6, parts=2)
    assert 2 * clopper_pearson_upper(0, n, 5e-7) <= 0.15
    assert 2 * clopper_pearson_upper(0, n - 1, 5e-7) > 0.15


def test_sampled_is_a_method_not_a_tail_bound():
    assert get_bound('sampled').sample_certified
    with pytest.raises(BoundError, match='certifies plans by samples'):
        parse_bound('sampled', 'bound', tail_only=True)
    with pytest.raises(BoundError, match='sampled method needs 0 < alpha < 1'):
        get_bound('sampled').check_alpha(1.0)


def _recheck(sol, alpha):
    """Recompute a sampled certificate from what the result reports."""
    ex = sol.extra
    parts = [float(b) for b in ex['bound_parts'].split(',')]
    beta_each = (1 - ex['confidence']) / (len(parts) * len(LADDER))
    assert sol.risk_bound == pytest.approx(sum(parts), rel=1e-6)
    assert sol.risk_bound <= alpha
    if len(parts) == 1:
        assert parts[0] == pytest.approx(
            clopper_pearson_upper(ex['violations'], ex['samples'], beta_each), rel=1e-6)


@pytest.fixture(scope='module')
def paper():
    out = {}
    for name in ('paper_gamma', 'paper_beta'):
        sc = load_scenario(name)
        out[name] = (sc, compile_problem(sc).solve(method='sampled', confidence=CONFIDENCE))
    return out


@pytest.mark.parametrize('name, ceiling, readme', [('paper_gamma', 0.835e-3, 0.8319e-3),
                                                   ('paper_beta', 0.910e-3, 0.9092e-3)])
def test_paper_states_are_sample_certified_below_the_inflated_vp_cost(paper, name, ceiling,
                                                                      readme):
    sc, sol = paper[name]
    assert sol.ok and sol.certificate_name == 'sampled'
    assert sol.cost <= ceiling
    assert sol.cost == pytest.approx(readme, rel=1e-3)        # the README's results table
    _recheck(sol, ALPHA)
    d = sol.to_dict()
    assert {d['certificate'], d['confidence'], d['samples']} == {'sampled', CONFIDENCE, 20000}
    assert 0 < d['violations'] < d['samples']
    # Independent: 10^6 trajectories from a seed stream of their own.
    mc = monte_carlo(sc, sol.inputs, samples=1_000_000, seed=2026_12_18, confidence=0.999)
    assert 1.0 - mc.ci_high <= ALPHA
    # The plan spends the budget: far more than the VP plan's 0.3-0.9 %.
    assert 1.0 - mc.satisfaction > 0.08


def test_a_plan_whose_bound_exceeds_alpha_is_never_called_sample_certified():
    sc = load_scenario('paper_beta')
    problem = compile_problem(sc)
    # 100 draws pass the count check (89 would certify with no violation) but the plan that
    # spends the budget violates on ~13 of them: its bound is far above alpha.
    sol = problem.solve(method='sampled', samples=100)
    assert sol.certificate_name == 'vp' and sol.extra['fallback'] == 'vp'
    assert 'no sample-certified plan' in sol.extra['note']
    vp = problem.solve(method='vp')
    assert sol.cost == pytest.approx(vp.cost, rel=1e-9)
    assert sol.risk_bound == pytest.approx(vp.risk_bound, rel=1e-9)


def test_too_few_draws_is_one_line_naming_the_number_needed():
    sc = load_scenario('paper_gamma')
    needed = draws_needed(0.02, (1 - CONFIDENCE) / len(LADDER))
    with pytest.raises(ConfigError, match=rf'needs at least {needed}$') as err:
        compile_problem(sc).solve(method='sampled', samples=100, alpha=0.02)
    assert '\n' not in str(err.value)


def test_ten_dispersed_beta_states_every_vp_plan_has_a_cheaper_sampled_one():
    sc = load_scenario('paper_beta')
    problem = compile_problem(sc)
    rng = np.random.default_rng(14)
    half = np.array([0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])
    savings = []
    for _ in range(10):
        x0 = sc.x0 + rng.uniform(-half, half)
        vp = problem.solve(method='vp', x0=x0)
        sampled = problem.solve(method='sampled', x0=x0)
        if not vp.ok:
            continue
        assert sampled.ok and sampled.certificate_name == 'sampled'
        _recheck(sampled, ALPHA)
        savings.append(1.0 - sampled.cost / vp.cost)
    assert len(savings) >= 8
    assert float(np.mean(savings)) >= 0.06


def test_other_alpha_and_a_gamma_state_off_nominal():
    sc = load_scenario('paper_gamma')
    problem = compile_problem(sc)
    x0 = sc.x0 + np.array([0.4, -0.3, 0.2, 5e-4, -5e-4, 0.0])
    for alpha in (0.05, 0.3):
        sol = problem.solve(method='sampled', x0=x0, alpha=alpha)
        assert sol.ok and sol.certificate_name == 'sampled'
        _recheck(sol, alpha)
        mc = monte_carlo(sc, sol.inputs, x0=x0, samples=200_000, seed=99, confidence=0.999)
        assert 1.0 - mc.ci_high <= alpha


def _model_draws(sc, count, seed):
    return sc.model.sample(np.random.default_rng(seed), count)


def test_recorded_draws_from_npy_parquet_and_mcap_read_alike(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ccoc_ros.logs.multipliers import load_multipliers
    from ccoc_ros.logs.writer import BagWriter
    from ccoc_ros.ros.common import RELIABLE
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    sc = load_scenario('paper_beta')
    xi = _model_draws(sc, 40, 3)
    np.save(tmp_path / 'xi.npy', xi)
    np.save(tmp_path / 'flat.npy', xi.reshape(40, -1))
    flat = xi.reshape(40, -1)
    pq.write_table(pa.table({f'c{j}': flat[:, j] for j in range(flat.shape[1])}),
                   tmp_path / 'xi.parquet')
    with BagWriter(tmp_path / 'run.mcap') as bag:
        bag.add_topic('/sim/b_multipliers', Float64MultiArray, RELIABLE)
        t = 0
        for e in range(40):
            for k in range(sc.horizon if e != 7 else 3):     # episode 7 is cut short
                msg = Float64MultiArray(data=xi[e, k].tolist())
                msg.layout.dim.append(MultiArrayDimension(label=f'step_{k}', size=3, stride=3))
                bag.write('/sim/b_multipliers', msg, log_time_ns=t)
                t += 1
    for name in ('xi.npy', 'flat.npy', 'xi.parquet'):
        assert np.array_equal(load_multipliers(tmp_path / name, sc.horizon, 3), xi)
    from_log = load_multipliers(tmp_path / 'run.mcap', sc.horizon, 3)
    assert np.array_equal(from_log, np.delete(xi, 7, axis=0))
    shape = r'expected shape \(S, 4, 3\) or \(S, 12\), got \(40, 5, 3\)'
    with pytest.raises(ConfigError, match=shape):
        load_multipliers(tmp_path / 'xi.npy', 4, 3)
    (tmp_path / 'bad.npy').write_bytes(b'not an array')
    with pytest.raises(ConfigError, match='cannot be read'):
        load_multipliers(tmp_path / 'bad.npy', 5, 3)
    with pytest.raises(ConfigError, match='expected a .mcap log'):
        load_multipliers(_touch(tmp_path / 'x.csv'), 5, 3)


def _touch(path):
    path.write_text('1,2,3')
    return path


def test_a_plan_certified_by_recorded_draws_says_so():
    sc = load_scenario('paper_beta')
    draws = _model_draws(sc, 80_000, 11)
    sol = compile_problem(sc).solve(method='sampled', draws=draws)
    assert sol.ok and sol.certificate_name == 'sampled'
    assert sol.extra['draws_from'] == 'data' and sol.extra['samples'] == 60_000
    _recheck(sol, ALPHA)
    mc = monte_carlo(sc, sol.inputs, samples=300_000, seed=5, confidence=0.999)
    assert 1.0 - mc.ci_high <= ALPHA
    few = draws[:100]
    with pytest.raises(ConfigError, match='validation draws .* needs at least'):
        compile_problem(sc).solve(method='sampled', draws=few)


def test_carry_books_stay_a_union_bound_in_closed_loop():
    from ccoc_ros.closed_loop.episode import closed_loop
    from ccoc_ros.closed_loop.planner import PlannerConfig, RecedingHorizonPlanner

    sc = load_scenario('paper_beta')
    planner = RecedingHorizonPlanner(sc, PlannerConfig(method='sampled'), precompile=False)
    x = sc.x0
    for k in range(sc.horizon):
        step = planner.make_step(k, x)
        assert step.certified and step.solution.certificate_name == 'sampled'
        # Each plan books step k+1 and the rest apart, within what is left of alpha.
        assert step.risk_spent + step.solution.risk_bound <= ALPHA + 1e-12
        assert len(step.solution.extra['bound_parts'].split(',')) == (2 if k < 4 else 1)
        x = sc.a[k] @ x + sc.model.mean_matrix()[k] @ step.command
    assert planner.risk_spent <= ALPHA
    res = closed_loop(sc, episodes=3, seed=4, config=PlannerConfig(method='sampled'))
    assert res.certified_steps == 15 and res.fallback_steps == 0


def test_at_alpha_005_sampled_plans_exist_where_vp_finds_none():
    sc = load_scenario('paper_beta')
    problem = compile_problem(sc)
    rng = np.random.default_rng(15)
    half = np.array([0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])
    vp_ok = sampled_ok = 0
    for i in range(10):
        x0 = sc.x0 + rng.uniform(-half, half)
        vp = problem.solve(method='vp', x0=x0, alpha=0.05)
        sampled = problem.solve(method='sampled', x0=x0, alpha=0.05)
        vp_ok += vp.ok
        assert sampled.ok or not vp.ok
        if sampled.certificate_name == 'sampled':
            sampled_ok += 1
            _recheck(sampled, 0.05)
            if i < 3:       # independently: 2 10^5 trajectories of their own seed
                mc = monte_carlo(sc, sampled.inputs, x0=x0, samples=200_000, seed=100 + i,
                                 confidence=0.999)
                assert 1.0 - mc.ci_high <= 0.05
    assert vp_ok <= 3 and sampled_ok == 10


def test_a_closed_loop_certifies_every_re_plan_from_recorded_draws():
    from ccoc_ros.closed_loop.episode import closed_loop
    from ccoc_ros.closed_loop.planner import PlannerConfig, RecedingHorizonPlanner

    sc = load_scenario('paper_gamma')
    draws = _model_draws(sc, 40_000, 21)     # whole horizons; the plan at step k uses k ..
    planner = RecedingHorizonPlanner(sc, PlannerConfig(method='sampled'), precompile=False,
                                     draws=draws)
    x = sc.x0
    for k in range(sc.horizon):
        step = planner.make_step(k, x)
        sol = step.solution
        assert sol.certificate_name == 'sampled' and sol.extra['draws_from'] == 'data'
        assert sol.extra['samples'] == 6_000       # 8 000 rows a re-plan, a quarter calibrates
        # rows no other re-plan sees (issue 25: every re-plan had reused the same rows)
        np.testing.assert_array_equal(planner.draws_for(k), draws[8000 * k:8000 * (k + 1), k:])
        x = sc.a[k] @ x + sc.model.mean_matrix()[k] @ step.command
    with pytest.raises(ConfigError, match=r'needs at least \d+ a re-plan, \d+ for the episode'):
        RecedingHorizonPlanner(sc, PlannerConfig(method='sampled'), precompile=False,
                               draws=draws[:500])
    res = closed_loop(sc, episodes=2, seed=6, config=PlannerConfig(method='sampled'),
                      draws=draws)
    assert res.certified_steps == 2 * sc.horizon and res.fallback_steps == 0


def test_a_sample_certified_plan_costlier_than_vp_is_never_returned(monkeypatch):
    """
    The guard, with the failure of issue 24 put back: the optimality phase skipped.

    The surrogate's candidates are then the unoptimised feasibility-phase plans of the
    closed-form start (the search's own first start, the VP plan, is taken away too: from it
    the feasibility phase has nothing to do); they still pass the samples, but cost more than
    the VP plan of the same state and budget, which comes back instead, saying so. Untouched,
    the sampled plan comes back with the VP cost beside it.
    """
    from ccoc_ros.solvers.joint import default
    from ccoc_ros.solvers.joint.newton import PhaseResult
    from ccoc_ros.solvers.sampled import search

    sc = load_scenario('paper_beta')
    tail = sc.tail(sc.horizon - 1)
    problem = compile_problem(tail)
    x = sc.mean_trajectory(compile_problem(sc).solve().inputs, sc.x0)[-2]
    x = x + np.array([0.3, -0.2, 0.1, 5e-4, -4e-4, 2e-4])
    vp = problem.solve(method='vp', x0=x, alpha=0.0548)
    fine = problem.solve(method='sampled', x0=x, alpha=0.0548)
    assert vp.ok and fine.certificate_name == 'sampled' and fine.extra['chosen'] == 'sampled'
    assert fine.cost <= vp.cost == fine.extra['vp_cost']
    _recheck(fine, 0.0548)

    real = default.optimality

    def skipped(joint, u0, **kwargs):
        if joint.bound.name == 'sampled':      # the surrogate's solves only
            return PhaseResult(np.asarray(u0, dtype=float), joint.rho(u0)[0], 0)
        return real(joint, u0, **kwargs)

    class Cold(search._Search):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.start = None

    monkeypatch.setattr(default, 'optimality', skipped)
    monkeypatch.setattr(search, '_Search', Cold)
    sol = problem.solve(method='sampled', x0=x, alpha=0.0548)
    assert sol.ok and sol.certificate_name == 'vp' and sol.extra['chosen'] == 'vp'
    assert 'fallback' not in sol.extra
    assert sol.cost == pytest.approx(vp.cost, rel=1e-12)
    assert sol.risk_bound == pytest.approx(vp.risk_bound, rel=1e-12) and sol.risk_bound <= 0.0548
    assert sol.extra['sampled_cost'] > 10 * sol.cost
    assert 'the VP plan (cost' in sol.extra['note'] and 'is cheaper than the sample-certified' \
        in sol.extra['note']
    assert sol.to_dict()['certificate'] == 'vp'


@pytest.mark.parametrize('name, episodes', [('paper_beta', 20), ('paper_gamma', 10)])
def test_closed_loop_sampled_fuel_is_below_vp_on_the_same_dispersed_episodes(name, episodes):
    """
    Issue 24's regression, as a user flies it: sampled against VP, common random numbers.

    Same initial states (+-0.5 m, +-1 mm/s), same B(k) draws: every re-plan certified, and the
    sampled episodes burn less fuel than their VP twins, each one and on average.
    """
    from ccoc_ros.closed_loop.dispersion import Dispersion
    from ccoc_ros.closed_loop.episode import fly_episode
    from ccoc_ros.closed_loop.planner import PlannerConfig, RecedingHorizonPlanner
    from ccoc_ros.closed_loop.simulator import Simulator

    sc = load_scenario(name)
    disp = Dispersion('uniform', [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])
    fuel = {}
    for method in ('vp', 'sampled'):
        planner = RecedingHorizonPlanner(sc, PlannerConfig(method=method))
        sim = Simulator(sc)
        recs = [fly_episode(planner, sim, seed=3, episode=e, dispersion=disp)
                for e in range(episodes)]
        assert all(r.certified_steps == sc.horizon and r.fallback_steps == 0 for r in recs)
        fuel[method] = np.array([r.cost for r in recs])
    assert np.all(fuel['sampled'] <= fuel['vp'])
    assert fuel['sampled'].mean() <= 0.97 * fuel['vp'].mean()


def _hostile_draw_files(folder, horizon):
    """Eleven broken recorded-draws files (issue 25), each made for real."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    good = np.zeros((50, horizon, 3))
    files = {}
    files['empty.npy'] = folder / 'empty.npy'
    files['empty.npy'].write_bytes(b'')
    for name, data in (('nan.npy', np.full_like(good, np.nan)),
                       ('inf.npy', np.full_like(good, np.inf)),
                       ('shape.npy', np.zeros((50, horizon + 1, 3)))):
        files[name] = folder / name
        np.save(files[name], data)
    files['object.npy'] = folder / 'object.npy'
    np.save(files['object.npy'], np.array([{'a': 1}] * 3, dtype=object), allow_pickle=True)
    huge = folder / 'huge.npy'             # a header claiming 10^12 rows, and no data
    header = np.lib.format.header_data_from_array_1_0(good)
    header['shape'] = (10**12, horizon, 3)
    with huge.open('wb') as out:
        np.lib.format.write_array_header_1_0(out, header)
    files['huge.npy'] = huge
    files['few.npy'] = folder / 'few.npy'
    np.save(files['few.npy'], good[:3] + 1.0)
    files['strings.parquet'] = folder / 'strings.parquet'
    pq.write_table(pa.table({f'c{j}': ['x'] * 4 for j in range(horizon * 3)}),
                   files['strings.parquet'])
    files['missing.parquet'] = folder / 'missing.parquet'
    pq.write_table(pa.table({'c0': [1.0, 2.0]}), files['missing.parquet'])
    files['garbage.mcap'] = folder / 'garbage.mcap'
    files['garbage.mcap'].write_bytes(b'\x89MCAP0\r\n' + bytes(range(256)) * 4)
    files['text.parquet'] = folder / 'text.parquet'
    files['text.parquet'].write_text('not a parquet file\n')
    return files


def test_hostile_recorded_draws_files_get_one_line_and_exit_2(tmp_path):
    """
    Eleven broken files: each refused with one line naming the file, never a traceback.

    The loader is checked on all of them, the command line on the empty ``.npy`` (it gave
    a traceback, EOFError, exit 1) and on a garbage MCAP.
    """
    import subprocess
    import sys
    from ccoc_ros.logs.multipliers import load_multipliers
    sc = load_scenario('paper_beta')
    files = _hostile_draw_files(tmp_path, sc.horizon)
    assert len(files) == 11
    problem = compile_problem(sc)
    for name, path in files.items():
        with pytest.raises(ConfigError) as err:
            draws = load_multipliers(path, sc.horizon, 3)
            problem.solve(method='sampled', draws=draws)        # 'few': too few to certify
        assert '\n' not in str(err.value), name
    for name in ('empty.npy', 'garbage.mcap'):
        run = subprocess.run([sys.executable, '-m', 'ccoc_ros.tools.cli', 'solve', 'paper_beta',
                              '--method', 'sampled', '--samples-from', str(files[name])],
                             capture_output=True, text=True, timeout=120)
        assert run.returncode == 2, (name, run.stderr)
        assert 'Traceback' not in run.stderr and len(run.stderr.strip().splitlines()) == 1


def test_the_planner_seed_setting_reaches_the_sampled_draws():
    """``sample_seed`` (issue 25): the same seed gives the same certificate, another new draws."""
    from ccoc_ros.closed_loop.planner import PlannerConfig, RecedingHorizonPlanner
    sc = load_scenario('paper_beta')
    found = {}
    for seed in (0, 7, 7):
        planner = RecedingHorizonPlanner(sc, PlannerConfig(method='sampled', sample_seed=seed),
                                         precompile=False)
        sol = planner.make_step(0, sc.x0).solution
        assert sol.certificate_name == 'sampled'
        found.setdefault(seed, []).append((sol.extra['violations'], sol.cost))
    assert found[7][0] == found[7][1]
    assert found[0][0] != found[7][0]
    with pytest.raises(ConfigError, match='sample_seed'):
        PlannerConfig(sample_seed=-1)


def test_every_episode_of_a_campaign_has_draws_of_its_own():
    """
    Issue 25: ``fly_episode`` gives each episode validation draws of its own.

    Same state, same budget: episodes 0 and 1 certify on other draws (other violation counts),
    episode 0 flown again reproduces itself, and a planner not reset with a seed (a node's run)
    uses ``sample_seed`` alone; one calibration set is kept per compiled problem (drawn on
    ``sample_seed``, shared by the episodes: :mod:`test_sample_check`).
    """
    from ccoc_ros.closed_loop.episode import fly_episode
    from ccoc_ros.closed_loop.planner import PlannerConfig, RecedingHorizonPlanner
    from ccoc_ros.closed_loop.simulator import Simulator
    sc = load_scenario('paper_beta')
    planner = RecedingHorizonPlanner(sc, PlannerConfig(method='sampled', sample_seed=3),
                                     precompile=False)
    alone = planner.make_step(0, sc.x0).solution
    seeds, counts = [], []
    for episode in (0, 1, 0):
        fly_episode(planner, Simulator(sc, 0), seed=0, episode=episode)
        seeds.append(planner.sample_seed)
        planner.reset()                          # no seed: the episode's seeds stay
        sol = planner.make_step(0, sc.x0).solution
        assert sol.certificate_name == 'sampled'
        counts.append((sol.extra['violations'], sol.cost))
    assert seeds[0] == seeds[2] != seeds[1] != 3
    assert counts[0] == counts[2] != counts[1]
    fresh = RecedingHorizonPlanner(sc, PlannerConfig(method='sampled', sample_seed=3),
                                   precompile=False)
    assert fresh.sample_seed == 3
    assert fresh.make_step(0, sc.x0).solution.extra['violations'] == alone.extra['violations']
    kept = [key for key in fresh._problem(0).local_cache if 'calibration' in str(key)]
    assert len(kept) == 1
