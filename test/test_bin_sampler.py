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

"""Exact draws by equal-probability bins: the hat and squeeze hold, the draws follow the law."""

from ccoc_ros.model.bin_kernels import flat_fill, sfc64_flat_fill
from ccoc_ros.model.bin_sampler import (
    _Work, BinTable, flat_fill_numpy, model_sampler, ModelSampler)
from ccoc_ros.model.random_model import column_multipliers, covariance_model, Distribution
import numpy as np
import pytest
from scipy import stats

# Log-concave laws of every family the package calls log-concave, at ordinary and edge
# parameters (flat, a density that is infinite-free but steep at an end, heavy skew).
LAWS = [('beta', {'a': 152, 'b': 8}), ('gamma', {'a': 1000, 'scale': 1e-3}),
        ('beta', {'a': 1, 'b': 1}), ('beta', {'a': 1, 'b': 40}), ('beta', {'a': 3, 'b': 2}),
        ('gamma', {'a': 1}), ('gamma', {'a': 2.5, 'scale': 7}), ('norm', {'loc': 2, 'scale': 3}),
        ('uniform', {'loc': -1, 'scale': 2}), ('laplace', {}), ('expon', {'scale': 0.2}),
        ('logistic', {}), ('truncnorm', {'a': -0.5, 'b': 2.0})]


def _law(family, params):
    dist = Distribution(family, params)
    assert dist.log_concave
    return dist.frozen()


@pytest.mark.parametrize('family,params', LAWS)
def test_the_hat_and_squeeze_bound_the_density_on_every_bin(family, params):
    """The inequality the exactness rests on, on a fine grid of every interior bin."""
    law = _law(family, params)
    tab = BinTable.build(law)
    k = tab.bins
    t = np.linspace(0.0, 1.0, 33)
    x = tab.knots[1:k - 1, None] + t[None] * tab.width[1:k - 1, None]
    dens = law.pdf(x)
    hat = tab.hat[1:k - 1, None]
    assert np.all(dens <= hat)
    assert np.all(tab.floor[1:k - 1, None] <= dens)
    # the flat part holds its share of the bin: floor x width of the bin's 1/K, never more
    assert np.allclose(tab.share, tab.floor * tab.width * k, rtol=1e-12, atol=0.0)
    assert np.all((tab.share >= 0) & (tab.share <= 1)) and tab.share[0] == tab.share[-1] == 0
    # equal probability: each bin holds 1/K of the law, so that the draws' law is within half
    # the summed deviation (total variation) of the law itself: far below any certified bound
    assert np.sum(np.abs(np.diff(law.cdf(tab.knots)) - 1.0 / k)) <= 1e-10


@pytest.mark.parametrize('family,params', LAWS)
def test_the_chords_of_log_f_bound_it_on_every_inner_bin(family, params):
    """Its own chord below, the neighbours' chords extended above: what _decide trusts."""
    from ccoc_ros.model.bin_sampler import LOG_SLACK
    law = _law(family, params)
    tab = BinTable.build(law)
    k = tab.bins
    j = np.arange(1, k - 1)[:, None]
    x = tab.knots[j] + np.linspace(0.0, 1.0, 33)[None] * tab.width[j]
    log_f = law.logpdf(x)
    left, right = x - tab.knots[j], x - tab.knots[j + 1]
    below = tab.log_knot[j] + tab.chord[j] * left
    over = np.fmin(tab.log_knot[j] + tab.chord[j - 1] * left,
                   tab.log_knot[j + 1] + tab.chord[j + 1] * right)
    assert np.all(below <= log_f + LOG_SLACK)
    assert np.all(log_f <= over + LOG_SLACK)
    assert np.all(np.isfinite(over[1:-1]))      # both neighbours' chords inside the interior


