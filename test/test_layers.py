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
The package's layers (:data:`ccoc_ros.tools.layers.LAYERS`), read from the source and imported.

The static half reads every module's imports and checks them against the table. The runtime half
imports each module of a layer in a fresh interpreter and looks at ``sys.modules``: an import
hidden behind any indirection (a helper, ``importlib``, another module's top level) still shows
there.
"""

from concurrent.futures import ThreadPoolExecutor
import json
import os
from pathlib import Path
import subprocess
import sys

from ccoc_ros.tools import layers
import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / 'ccoc_ros'
SOURCES = sorted(str(p.relative_to(ROOT)) for p in PKG.rglob('*.py'))
MODULES = sorted(layers.module_name(p, PKG) for p in PKG.rglob('*.py'))

# What importing a module of a unit must not load: its layer's third-party groups that are
# 'never' or 'only inside functions' (rclpy stands for the ROS group).
SENTINELS = {'ros': ('rclpy',), 'mcap': ('mcap',), 'matplotlib': ('matplotlib',),
             'convex': ('cvxpy', 'clarabel'), 'dask': ('distributed',), 'basilisk': ('Basilisk',)}


def _absent(module):
    layer = layers.LAYERS[layers.unit_of(module)]
    return sorted(name for group, mode in layer.external.items()
                  if mode in (layers.NEVER, layers.DEFERRED) for name in SENTINELS[group])


RUNTIME = [m for m in MODULES if _absent(m)]

# Cases that fail because of a file a change does not own: module/file -> what to fix.
XFAIL_STATIC: dict[str, str] = {}
XFAIL_RUNTIME: dict[str, str] = {}


def _cases(names, xfails):
    return [pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=xfails[n]))
            if n in xfails else n for n in names]


def test_the_table_says_what_the_layers_are():
    order = sorted(layers.LAYERS, key=lambda u: layers.LAYERS[u].rank)
    assert order == ['foundation', 'bounds', 'model', 'solvers', 'analysis', 'plants',
                     'solvers.paper', 'solvers.proofs', 'solvers.joint', 'solvers.sampled',
                     'solvers.front', 'closed_loop', 'logs', 'campaign', 'ros', 'tools']
    # the solvers' rooms: the shared modules below every room, the front door above them all
    assert layers.unit_of('ccoc_ros.solvers.result') == 'solvers'
    assert layers.unit_of('ccoc_ros.solvers.compiled') == 'solvers.front'
    assert layers.unit_of('ccoc_ros.solvers.proofs.prove') == 'solvers.proofs'
    assert 'solvers.joint' not in layers.LAYERS['solvers.proofs'].imports
    assert 'solvers.proofs' not in layers.LAYERS['solvers.joint'].imports
    for unit, layer in layers.LAYERS.items():
        for target in layer.imports:                  # never an edge upward
            assert layers.LAYERS[target].rank < layer.rank, (unit, target)
    assert 'solvers' not in layers.LAYERS['analysis'].imports
    assert 'analysis' not in layers.LAYERS['solvers'].imports
    assert set(layers.LAYERS['logs'].imports) == {'foundation'}
    assert layers.LAYERS['tools'].imports['ros'] == layers.DEFERRED
    for unit in (*layers.CORE, 'plants'):
        assert set(_absent(f'ccoc_ros.{unit}')) >= {'Basilisk', 'distributed', 'matplotlib',
                                                    'mcap', 'rclpy'}
    assert _absent('ccoc_ros.bounds') == ['Basilisk', 'clarabel', 'cvxpy', 'distributed',
                                          'matplotlib', 'mcap', 'rclpy']
    assert _absent('ccoc_ros.logs.reader') == ['Basilisk', 'distributed', 'matplotlib', 'rclpy']
    assert _absent('ccoc_ros.campaign.runner') == ['Basilisk', 'matplotlib', 'mcap', 'rclpy']
    assert _absent('ccoc_ros.tools.cli') == ['Basilisk', 'distributed', 'rclpy']


@pytest.fixture(scope='module')
def scanned():
    """Every import of the package, read once for the module's tests."""
    return layers.scan(PKG)


@pytest.mark.parametrize('source', _cases(SOURCES, XFAIL_STATIC))
def test_imports_follow_the_layer_table(source, scanned):
    found = [i for i in scanned if str(i.path) == source]
    assert [str(v) for v in layers.check(found)] == []


def test_every_module_is_in_a_layer():
    assert [m for m in MODULES if layers.unit_of(m) is None] == []


def test_lazy_exports_count_as_imports_of_their_module():
    found = {(i.module, i.target, i.deferred) for i in layers.scan(PKG)}
    assert ('ccoc_ros.tools.cli', 'ccoc_ros.solvers.api', True) in found
    assert ('ccoc_ros.tools.cli', 'ccoc_ros.analysis.montecarlo', True) in found


def _write(root, files):
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def test_the_check_catches_each_kind_of_bad_import(tmp_path):
    root = tmp_path / 'ccoc_ros'
    _write(root, {
        '__init__.py': "_EXPORTS = {'solve': 'ccoc_ros.solvers.api'}\n",
        'errors.py': '',
        'bounds/__init__.py': 'from ccoc_ros.solvers import api\n',            # upward
        'bounds/b.py': 'import cvxpy\n',                                       # external
        'analysis/a.py': 'def f():\n    from ccoc_ros.solvers import result\n',  # sideways
        'logs/w.py': 'from ..model import problem\nimport rclpy\n',            # forbidden x2
        'logs/ok.py': 'def f():\n    import rclpy.serialization\n',
        'tools/t.py': 'from ccoc_ros.ros import sim_node\n'                    # deferred-only
                      'from typing import TYPE_CHECKING\n'
                      'if TYPE_CHECKING:\n    from ccoc_ros.ros import common\n',
        'model/m.py': 'import sys\nfrom .problem import x\nfrom . import problem\n',
        'extra.py': 'import ccoc_ros.errors\n',                                # unknown
    })
    got = sorted((str(v.imp.path), v.imp.line, v.kind) for v in layers.check(layers.scan(root)))
    assert got == [('ccoc_ros/analysis/a.py', 2, 'sideways'),
                   ('ccoc_ros/bounds/__init__.py', 1, 'upward'),
                   ('ccoc_ros/bounds/b.py', 1, 'external'),
                   ('ccoc_ros/extra.py', 1, 'unknown'),
                   ('ccoc_ros/logs/w.py', 1, 'forbidden'),
                   ('ccoc_ros/logs/w.py', 2, 'external'),
                   ('ccoc_ros/tools/t.py', 1, 'deferred-only')]


def test_the_check_catches_a_circle_within_a_unit(tmp_path):
    root = tmp_path / 'ccoc_ros'
    _write(root, {
        'errors.py': '',
        'solvers/front.py': 'from ccoc_ros.solvers.piece import run\n',
        'solvers/piece.py': 'from typing import TYPE_CHECKING\n'
                            'from ccoc_ros.solvers.base import Data\n'
                            'if TYPE_CHECKING:\n    from ccoc_ros.solvers.front import Front\n',
        'solvers/base.py': 'import numpy\n',
        'model/a.py': 'def f():\n    from ccoc_ros.model.b import g\n',        # deferred
        'model/b.py': 'from ccoc_ros.model.c import x\n',
        'model/c.py': 'from ccoc_ros.model.a import y\n',
        'bounds/one.py': 'from ccoc_ros.bounds.two import z\n',                 # one way
        'bounds/two.py': 'from ccoc_ros.errors import E\n',
    })
    got = [(str(v.imp.path), v.imp.line, v.kind, v.message.split(':')[0])
           for v in layers.circles(layers.scan(root))]
    assert got == [
        ('ccoc_ros/model/a.py', 2, 'circle',
         'ccoc_ros.model.a -> ccoc_ros.model.b -> ccoc_ros.model.c -> ccoc_ros.model.a'),
        ('ccoc_ros/solvers/front.py', 1, 'circle',
         'ccoc_ros.solvers.front -> ccoc_ros.solvers.piece -> ccoc_ros.solvers.front')]
    assert layers.check(layers.scan(root)) == []       # the table alone does not see them


@pytest.mark.parametrize('unit', sorted(layers.LAYERS))
def test_no_import_circle_within_a_unit(unit, scanned):
    assert [str(v) for v in layers.circles(scanned)
            if layers.unit_of(v.imp.module) == unit] == []


def test_ros_service_and_lifecycle_packages_are_ros(tmp_path):
    for name in ('std_srvs.srv', 'lifecycle_msgs.srv', 'lifecycle_msgs.msg', 'rclpy.lifecycle',
                 'diagnostic_msgs.msg', 'rcl_interfaces.msg'):
        assert layers.group_of(name) == 'ros', name
    assert layers.group_of('yaml') is None and layers.group_of('srvs') is None
    # Below the ros layer they are refused; in it, allowed.
    root = tmp_path / 'ccoc_ros'
    _write(root, {
        'errors.py': '',
        'model/m.py': 'from std_srvs.srv import Trigger\n',
        'campaign/c.py': 'from lifecycle_msgs.msg import Transition\n',
        'logs/w.py': 'from std_srvs.srv import Trigger\n',
        'ros/n.py': 'from std_srvs.srv import Trigger\nfrom lifecycle_msgs.srv import GetState\n',
    })
    got = sorted((str(v.imp.path), v.kind, v.message.split(';')[0])
                 for v in layers.check(layers.scan(root)))
    assert got == [
        ('ccoc_ros/campaign/c.py', 'external',
         'campaign imports lifecycle_msgs.msg (ros) at module level'),
        ('ccoc_ros/logs/w.py', 'external', 'logs imports std_srvs.srv (ros) at module level'),
        ('ccoc_ros/model/m.py', 'external', 'model imports std_srvs.srv (ros) at module level')]


def test_the_command_prints_the_graph_and_fails_on_a_violation():
    res = subprocess.run([sys.executable, '-m', 'ccoc_ros.tools.layers'], capture_output=True,
                         text=True, timeout=60, cwd=ROOT)
    assert res.stdout.startswith('Import graph of ccoc_ros')
    for unit in layers.LAYERS:
        assert f': {unit} ' in res.stdout
    assert f'{"tools":15} -> ' in res.stdout and 'ros (deferred)' in res.stdout
    violations = layers.check(layers.scan()) + layers.circles(layers.scan())
    assert res.returncode == (1 if violations else 0), res.stdout + res.stderr
    assert f'{len(violations)} import(s) against the layer table' in res.stdout


# --- runtime: import in a fresh interpreter, look at sys.modules -----------------------------

_PROBE = ('import importlib, json, sys; [importlib.import_module(m) for m in sys.argv[1:]]; '
          'print(json.dumps(sorted(sys.modules)))')


def _loaded(*modules):
    """Top-level names in ``sys.modules`` after importing ``modules`` in a fresh interpreter."""
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT), env.get('PYTHONPATH', '')]).rstrip(os.pathsep)
    res = subprocess.run([sys.executable, '-c', _PROBE, *modules], capture_output=True,
                         text=True, timeout=120, cwd=ROOT, env=env)
    assert res.returncode == 0, res.stderr
    return {m.split('.')[0] for m in json.loads(res.stdout.splitlines()[-1])}


