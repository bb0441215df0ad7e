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
Run logs in rosbag2's MCAP format: writer, reader, schemas, QoS.

Owns the files the simulator records and every tool reads: :mod:`.writer` (``BagWriter``),
:mod:`.split` (``SplitBagWriter``: a bag directory of numbered files, split like rosbag2's) with
:mod:`.bag_info` (rosbag2's bag metadata and ``metadata.yaml``),
:mod:`.failsoft` (``FailSoftLog``: a log that stops, keeping what it wrote, when the disk fails),
:mod:`.recover` (``recover``: a finalised copy of a cut-off log), :mod:`.multipliers`
(``load_multipliers``: recorded ``B(k)`` draws for the sampled method),
:mod:`.reader` (``Reader`` and ``read_messages`` / ``read_metadata`` / ``decode``) over a
:mod:`.storage` protocol implemented by :mod:`.storage_mcap` (one file) and
:mod:`.storage_split` (a bag directory), :mod:`.schemas` (``ros2msg`` text, type hashes)
and :mod:`.qos` (QoS profiles to and from rosbag2's YAML); its errors are ``ReaderError`` and
``WriterError``. It may import :mod:`ccoc_ros.errors`, the ``mcap`` library and PyYAML; rclpy
and generated message classes only inside the functions that serialise or decode messages or
build a ``QoSProfile``; never matplotlib. The names below are
imported on first use (PEP 562), so ``import ccoc_ros.logs`` loads none of them.
"""

from __future__ import annotations

from ccoc_ros.lazy import lazy_exports

# Public name -> module that defines it.
_EXPORTS = {
    'BagWriter': 'ccoc_ros.logs.writer',
    'SplitBagWriter': 'ccoc_ros.logs.split',
    'SplitPolicy': 'ccoc_ros.logs.split',
    'SplitStorage': 'ccoc_ros.logs.storage_split',
    'recover': 'ccoc_ros.logs.recover',
    'Recovered': 'ccoc_ros.logs.recover',
    'Reader': 'ccoc_ros.logs.reader',
    'read_messages': 'ccoc_ros.logs.reader',
    'read_metadata': 'ccoc_ros.logs.reader',
    'decode': 'ccoc_ros.logs.reader',
    'message_class': 'ccoc_ros.logs.reader',
    'LoggedMessage': 'ccoc_ros.logs.storage',
    'Storage': 'ccoc_ros.logs.storage',
    'McapStorage': 'ccoc_ros.logs.storage_mcap',
    'schema_text': 'ccoc_ros.logs.schemas',
    'type_hash': 'ccoc_ros.logs.schemas',
    'type_name_of': 'ccoc_ros.logs.schemas',
    'qos_yaml': 'ccoc_ros.logs.qos',
    'qos_from_yaml': 'ccoc_ros.logs.qos',
    'ReaderError': 'ccoc_ros.errors',
    'WriterError': 'ccoc_ros.errors',
}

__all__ = list(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
