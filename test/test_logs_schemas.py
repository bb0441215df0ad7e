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

"""logs.schemas: ros2msg schema text with every dependency, type hashes, unknown types."""

from ccoc_ros.errors import WriterError
from ccoc_ros.logs.schemas import schema_text, type_hash, type_name_of
from ccoc_ros.logs.writer import BagWriter
from ccoc_ros.ros.common import RELIABLE
from nav_msgs.msg import Odometry
import pytest


def test_schema_text_has_every_dependency_once():
    text = schema_text('nav_msgs/msg/Odometry')
    sections = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert len(sections) == len(set(sections))
    for dep in ('std_msgs/Header', 'geometry_msgs/PoseWithCovariance', 'geometry_msgs/Pose',
                'geometry_msgs/Point', 'geometry_msgs/Quaternion', 'builtin_interfaces/Time',
                'geometry_msgs/TwistWithCovariance', 'geometry_msgs/Twist',
                'geometry_msgs/Vector3'):
        assert f'MSG: {dep}' in sections
    assert '=' * 80 + '\nMSG: ' in text


def test_type_name_and_hash():
    assert type_name_of(Odometry) == 'nav_msgs/msg/Odometry'
    digest = type_hash('nav_msgs/msg/Odometry')
    assert digest.startswith('RIHS01_') and len(digest) == len('RIHS01_') + 64


def test_a_type_that_is_not_installed_is_a_writer_error(tmp_path):
    widget = type('Widget', (), {'__module__': 'acme_msgs.msg._widget'})
    with pytest.raises(WriterError, match='no .msg file for acme_msgs/msg/Widget'):
        schema_text(type_name_of(widget))
    with pytest.raises(WriterError, match='no .json file for acme_msgs/msg/Widget'):
        type_hash('acme_msgs/msg/Widget')
    with BagWriter(tmp_path / 'w.mcap') as bag:
        with pytest.raises(WriterError, match='acme_msgs/msg/Widget'):
            bag.add_topic('/widget', widget, RELIABLE)