@pytest.mark.parametrize('family,params', LAWS)
def test_the_exponential_hats_bound_the_density_over_both_outer_bins(family, params):
    """The chord of log f over the next bin lies above log f all the way to the support's end."""
    law = _law(family, params)
    tab = BinTable.build(law)
    k = tab.bins
    assert np.all(np.isfinite(tab.slope))       # every log-concave law here gets its hats
    for side, inner, end in ((0, tab.knots[1], tab.knots[0]), (1, tab.knots[k - 1],
                                                               tab.knots[k])):
        far = end if np.isfinite(end) else inner + (inner - law.mean()) * 40 + (
            -1 if side == 0 else 1) * 40 * law.std()
        x = inner + (far - inner) * np.linspace(0.0, 1.0, 2001)[1:] ** 2
        log_f = law.logpdf(x)
        hat = tab.edge[side] + tab.slope[side] * (x - inner)
        assert np.all(log_f <= hat + 1e-9), family


@pytest.mark.parametrize('family,params', LAWS)
def test_draws_follow_the_law_in_the_bulk_and_in_both_tails(family, params):
    law = _law(family, params)
    tab = BinTable.build(law)
    out = np.empty(400_000)
    tab.fill(np.random.default_rng(7), out, _Work.of(out.size))
    assert np.all(np.isfinite(out))
    lo, hi = law.support()
    assert np.all((out >= lo) & (out <= hi))
    # Kolmogorov-Smirnov against scipy's cdf (independent of the table): 13 laws at 1e-4 each
    assert stats.kstest(out, law.cdf).pvalue > 1e-4
    # the outer bins (drawn by inversion) and the first interior bins hold their share
    for q in (1.0 / 8192, 3.0 / 4096, 1.0 - 3.0 / 4096, 1.0 - 1.0 / 8192):
        share = np.count_nonzero(out <= law.ppf(q))
        low, high = stats.binom.ppf([1e-5, 1 - 1e-5], out.size, q)
        assert low <= share <= high, (q, share / out.size)


def test_the_paper_laws_match_numpy_draws_in_mean_variance_and_quantiles():
    """An independent sampler (numpy's gamma ratio) against the bins, two-sample."""
    for law, ref in ((stats.beta(152, 8), lambda r, s: r.beta(152, 8, s)),
                     (stats.gamma(1000, scale=1e-3), lambda r, s: r.gamma(1000, 1e-3, s))):
        out = np.empty(300_000)
        BinTable.build(law).fill(np.random.default_rng(1), out, _Work.of(out.size))
        other = ref(np.random.default_rng(2), out.size)
        assert stats.ks_2samp(out, other).pvalue > 1e-3
        assert out.mean() == pytest.approx(law.mean(), abs=5 * law.std() / np.sqrt(out.size))
        assert out.var() == pytest.approx(law.var(), rel=0.02)


def test_a_model_sampler_centres_each_coordinate_and_keeps_them_apart():
    nominal = np.tile(np.eye(6, 3), (4, 1, 1))
    laws = [[Distribution('beta', {'a': 152, 'b': 8}), Distribution('gamma', {'a': 1000,
                                                                              'scale': 1e-3}),
             Distribution('norm', {'loc': 5.0, 'scale': 0.1})] for _ in range(4)]
    model = column_multipliers(nominal, [0, 1, 2], laws)
    sampler = model_sampler(model)
    assert isinstance(sampler, ModelSampler) and len(sampler.groups) == 3
    xi = sampler.draw(np.random.default_rng(0), 100_000)
    assert xi.shape == (100_000, 4, 3)
    assert xi.reshape(100_000, -1).T.flags['C_CONTIGUOUS']      # the layout the check reads
    assert np.allclose(xi.mean(axis=0), 0.0, atol=2e-3)
    assert np.allclose(xi.var(axis=0), model.cov[:, [0, 1, 2], [0, 1, 2]], rtol=0.03)
    # column 1 is the gamma law (right-skewed), column 0 the beta (left-skewed)
    assert np.all(stats.skew(xi[:, :, 1], axis=0) > 0)
    assert np.all(stats.skew(xi[:, :, 0], axis=0) < 0)


