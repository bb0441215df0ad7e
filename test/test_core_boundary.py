"""The numerical core imports no ROS package (nodes are thin adapters around it)."""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / 'ccoc_ros'
CORE = ['acs', 'allocation', 'api', 'bench', 'bounds', 'cli', 'dynamics', 'errors', 'moments',
        'montecarlo', 'paper', 'problem', 'random_model', 'result', 'scenario',
        'scenario_approach', 'ustep', 'validation']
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
