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
ROS 2 adapters: the topic table, node classes, markers and replay.

Owns everything that talks to rclpy: the one table of topics (:mod:`.topics`: relative name,
type, QoS, publisher), shared node helpers (:mod:`.common`), the managed-node base
(:mod:`.managed`), ``planner_node`` and ``sim_node`` (thin adapters around
:mod:`ccoc_ros.closed_loop`), their messages (:mod:`.messages`), what they say on
``/diagnostics`` (:mod:`.status`), RViz markers (:mod:`.markers`) and the log player
(:mod:`.replay`). It may import every core subpackage and :mod:`ccoc_ros.logs`; nothing
below it may import it.
"""
