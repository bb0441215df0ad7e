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
Command-line tools: the ``ccoc`` CLI, paper reproduction, reports, benchmarks, demo.

Owns the user-facing programs built on the layers below (:mod:`.cli`, :mod:`.paper`,
:mod:`.report`, :mod:`.bench`, :mod:`.bench_ros`, :mod:`.demo`, :mod:`.layers`). It may import
anything in the package; the ROS side (``ccoc_ros.ros``) only inside the functions that need it,
so ``ccoc solve`` never loads rclpy. Nothing else may import it.
"""
