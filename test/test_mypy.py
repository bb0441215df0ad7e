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
mypy finds no error in the package (configuration: ``[mypy]`` in setup.cfg).

One run over the whole package; the errors are then reported per layer unit, so a unit that is
clean stays clean while another is being fixed.
"""

import os
from pathlib import Path
import re
import sys

from ccoc_ros.tools import layers
import pytest

mypy_api = pytest.importorskip('mypy.api', reason='mypy is not installed')
ROOT = Path(__file__).resolve().parents[1]
_ERROR = re.compile(r'^(?P<path>[^:\s]+\.py):\d+(:\d+)?: error: ')

# Units with errors in files this change did not own (see each reason); strict=False so the
# test turns green, not red, as soon as they are fixed.
_OPEN: dict[str, str] = {}   # unit -> why it is not clean yet (none today)


def _cache_dir(tmp_path_factory) -> Path:
    """
    Keep mypy's cache across runs and clones (40 s cold, 1 s warm): the user's cache folder.

    mypy re-checks every file whose content changed and what depends on it, so a cache left by
    another checkout costs time, never a wrong result. ``CCOC_MYPY_CACHE`` moves it; where the
    folder cannot be written (a read-only home), a fresh temporary one.
    """
    base = os.environ.get('CCOC_MYPY_CACHE') or str(
        Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache') / 'ccoc_ros' /
        f'mypy-py{sys.version_info[0]}{sys.version_info[1]}')
    try:
        Path(base).mkdir(parents=True, exist_ok=True)
        probe = Path(base) / f'.probe-{os.getpid()}'
        probe.write_text('')
        probe.unlink()
        return Path(base)
    except OSError:
        return tmp_path_factory.mktemp('mypy_cache')


@pytest.fixture(scope='module')
def errors(tmp_path_factory):
    """Run mypy once; its error lines by layer unit."""
    cache = _cache_dir(tmp_path_factory)
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(ROOT)
        stdout, stderr, status = mypy_api.run(
            ['--config-file', str(ROOT / 'setup.cfg'), '--cache-dir', str(cache), 'ccoc_ros'])
    assert status in (0, 1), f'mypy did not run (exit {status}):\n{stdout}{stderr}'
    by_unit: dict = {}
    for line in stdout.splitlines():
        match = _ERROR.match(line)
        if match:
            module = layers.module_name(ROOT / match['path'], ROOT / 'ccoc_ros')
            by_unit.setdefault(layers.unit_of(module), []).append(line)
    assert status == 0 or by_unit, stdout
    return by_unit


@pytest.mark.parametrize('unit', [
    pytest.param(u, marks=pytest.mark.xfail(strict=False, reason=_OPEN[u])) if u in _OPEN else u
    for u in layers.LAYERS])
def test_mypy_finds_no_error(unit, errors):
    assert errors.get(unit, []) == []


def test_every_error_belongs_to_a_unit(errors):
    assert errors.get(None, []) == []
