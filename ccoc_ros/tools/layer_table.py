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
The package's layer table: the units, their ranks, and what each may import and load.

Data only; :mod:`ccoc_ros.tools.layers` checks the source against it, and the docs'
architecture page is rendered from it (:func:`ccoc_ros.tools.layers.layer_table`).
"""

from __future__ import annotations

from typing import NamedTuple

PACKAGE = 'ccoc_ros'

# The foundation: top-level modules every layer may import.
FOUNDATION = ('errors', 'validation', 'yaml_reader', 'lazy', 'atomic_file', '__init__')

# Third-party groups a layer may be kept from, by the top-level names that make them up.
# 'ros' is rclpy with the rest of the ROS client and message packages (see :func:`group_of`).
GROUPS: dict[str, tuple[str, ...]] = {
    'ros': ('rclpy',),
    'mcap': ('mcap', 'mcap_ros2'),
    'matplotlib': ('matplotlib',),
    'convex': ('cvxpy', 'clarabel'),
    'dask': ('dask', 'distributed'),
    'basilisk': ('Basilisk',),
}

# Mode of an allowed import.
ANYWHERE = 'anywhere'
DEFERRED = 'deferred'      # only inside a function
NEVER = 'never'


class Layer(NamedTuple):
    """
    One row of :data:`LAYERS`.

    Attributes
    ----------
    rank : int
        Height of the layer (0 is the bottom); subpackages of one rank are siblings.
    imports : dict
        Unit -> :data:`ANYWHERE` or :data:`DEFERRED`: the other units it may import.
    external : dict
        Third-party group (:data:`GROUPS`) -> :data:`DEFERRED` or :data:`NEVER`; groups
        not named are free.

    """

    rank: int
    imports: dict[str, str]
    external: dict[str, str]


_A, _D, _N = ANYWHERE, DEFERRED, NEVER
_NO_ROS_MCAP_PLOTS = {'ros': _N, 'mcap': _N, 'matplotlib': _N, 'dask': _N, 'basilisk': _N}

# The solvers' rooms: a unit of their own each (``solvers.<room>``); the front door's two
# modules at the top level of ``solvers/`` are the unit ``solvers.front``, the rest of the top
# level (results, compiled parts, U-step, certificates) the unit ``solvers``.
SOLVER_ROOMS = ('paper', 'proofs', 'joint', 'sampled')
FRONT = ('api', 'compiled')
# What the layers above the solvers may import of them: every room.
_SOLVERS = dict.fromkeys(('solvers', 'solvers.paper', 'solvers.proofs', 'solvers.joint',
                          'solvers.sampled', 'solvers.front'), ANYWHERE)

# THE table of the package's layers, bottom to top: rank, the other units a unit may import
# (A: anywhere, D: only inside functions) and the third-party groups it may not load (N: never,
# D: only inside functions). A unit may always import itself; nothing else is allowed.
LAYERS: dict[str, Layer] = {
    'foundation': Layer(0, {}, {**_NO_ROS_MCAP_PLOTS, 'convex': _N}),
    'bounds': Layer(1, {'foundation': _A}, {**_NO_ROS_MCAP_PLOTS, 'convex': _N}),
    'model': Layer(2, {'foundation': _A, 'bounds': _A}, _NO_ROS_MCAP_PLOTS),
    # the solvers' rooms, by role (see SOLVER_ROOMS): what every method shares, then the
    # paper's methods and the proofs, the default joint solve, sample certification, and the
    # front door that compiles a problem and dispatches a solve to the room of its method
    'solvers': Layer(3, {'foundation': _A, 'bounds': _A, 'model': _A}, _NO_ROS_MCAP_PLOTS),
    'analysis': Layer(3, {'foundation': _A, 'bounds': _A, 'model': _A}, _NO_ROS_MCAP_PLOTS),
    # the simulator's plants: Basilisk (which loads matplotlib) only inside the functions
    # that build its plant
    'plants': Layer(3, {'foundation': _A, 'model': _A},
                    {**_NO_ROS_MCAP_PLOTS, 'matplotlib': _D, 'basilisk': _D}),
    'solvers.paper': Layer(4, {'foundation': _A, 'bounds': _A, 'model': _A, 'solvers': _A},
                           _NO_ROS_MCAP_PLOTS),
    'solvers.proofs': Layer(4, {'foundation': _A, 'bounds': _A, 'model': _A, 'solvers': _A},
                            _NO_ROS_MCAP_PLOTS),
    'solvers.joint': Layer(5, {'foundation': _A, 'bounds': _A, 'model': _A, 'solvers': _A,
                               'solvers.paper': _A}, _NO_ROS_MCAP_PLOTS),
    'solvers.sampled': Layer(6, {'foundation': _A, 'bounds': _A, 'model': _A, 'solvers': _A,
                                 'solvers.paper': _A, 'solvers.joint': _A}, _NO_ROS_MCAP_PLOTS),
    'solvers.front': Layer(7, {'foundation': _A, 'bounds': _A, 'model': _A, 'solvers': _A,
                               **dict.fromkeys(('solvers.paper', 'solvers.proofs',
                                                'solvers.joint', 'solvers.sampled'), _A)},
                           _NO_ROS_MCAP_PLOTS),
    'closed_loop': Layer(8, {'foundation': _A, 'bounds': _A, 'model': _A, **_SOLVERS,
                             'analysis': _A, 'plants': _A}, _NO_ROS_MCAP_PLOTS),
    'logs': Layer(9, {'foundation': _A},
                  {'ros': _D, 'matplotlib': _N, 'dask': _N, 'basilisk': _N}),
    'campaign': Layer(9, {'foundation': _A, 'bounds': _A, 'model': _A, **_SOLVERS,
                          'analysis': _A, 'plants': _A, 'closed_loop': _A},
                      {'ros': _N, 'mcap': _N, 'matplotlib': _D, 'basilisk': _N}),
    'ros': Layer(10, {'foundation': _A, 'bounds': _A, 'model': _A, **_SOLVERS, 'analysis': _A,
                      'plants': _A, 'closed_loop': _A, 'logs': _A},
                 {'dask': _N, 'basilisk': _N}),
    'tools': Layer(11, {'foundation': _A, 'bounds': _A, 'model': _A, **_SOLVERS,
                        'analysis': _A, 'plants': _A, 'closed_loop': _A, 'logs': _A,
                        'campaign': _D, 'ros': _D},
                   {'ros': _D, 'dask': _D, 'basilisk': _N}),
}

# The subpackages of the numerical core (no ROS, mcap or matplotlib anywhere in them).
CORE = ('bounds', 'model', 'solvers', 'analysis', 'closed_loop')
