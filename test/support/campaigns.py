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


"""The small seeded campaign of the campaign tests, its reference table, the CLI, a free port."""

from pathlib import Path
import socket
import subprocess
import sys

from ccoc_ros.campaign.chunks import context_of, plan_chunks, run_chunk
import pyarrow as pa
import yaml

ROOT = Path(__file__).resolve().parents[2]
SMALL = {'scenario': 'paper_beta', 'episodes': 12, 'seed': 5, 'chunk_size': 3,
         'dispersion': {'initial_state': {'distribution': 'uniform',
                                          'half_width': [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3]}},
         'planner': {'method': 'vp', 'allocation': 'joint', 'risk_mode': 'carry'},
         'sweep': {'alpha': [0.1, 0.15]}}


def write_campaign(folder, **changes):
    """Write the small campaign (with changes) to ``folder/small.yaml``; return its path."""
    path = Path(folder) / 'small.yaml'
    path.write_text(yaml.safe_dump({**SMALL, **changes}, sort_keys=False))
    return path


def reference_table(campaign):
    """Fly every chunk in this process, last chunk first: the table any run must give."""
    context = context_of(campaign)
    parts = [run_chunk(context, chunk).episodes for chunk in reversed(plan_chunks(campaign))]
    return pa.concat_tables(parts).sort_by([('cell', 'ascending'), ('episode', 'ascending')])


def free_port():
    """Return a TCP port on loopback nobody listens on (now)."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def cli(*args, timeout=300, **kw):
    """Run ``ccoc`` in a fresh interpreter."""
    return subprocess.run([sys.executable, '-m', 'ccoc_ros.tools.cli', *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, **kw)
