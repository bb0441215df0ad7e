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

"""The numerical core imports no ROS package (nodes are thin adapters around it)."""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / 'ccoc_ros'
CORE = sorted(str(p.relative_to(PKG).with_suffix(''))
              for sub in ('model', 'bounds', 'solvers', 'analysis', 'closed_loop')
              for p in (PKG / sub).glob('*.py')) + ['errors', 'validation', '__init__']


ROS = ('rclpy', 'rosidl', 'rosbag2', 'std_msgs', 'geometry_msgs', 'nav_msgs', 'diagnostic_msgs',
       'visualization_msgs', 'rosgraph_msgs', 'builtin_interfaces', 'launch')


@pytest.mark.parametrize('module', CORE)
def test_core_module_has_no_ros_import(module):
    tree = ast.parse((PKG / f'{module}.py').read_text())
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module]
        for name in names:
            assert not name.split('.')[0] in ROS, f'{module} imports {name}'