def _probe_group(modules):
    """
    Import a group that shares one forbidden set together; alone only if the group fails.

    What one module loads is a subset of what the group loads, so a group that loads nothing
    forbidden clears every member; a group that does is probed module by module, to name it.
    """
    together = _loaded(*modules)
    if not set(_absent(modules[0])) & together:
        return {m: together for m in modules}
    return {m: _loaded(m) for m in modules}


@pytest.fixture(scope='module')
def loaded():
    """Top-level names in ``sys.modules`` after importing each module's forbidden-set group."""
    groups: dict[tuple[str, ...], list[str]] = {}
    for module in RUNTIME:
        groups.setdefault(tuple(_absent(module)), []).append(module)
    result = {}
    with ThreadPoolExecutor(max_workers=2) as pool:
        for found in pool.map(_probe_group, groups.values()):
            result.update(found)
    return result


@pytest.mark.parametrize('module', _cases(RUNTIME, XFAIL_RUNTIME))
def test_importing_a_module_loads_nothing_its_layer_forbids(module, loaded):
    assert sorted(set(_absent(module)) & loaded[module]) == []


def test_the_nodes_start_without_what_they_do_not_use():
    """The planner loads no cvxpy (only a program written in it does), the simulator no numba."""
    assert 'cvxpy' not in _loaded('ccoc_ros.ros.planner_node')
    assert not {'cvxpy', 'numba'} & _loaded('ccoc_ros.ros.sim_node')


def test_the_probe_sees_what_an_import_loads_and_names_the_module_of_a_failing_group():
    found = _probe_group(['ccoc_ros.errors', 'ccoc_ros.solvers.ustep'])
    assert {'ccoc_ros', 'numpy', 'scipy', 'clarabel'} <= found['ccoc_ros.solvers.ustep']
    assert 'clarabel' not in found['ccoc_ros.errors']
