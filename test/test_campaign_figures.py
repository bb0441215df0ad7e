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

"""Campaign figures (:mod:`ccoc_ros.campaign.figures`): cell colours, the deadline figure."""

from ccoc_ros.campaign.chunks import context_of, plan_chunks, run_chunk
from ccoc_ros.campaign.config import load_campaign
from ccoc_ros.campaign.figures import cell_colours, render, VIOLATION
from ccoc_ros.campaign.summary import summarize
from matplotlib.colors import to_hex
import pyarrow as pa
from support.campaigns import write_campaign


def test_no_cell_is_drawn_in_the_violation_colour():
    colours = cell_colours(12)
    assert len(colours) == 12 and to_hex(VIOLATION) not in colours
    assert len(set(colours[:9])) == 9          # the cycle less red, then it repeats
    assert colours[9] == colours[0]


def test_the_deadline_figure_draws_every_cell_against_its_deadline(tmp_path):
    campaign = load_campaign(write_campaign(tmp_path, episodes=1, chunk_size=1,
                                            sweep={'solve_deadline': [1e-6, 3600.0]}))
    context = context_of(campaign)
    results = [run_chunk(context, chunk) for chunk in plan_chunks(campaign)]
    episodes = pa.concat_tables([r.episodes for r in results])
    timings = pa.concat_tables([r.timings for r in results])
    summary = summarize(campaign, episodes, timings, runs=[], chunks=2, chunks_resumed=0)
    figures = render(campaign, episodes, timings, summary)
    png = figures['deadline.png']
    assert png[:8] == b'\x89PNG\r\n\x1a\n' and len(png) > 12 * 1024
    # Without any deadline the figure is still drawn (the solve times alone).
    free = timings.set_column(timings.schema.get_field_index('solve_deadline_ms'),
                              'solve_deadline_ms', pa.nulls(timings.num_rows, pa.float64()))
    assert render(campaign, episodes, free, summary)['deadline.png'][:4] == b'\x89PNG'
