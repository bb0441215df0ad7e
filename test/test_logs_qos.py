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

"""logs.qos: QoSProfile -> offered_qos_profiles YAML -> QoSProfile, and rosbag2's own YAML."""

from ccoc_ros.logs.qos import qos_from_yaml, qos_yaml
from ccoc_ros.ros.common import LATCHED, RELIABLE
import pytest
from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy)
import yaml

# Every profile the project publishes or logs with (sim_node logs /clock with depth 10).
PROFILES = {'reliable': RELIABLE, 'latched': LATCHED, 'clock': QoSProfile(depth=10)}


@pytest.mark.parametrize('profile', PROFILES.values(), ids=PROFILES.keys())
def test_round_trip(profile):
    text = qos_yaml(profile)
    assert qos_from_yaml(text, 1) == profile
    assert qos_from_yaml(text, 1000).depth == 1000       # raised to the message count
    assert qos_from_yaml(text, 1000).reliability == profile.reliability


def test_yaml_is_rosbag2s_list_of_one_profile():
    assert qos_yaml(RELIABLE) == (
        '- history: 1\n  depth: 50\n  reliability: 1\n  durability: 2\n'
        '  deadline:\n    sec: 0\n    nsec: 0\n  lifespan:\n    sec: 0\n    nsec: 0\n'
        '  liveliness: 0\n  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n'
        '  avoid_ros_namespace_conventions: false\n')
    best_effort = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT,
                             lifespan=Duration(seconds=2, nanoseconds=5))
    [rec] = yaml.safe_load(qos_yaml(best_effort))
    assert rec['reliability'] == int(ReliabilityPolicy.BEST_EFFORT)
    assert rec['lifespan'] == {'sec': 2, 'nsec': 5}
    assert qos_from_yaml(qos_yaml(best_effort), 1) == best_effort


def test_rosbag2_recordings_names_and_infinite_durations():
    # What ros2 bag record writes for a talker (numbers), and names some versions write.
    recorded = ('- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n'
                '  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n'
                '  lifespan:\n    sec: 10\n    nsec: 0\n  liveliness: 1\n'
                '  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n'
                '  avoid_ros_namespace_conventions: false\n')
    q = qos_from_yaml(recorded, 20)
    assert q.history == HistoryPolicy.KEEP_LAST and q.depth == 20
    assert q.reliability == ReliabilityPolicy.RELIABLE
    assert q.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert q.liveliness == LivelinessPolicy.AUTOMATIC and q.lifespan.nanoseconds == 10 ** 10
    named = qos_from_yaml('- reliability: best_effort\n  durability: volatile\n', 3)
    assert named.reliability == ReliabilityPolicy.BEST_EFFORT and named.depth == 3


@pytest.mark.parametrize('text', ['', '::: not yaml', '[unclosed', '- {}', 'just text', '- 7',
                                  '- reliability: 99\n  depth: many\n  lifespan: forever\n'])
def test_missing_or_odd_yaml_gives_reliable_volatile(text):
    q = qos_from_yaml(text, 0)
    assert q.reliability == ReliabilityPolicy.RELIABLE
    assert q.durability == DurabilityPolicy.VOLATILE and q.depth == 1


@pytest.mark.parametrize('text', ['[' * 20000, '- reliability: 2\n  reliability: 1\n',
                                  '- !!python/object:os.system {}\n',
                                  '- reliability: 2\n---\n- reliability: 2\n'])
def test_hostile_yaml_is_read_by_the_safe_reader_and_gives_the_default(text):
    # Deep nesting crashed yaml.safe_load (RecursionError, not a YAMLError); a repeated key,
    # a foreign tag and a second document are refused by the package's reader too.
    q = qos_from_yaml(text, 2)
    assert q.reliability == ReliabilityPolicy.RELIABLE
    assert q.durability == DurabilityPolicy.VOLATILE and q.depth == 2
