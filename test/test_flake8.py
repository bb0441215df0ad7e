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

from pathlib import Path
import subprocess
import sys

import pytest

pytest.importorskip('ament_flake8.main', reason='ament_flake8 is not installed')
ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    # In a fresh interpreter: flake8 forks a process pool, and forking a test process that
    # other tests left with threads (DDS, dask) can crash the children.
    code = 'import sys; from ament_flake8.main import main; sys.exit(main(sys.argv[1:]))'
    run = subprocess.run(
        [sys.executable, '-c', code, str(ROOT / 'ccoc_ros'), str(ROOT / 'test'),
         str(ROOT / 'setup.py')],
        capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert run.returncode == 0, f'code style errors / warnings:\n{run.stdout}{run.stderr}'