def test_a_given_buffer_is_overwritten_and_a_kept_draw_is_not():
    model = column_multipliers(np.tile(np.eye(6, 3), (2, 1, 1)), [0, 1, 2],
                               [[Distribution('beta', {'a': 152, 'b': 8})] * 3] * 2)
    sampler = model_sampler(model)
    rng = np.random.default_rng(0)
    buffer = np.empty((6, 1000))
    kept = sampler.draw(rng, 1000)
    first = sampler.draw(rng, 1000, buffer)
    copy = first.copy()
    second = sampler.draw(rng, 1000, buffer)
    assert np.shares_memory(first, second) and not np.array_equal(copy, second)
    assert np.shares_memory(second, buffer) and not np.shares_memory(kept, second)


def test_models_the_bins_cannot_serve_use_their_own_sampler():
    nominal = np.tile(np.eye(6, 3), (2, 1, 1))
    skewed = column_multipliers(nominal, [0, 1, 2],
                                [[Distribution('lognorm', {'s': 0.5})] * 3] * 2)
    assert not skewed.log_concave and model_sampler(skewed) is None
    gauss = covariance_model(nominal, np.tile(np.eye(18) * 1e-4, (2, 1, 1)))
    assert model_sampler(gauss) is None


@pytest.mark.parametrize('family,params', LAWS[:2] + [LAWS[3], LAWS[9]])
def test_every_refused_draw_is_redrawn_until_kept_and_the_tails_follow_the_law(
        family, params, monkeypatch):
    """One proposal a round (many rounds): no draw left unfilled, each tail its own law."""
    import ccoc_ros.model.bin_sampler as bins_module
    monkeypatch.setattr(bins_module, 'TRIES', 1)
    law = _law(family, params)
    tab = BinTable.build(law)
    k, n = tab.bins, 40_000
    rng = np.random.default_rng(3)
    out = np.full(n, np.nan)
    side = np.where(np.arange(n) % 2 == 0, 0, k - 1)
    tab._refine(rng, out, side, np.arange(n))
    assert np.all(np.isfinite(out))
    low, high = out[side == 0], out[side == k - 1]
    assert np.all(low <= tab.knots[1]) and np.all(high >= tab.knots[k - 1])
    # the law conditioned on each outer bin (probability 1/K each), against an exact cdf
    assert stats.kstest(low, lambda x: law.cdf(x) * k).pvalue > 1e-4
    assert stats.kstest(high, lambda x: 1.0 - law.sf(x) * k).pvalue > 1e-4


