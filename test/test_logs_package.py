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

"""ccoc_ros.logs: lazy public names, and its import layering (no rclpy, no matplotlib)."""

import ast
import os
from pathlib import Path
import subprocess
import sys

import ccoc_ros.logs
import pytest

ROOT = Path(__file__).resolve().parents[1]
LOGS = ROOT / 'ccoc_ros' / 'logs'
MODULES = sorted(p.stem for p in LOGS.glob('*.py') if p.stem != '__init__')
# Allowed only inside functions (and under ``if TYPE_CHECKING``).
DEFERRED = ('rclpy', 'rosidl_runtime_py', 'rosidl_parser', 'std_msgs', 'geometry_msgs',
            'nav_msgs', 'diagnostic_msgs', 'rosgraph_msgs', 'builtin_interfaces')


def _loaded_after(code):
    probe = (f'import sys; {code}; '
             "print(' '.join(sorted(m for m in sys.modules if m.split('.')[0] in "
             f"{DEFERRED + ('matplotlib',)!r} or m.startswith('ccoc_ros.logs.'))))")
    return subprocess.run([sys.executable, '-c', probe], cwd=ROOT, capture_output=True,
                          text=True, env={**os.environ, 'PYTHONPATH': str(ROOT)},
                          check=True).stdout.split()


def test_importing_the_package_loads_no_submodule():
    assert _loaded_after('import ccoc_ros.logs') == []


def test_no_logs_module_loads_rclpy_or_matplotlib():
    loaded = _loaded_after('; '.join(f'import ccoc_ros.logs.{m}' for m in MODULES))
    assert [m for m in loaded if not m.startswith('ccoc_ros.logs.')] == []
    assert sorted(m.rsplit('.', 1)[-1] for m in loaded) == MODULES


@pytest.mark.parametrize('module', MODULES)
def test_ros_imports_are_inside_functions(module):
    tree = ast.parse((LOGS / f'{module}.py').read_text())
    for node in tree.body:                                   # module level only
        if isinstance(node, ast.If):                         # if TYPE_CHECKING: ...
            continue
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module]
        for name in names:
            assert name.split('.')[0] not in DEFERRED + ('matplotlib',), f'{module}: {name}'


def test_public_names_resolve_lazily():
    from ccoc_ros.errors import CcocError
    assert set(ccoc_ros.logs.__all__) <= set(dir(ccoc_ros.logs))
    for name in ccoc_ros.logs.__all__:
        assert getattr(ccoc_ros.logs, name) is not None, name
    assert issubclass(ccoc_ros.logs.ReaderError, CcocError)
    assert issubclass(ccoc_ros.logs.WriterError, CcocError)
    from ccoc_ros.logs.reader import read_messages
    assert ccoc_ros.logs.read_messages is read_messages
    with pytest.raises(AttributeError, match='no attribute'):
        ccoc_ros.logs.BagReader
