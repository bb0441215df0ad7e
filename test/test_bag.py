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

"""MCAP logs: rosbag2's format, read back by the mcap library and by rosbags; durability."""

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from ccoc_ros import ConfigError
from ccoc_ros.logs.bag import BagWriter, read_messages, schema_text
from ccoc_ros.ros.common import RELIABLE
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
TOPICS = {'/clock': 'rosgraph_msgs/msg/Clock', '/deputy/odom': 'nav_msgs/msg/Odometry',
          '/deputy/cmd_dv': 'geometry_msgs/msg/Vector3Stamped',
          '/sim/cmd_applied': 'geometry_msgs/msg/Vector3Stamped',
          '/sim/b_multipliers': 'std_msgs/msg/Float64MultiArray',
          '/planner/path': 'nav_msgs/msg/Path',
          '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}


@pytest.fixture(scope='module')
def demo_run(tmp_path_factory):
    """One closed-loop demo (two processes) with its log, episode record and summary."""
    from ccoc_ros.tools.demo import run_demo
    out = tmp_path_factory.mktemp('demo')
    summary = run_demo('paper_gamma', out, quiet=True, domain=int(os.environ['ROS_DOMAIN_ID']))
    episode = json.loads((out / 'episode.json').read_text())['episodes'][0]
    return out, summary, episode


def test_rosbag2_layout(demo_run):
    out, summary, episode = demo_run
    with open(out / 'log.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        s = reader.get_summary()
        assert s.statistics.message_count > 0 and s.statistics.chunk_count >= 5
        channels = {c.topic: c for c in s.channels.values()}
        assert set(TOPICS) <= set(channels)
        for topic, type_name in TOPICS.items():
            c = channels[topic]
            schema = s.schemas[c.schema_id]
            assert schema.name == type_name and schema.encoding == 'ros2msg'
            assert c.message_encoding == 'cdr'
            assert c.metadata['topic_type_hash'].startswith('RIHS01_')
            assert yaml.safe_load(c.metadata['offered_qos_profiles'])[0]['depth'] > 0
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        bag = yaml.safe_load(meta['rosbag2']['serialized_metadata'])['rosbag2_bagfile_information']
        assert bag['message_count'] == s.statistics.message_count
        assert bag['storage_identifier'] == 'mcap'
        assert 'paper_gamma' in meta['ccoc_ros']['scenario']
        # Decoded with mcap-ros2-support (independent of rclpy): fields, not bytes.
        counts = dict.fromkeys(TOPICS, 0)
        applied, states = [], []
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == '/sim/cmd_applied':
                applied.append([decoded.vector.x, decoded.vector.y, decoded.vector.z])
            elif channel.topic == '/deputy/odom':
                states.append(decoded.pose.pose.position.x)
    for topic in ('/clock', '/deputy/odom', '/deputy/cmd_dv', '/sim/cmd_applied',
                  '/sim/b_multipliers', '/planner/path'):
        assert counts[topic] == 5, topic
    assert counts['/diagnostics'] >= 5
    np.testing.assert_allclose(applied, [s['applied'] for s in episode['per_step']])
    assert states[0] == 11.0


def test_independent_reader_rosbags(demo_run):
    from rosbags.highlevel import AnyReader
    out, summary, episode = demo_run
    with AnyReader([out / 'log.mcap']) as reader:
        assert {c.topic: c.msgtype for c in reader.connections}.items() >= TOPICS.items()
        xi = []
        for conn, _, raw in reader.messages():
            if conn.topic == '/sim/b_multipliers':
                xi.append(reader.deserialize(raw, conn.msgtype).data.tolist())
    np.testing.assert_allclose(xi, [s['multipliers'] for s in episode['per_step']])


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


def test_writer_refuses_overwrite_and_misuse(tmp_path):
    path = tmp_path / 'a.mcap'
    with BagWriter(path) as bag:
        bag.add_topic('/odom', Odometry, RELIABLE)
        with pytest.raises(ConfigError, match='not registered'):
            bag.write('/other', Odometry())
        bag.write('/odom', Odometry(), log_time_ns=5)
    with pytest.raises(ConfigError, match='refusing to overwrite'):
        BagWriter(path)
    with pytest.raises(ConfigError, match='closed'):
        bag.write('/odom', Odometry())
    assert [m.log_time for m in read_messages(path)] == [5]


def _slow_sim(tmp_path):
    log = tmp_path / 'log.mcap'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'ccoc_ros.ros.sim_node', '--ros-args', '-p', 'mode:=realtime',
         '-p', 'real_time_factor:=60.0', '-p', 'startup_timeout:=0.0', '-p', f'log_file:={log}'],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    end = time.monotonic() + 60
    while time.monotonic() < end:
        if log.exists() and sum(m.topic == '/sim/cmd_applied' for m in read_messages(log)) >= 2:
            return proc, log
        time.sleep(0.1)
    proc.kill()
    raise AssertionError('the simulator did not log two steps')


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT])
def test_interrupted_run_leaves_a_valid_file(tmp_path, sig):
    proc, log = _slow_sim(tmp_path)
    proc.send_signal(sig)
    assert proc.wait(20) == 0
    with open(log, 'rb') as f:
        s = make_reader(f).get_summary()
    assert s is not None and s.statistics is not None
    applied = [m for m in read_messages(log) if m.topic == '/sim/cmd_applied']
    states = [m for m in read_messages(log) if m.topic == '/deputy/odom']
    assert 2 <= len(applied) < 5 and len(states) >= len(applied)


def test_hard_killed_run_is_readable_up_to_its_last_chunk(tmp_path):
    proc, log = _slow_sim(tmp_path)
    proc.send_signal(signal.SIGKILL)
    proc.wait(20)
    with open(log, 'rb') as f:
        try:
            summary = make_reader(f).get_summary()
        except Exception:
            summary = None
    assert summary is None                                   # never finalised
    applied = [m for m in read_messages(log) if m.topic == '/sim/cmd_applied']
    assert len(applied) >= 2                                 # every flushed step is there
    from ccoc_ros.logs.bag import decode
    assert all(abs(decode(m).vector.x) <= 0.1 for m in applied)
