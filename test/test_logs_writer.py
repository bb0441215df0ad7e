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

"""logs.writer: rosbag2's MCAP layout, read back by the mcap library and by rosbags; lifecycle."""


from ccoc_ros import CcocError
from ccoc_ros.errors import WriterError
from ccoc_ros.logs.reader import read_messages, read_metadata
from ccoc_ros.logs.writer import BagWriter
from ccoc_ros.ros.common import RELIABLE
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from std_msgs.msg import String
import yaml

TOPICS = {'/clock': 'rosgraph_msgs/msg/Clock', '/deputy/odom': 'nav_msgs/msg/Odometry',
          '/deputy/cmd_dv': 'geometry_msgs/msg/Vector3Stamped',
          '/sim/cmd_applied': 'geometry_msgs/msg/Vector3Stamped',
          '/sim/b_multipliers': 'std_msgs/msg/Float64MultiArray',
          '/planner/path': 'nav_msgs/msg/Path',
          '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}


def test_rosbag2_layout(demo_run, gamma):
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
        stamps: dict[str, list[float]] = {}
        applied, states = [], []
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            stamp = decoded.clock if channel.topic == '/clock' else getattr(
                getattr(decoded, 'header', None), 'stamp', None)
            if stamp is not None:
                stamps.setdefault(channel.topic, []).append(stamp.sec + 1e-9 * stamp.nanosec)
            if channel.topic == '/sim/cmd_applied':
                applied.append([decoded.vector.x, decoded.vector.y, decoded.vector.z])
            elif channel.topic == '/deputy/odom':
                states.append(decoded.pose.pose.position.x)
    for topic in ('/sim/cmd_applied', '/sim/b_multipliers', '/planner/path'):
        assert counts[topic] == 5, topic
    # A state the planner has not answered within resend_interval is sent again (a loaded
    # machine, the first solve): the same step's time once more, and the planner answers it
    # again. Each step is there, in order, and nothing else.
    for topic in ('/clock', '/deputy/odom', '/deputy/cmd_dv'):
        times = stamps[topic]
        assert times == sorted(times), topic
        np.testing.assert_allclose(sorted(set(times)), gamma.period * np.arange(5), err_msg=topic)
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


def test_writer_refuses_overwrite_and_misuse(tmp_path):
    path = tmp_path / 'a.mcap'
    with BagWriter(path) as bag:
        bag.add_topic('/odom', Odometry, RELIABLE)
        with pytest.raises(WriterError, match='not registered'):
            bag.write('/other', Odometry())
        bag.write('/odom', Odometry(), log_time_ns=5)
    with pytest.raises(WriterError, match='refusing to overwrite'):
        BagWriter(path)
    with pytest.raises(WriterError, match='closed'):
        bag.write('/odom', Odometry())
    assert [m.log_time for m in read_messages(path)] == [5]


def test_the_file_appears_at_open_and_an_existing_one_is_left_alone(tmp_path):
    path = tmp_path / 'runs' / 'b.mcap'
    bag = BagWriter(path)
    assert not path.exists()                       # nothing on disk before open()
    path.parent.mkdir()
    path.write_bytes(b'precious')                  # someone else created it meanwhile
    with pytest.raises(WriterError, match='refusing to overwrite'):
        bag.open()
    assert path.read_bytes() == b'precious'
    other = BagWriter(tmp_path / 'new' / 'dir' / 'c.mcap')
    other.open()                                   # parent directories are created
    other.close()
    assert read_metadata(other.path, 'rosbag2')['serialized_metadata']


@pytest.mark.parametrize('call', ['add_topic', 'write', 'add_metadata', 'flush', 'close'])
def test_calls_before_open_are_writer_errors(tmp_path, call):
    bag = BagWriter(tmp_path / 'd.mcap')
    args = {'add_topic': ('/odom', Odometry, RELIABLE), 'write': ('/odom', Odometry()),
            'add_metadata': ('ccoc_ros', {'seed': 1}), 'flush': (), 'close': ()}[call]
    with pytest.raises(WriterError, match=r'not open yet; call open\(\) first'):
        getattr(bag, call)(*args)
    assert not bag.path.exists()


@pytest.mark.parametrize('call', ['add_topic', 'write', 'add_metadata', 'flush', 'open'])
def test_calls_after_close_are_writer_errors(tmp_path, call):
    bag = BagWriter(tmp_path / 'e.mcap')
    bag.open()
    bag.add_topic('/odom', Odometry, RELIABLE)
    bag.close()
    bag.close()                                    # closing twice is harmless
    args = {'add_topic': ('/x', String, RELIABLE), 'write': ('/odom', Odometry()),
            'add_metadata': ('ccoc_ros', {'seed': 1}), 'flush': (), 'open': ()}[call]
    with pytest.raises(WriterError, match='already closed'):
        getattr(bag, call)(*args)
    with pytest.raises(WriterError, match='already closed'):
        with bag:
            pass


def test_open_twice_and_a_topic_with_two_types_are_writer_errors(tmp_path):
    with BagWriter(tmp_path / 'f.mcap') as bag:
        with pytest.raises(WriterError, match='already open'):
            bag.open()
        bag.add_topic('/odom', Odometry, RELIABLE)
        bag.add_topic('/odom', Odometry, RELIABLE)      # the same registration again: fine
        with pytest.raises(WriterError, match='already logged as nav_msgs/msg/Odometry'):
            bag.add_topic('/odom', String, RELIABLE)
        bag.write('/odom', Odometry(), log_time_ns=1)
    assert [m.topic for m in read_messages(bag.path)] == ['/odom']


def test_writer_errors_are_ccoc_errors(tmp_path):
    (tmp_path / 'file').write_text('')
    with pytest.raises(CcocError, match='cannot create'):
        BagWriter(tmp_path / 'file' / 'g.mcap').open()      # its parent is a file
    assert issubclass(WriterError, ValueError)              # as the ConfigError it replaces
