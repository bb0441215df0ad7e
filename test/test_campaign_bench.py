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
Campaign throughput benchmark (:mod:`ccoc_ros.campaign.bench`): its figures hold together.

A small seeded version runs in the suite; the figures themselves come from
``ccoc bench --only campaign`` (medians after warm-up), not from timed assertions.
"""

import math
import subprocess
import sys

from ccoc_ros.campaign.bench import campaign_throughput, format_throughput
from ccoc_ros.campaign.chunks import Chunk, context_of, run_chunk
from ccoc_ros.campaign.config import load_campaign
import pytest


def test_throughput_figures_of_one_process_and_one_worker():
    result = campaign_throughput('paper_beta_dispersed', episodes=60, workers=(1,), repeats=2,
                                 end_to_end=False)
    assert (result['campaign'], result['chunks'], result['chunk_size']) == (
        'paper_beta_dispersed', 2, 50)
    base, [one] = result['in_process'], result['workers']
    for rate in (base, one):
        assert rate['episodes'] == 60 and rate['repeats'] == 2
        assert 0 < rate['min_eps'] <= rate['median_eps'] <= rate['max_eps'] < math.inf
        assert rate['median_s'] == pytest.approx(60 / rate['median_eps'], rel=0.5)
    assert one['workers'] == 1
    assert one['speedup'] == pytest.approx(one['median_eps'] / base['median_eps'])
    assert 'end_to_end' not in result
    text = format_throughput(result).splitlines()
    assert text[0].startswith('Campaign throughput, paper_beta_dispersed: 60 episodes in 2 '
                              'chunks of 50')
    assert [line.split()[0] for line in text[2:4]] == ['in', '1']
    assert len(text) == 4


@pytest.mark.parametrize('args, message', [
    (['--only', 'nothing'], "argument --only: invalid choice: 'nothing'"),
    (['--only', 'campaign', '--campaign-episodes', '0'], 'argument --campaign-episodes'),
    (['--only', 'campaign', '--campaign', 'no_such_campaign'], 'no_such_campaign'),
])
def test_bench_command_line_refuses_bad_arguments_in_one_line(args, message):
    run = subprocess.run([sys.executable, '-m', 'ccoc_ros.tools.cli', 'bench', *args],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert message in lines[-1] and 'Traceback' not in run.stderr


def test_bench_one_chunk_in_process(benchmark):
    campaign = load_campaign('paper_beta_dispersed', episodes=10)
    context = context_of(campaign)
    run_chunk(context, Chunk(0, 0, 0, 1))       # warm-up: the planner compiled and cached
    result = benchmark(run_chunk, context, Chunk(0, 0, 0, 10))
    assert result.episodes.num_rows == 10


def test_comparison_figures_of_sampled_against_vp_on_the_same_episodes():
    """A small seeded version of ``ccoc bench --only compare`` (issue 24's campaign figure)."""
    from ccoc_ros.campaign.bench import campaign_comparison, format_comparison
    result = campaign_comparison('paper_beta_sampled_vs_vp', episodes=6, workers=1)
    assert (result['campaign'], result['episodes'], result['workers']) == (
        'paper_beta_sampled_vs_vp', 6, 1)
    vp, sampled = result['cells']
    assert (vp['label'], sampled['label']) == ('method=vp', 'method=sampled')
    assert vp['fuel_vs_first'] == 0.0 and vp['cheaper_share'] == 1.0
    assert vp['worst_vs_first'] == 0.0
    for cell in (vp, sampled):
        assert 0.0 <= cell['ci_low'] <= cell['satisfaction'] <= cell['ci_high'] <= 1.0
        assert cell['target'] == pytest.approx(0.85) and cell['fallback_steps'] == 0
    # the sampled plans spend the budget: cheaper on every one of these six episodes
    assert sampled['mean_cost'] < vp['mean_cost'] and sampled['fuel_vs_first'] < 0.0
    assert sampled['cheaper_share'] == 1.0 and sampled['worst_vs_first'] < 0.0
    text = format_comparison(result).splitlines()
    assert text[0].startswith('Campaign comparison, paper_beta_sampled_vs_vp: 6 episodes per '
                              'cell')
    assert [line.split()[0] for line in text[2:]] == ['method=vp', 'method=sampled']
