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

"""ament_python / pip build script of ccoc_ros (one file for colcon and pip users)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'ccoc_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/scenarios', glob('config/scenarios/*.yaml')),
        ('share/' + package_name + '/config/campaigns', glob('config/campaigns/*.yaml')),
    ],
    install_requires=['setuptools', 'numpy', 'scipy', 'cvxpy', 'clarabel', 'PyYAML', 'diptest',
                      'matplotlib', 'mcap', 'numba', 'threadpoolctl', 'dask', 'distributed',
                      'pyarrow', 'tqdm'],
    zip_safe=True,
    maintainer='ccoc_ros developers',
    maintainer_email='ccoc-ros@users.noreply.github.com',
    description='Chance-constrained control with a random control matrix (VP-ACS), ROS 2 nodes',
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [
            'ccoc = ccoc_ros.tools.cli:main',
            'planner_node = ccoc_ros.ros.planner_node:main',
            'sim_node = ccoc_ros.ros.sim_node:main',
            'replay = ccoc_ros.ros.replay:main',
        ],
    },
)