@pytest.mark.parametrize('family,params', [LAWS[0], LAWS[3], LAWS[9], LAWS[10]])
def test_the_draws_outside_a_flat_share_follow_the_density_above_the_squeeze(family, params):
    """
    The rejection part of an inner bin draws f - floor there (with the flat part: f itself).

    Bins at the steep shoulder, at the mode and at both ends of the interior, against the exact
    cdf of ``f - floor`` on the bin (scipy's cdf, independent of the table).
    """
    law = _law(family, params)
    tab = BinTable.build(law)
    k, n = tab.bins, 20_000
    mode = int(np.argmax(tab.hat[1:k - 1])) + 1
    for j in sorted({1, k // 8, mode, k - 2}):
        out = np.full(n, np.nan)
        tab._refine(np.random.default_rng(j), out, np.full(n, j), np.arange(n))
        left, right = tab.knots[j], tab.knots[j + 1]
        assert len(np.unique(out)) == n
        assert np.all((out >= left) & (out <= right))
        mass = law.cdf(right) - law.cdf(left) - tab.floor[j] * (right - left)

        def cdf(x, j=j, left=left, mass=mass):
            return (law.cdf(x) - law.cdf(left) - tab.floor[j] * (x - left)) / mass
        assert stats.kstest(out, cdf).pvalue > 1e-4, (family, j)


def test_the_compiled_bulk_pass_is_the_numpy_arithmetic_to_the_bit():
    tab = BinTable.build(stats.beta(152, 8))
    u = np.random.default_rng(0).random(50_000)
    u[:3] = [0.0, np.nextafter(1.0, 0.0), 0.5]       # the first and last bins, a knot
    outs, refused = [np.full(u.size, np.nan) for _ in range(2)], []
    for fill, out in zip((flat_fill, flat_fill_numpy), outs):
        where = np.empty(u.size, dtype=np.int64)
        refused.append(where[:fill(u, tab.flat, out, where)])
    assert np.array_equal(refused[0], refused[1]) and refused[0][:2].tolist() == [0, 1]
    kept = np.setdiff1d(np.arange(u.size), refused[0])
    assert np.array_equal(outs[0][kept], outs[1][kept])
    assert 0 < refused[0].size < 0.003 * u.size      # the outer bins and ~0.14 % of the rest


def test_the_fused_pass_draws_numpys_sfc64_stream_to_the_bit():
    """sfc64_flat_fill's uniforms are Generator(SFC64).random's, and it leaves the same state."""
    tab = BinTable.build(stats.beta(152, 8))
    for seed, size in ((0, 1), (1, 7), (2, 50_003)):
        ours = np.random.Generator(np.random.SFC64(seed))
        numpys = np.random.Generator(np.random.SFC64(seed))
        numpys.random(3)
        ours.random(3)                       # any earlier use of the stream
        state = ours.bit_generator.state['state']['state'].copy()
        out, where, chosen = np.full(size, np.nan), np.empty(size, np.int64), np.empty(size)
        count = sfc64_flat_fill(state, tab.flat, out, where, chosen)
        u = numpys.random(size)
        out2, where2 = np.full(size, np.nan), np.empty(size, np.int64)
        assert count == flat_fill(u, tab.flat, out2, where2)
        assert np.array_equal(where[:count], where2[:count])
        assert np.array_equal(chosen[:count], u[where[:count]])
        assert np.array_equal(out, out2, equal_nan=True)
        assert np.array_equal(state, numpys.bit_generator.state['state']['state'])


def test_a_sampler_draws_the_same_values_fused_or_not(monkeypatch):
    """The SFC64 path (fused) and any other generator's (uniforms first) give the same draws."""
    import ccoc_ros.model.bin_sampler as bins_module
    laws = tuple(tuple(stats.beta(152, 8) for _ in range(3)) for _ in range(4))
    sampler = ModelSampler(laws, np.full((4, 3), 152 / 160))
    fused = sampler.draw(np.random.Generator(np.random.SFC64(9)), 30_000).copy()
    after = []

    class Plain(np.random.SFC64):
        """An SFC64 that is not numpy's own type: fill takes the uniforms-first path."""

    for gen in (np.random.Generator(np.random.SFC64(9)), np.random.Generator(Plain(9))):
        if isinstance(gen.bit_generator, Plain):
            plain = sampler.draw(gen, 30_000).copy()
        else:
            sampler.draw(gen, 30_000)
        after.append(gen.random(5))
    assert np.array_equal(fused, plain)
    assert np.array_equal(after[0], after[1])       # the stream goes on alike
    monkeypatch.setattr(bins_module, '_kernels', lambda: None)
    assert np.array_equal(sampler.draw(np.random.Generator(np.random.SFC64(9)), 30_000), fused)


@pytest.mark.parametrize('family,params', LAWS)
def test_the_chord_decisions_are_the_density_test_itself(family, params):
    """On random proposals of every kind of bin, _decide says what level <= log f(x) says."""
    law = _law(family, params)
    tab = BinTable.build(law)
    k, rng = tab.bins, np.random.default_rng(11)
    bins = np.concatenate([rng.integers(1, k - 1, 50_000), np.full(2_000, 0),
                           np.full(2_000, k - 1)])
    x, log_hat = tab._propose(rng, bins)
    log_f = law.logpdf(x)
    # levels spread around log f: most far from it (decided by the chords), some within 1e-6
    level = log_f + np.concatenate([rng.normal(0.0, 0.05, bins.size // 2),
                                    rng.normal(0.0, 1e-6, bins.size - bins.size // 2)])
    assert np.array_equal(tab._decide(bins, x, level), level <= log_f)
