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
The receding-horizon loop without ROS: planner and simulator classes.

Owns the two loop roles the ROS nodes wrap:
:class:`~ccoc_ros.closed_loop.planner.RecedingHorizonPlanner`
(re-solves over the remaining horizon, carries the risk books, falls back safely; its
problems per remaining horizon in :mod:`.horizons`, its ledger in :mod:`.books`, its plans
under an observed law in :mod:`.observed_law`) and
:class:`~ccoc_ros.closed_loop.simulator.Simulator` (propagates the dynamics with ``B(k)`` sampled
every step), the in-process closed-loop Monte Carlo (:mod:`.episode`), the simulator's lockstep
pacing (:class:`~ccoc_ros.closed_loop.lockstep.Pacer`), its result file
(:class:`~ccoc_ros.closed_loop.result_file.ResultFile`), the planner settings table
(:mod:`.settings`) and the re-plans' deadline accounting (:mod:`.deadline`). It may import
:mod:`ccoc_ros.model`, :mod:`ccoc_ros.solvers`, :mod:`ccoc_ros.analysis`, :mod:`ccoc_ros.bounds`
and the foundation modules; never ROS, mcap or matplotlib.
"""
