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


"""The docs build with warnings as errors, and the architecture page is the layer table."""

from pathlib import Path
import subprocess
import sys

from ccoc_ros.tools.layers import LAYERS
import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_the_docs_build_without_a_warning(tmp_path):
    pytest.importorskip('myst_parser')
    res = subprocess.run([sys.executable, '-m', 'sphinx', '-W', '--keep-going', '-b', 'html',
                          '-q', str(ROOT / 'doc'), str(tmp_path / 'html')],
                         capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
    page = (tmp_path / 'html' / 'architecture.html').read_text()
    for unit in LAYERS:
        assert f'<code class="docutils literal notranslate"><span class="pre">{unit}</span>' \
            in page, unit
    api = (tmp_path / 'html' / 'api.html').read_text()
    for name in ('solve_sampled', 'clopper_pearson_upper', 'PlannerConfig', 'make_step'):
        assert name in api, name


def test_the_readme_fits_on_a_page():
    lines = (ROOT / 'README.md').read_text().splitlines()
    assert len(lines) <= 250, len(lines)
