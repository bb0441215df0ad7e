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

"""replay: every message, in order, with the recorded relative timing; rosbag2 recordings too."""

from pathlib import Path
import subprocess
import sys

from ccoc_ros.logs.reader import read_messages
from ccoc_ros.logs.writer import BagWriter
from ccoc_ros.ros.common import RELIABLE
from mcap.writer import Writer
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import String
from support.ros import shared_fixture, spin_until

ROOT = Path(__file__).resolve().parents[1]
TOLERANCE = 0.05   # s: arrival offsets against recorded offsets / rate


def replay(log, *args):
    return subprocess.Popen([sys.executable, '-m', 'ccoc_ros.ros.replay', str(log), '--wait', '10',
                             *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


@pytest.fixture(scope='module')
def timed_log(tmp_path_factory):
    """20 strings 100 ms apart, then a burst of 30 at the same instant."""
    path = tmp_path_factory.mktemp('replay') / 'timed.mcap'
    with BagWriter(path) as bag:
        bag.add_topic('/chatter', String, RELIABLE)
        t0 = 1_000_000_000_000
        for i in range(20):
            bag.write('/chatter', String(data=f'msg {i}'), log_time_ns=t0 + i * 100_000_000)
        for i in range(20, 50):
            bag.write('/chatter', String(data=f'msg {i}'), log_time_ns=t0 + 2_000_000_000)
    return path


def listen(ctx, topic, msg_type, proc, expected, timeout=60):
    """Collect (send time, message) pairs; the send time is the publisher's own stamp (s)."""
    node = rclpy.create_node('listener', context=ctx)
    got = []
    node.create_subscription(msg_type, topic,
                             lambda m, info: got.append((info['source_timestamp'] / 1e9, m)),
                             RELIABLE)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    spin_until(ex, lambda: len(got) >= expected or proc.poll() is not None, timeout)
    spin_until(ex, lambda: len(got) >= expected, 2.0)
    out, _ = proc.communicate(timeout=30)
    ex.shutdown()
    node.destroy_node()
    return got, out


@pytest.mark.parametrize('rate', [1.0, 10.0])
def test_every_message_in_order_with_relative_timing(ros_context, timed_log, rate):
    proc = replay(timed_log, '--rate', str(rate))
    got, out = listen(ros_context, '/chatter', String, proc, 50)
    assert proc.returncode == 0, out
    assert [m.data for _, m in got] == [f'msg {i}' for i in range(50)]
    recorded = [m.log_time for m in read_messages(timed_log)]
    # The pacing is judged where it is made: on the replayer's send times (the DDS source
    # timestamps), not on arrivals, which a loaded machine delays (0.33 s was seen once). The
    # lateness of each send against its recorded offset / rate, counted from the least late one,
    # has a median within the tolerance (a descheduled replayer may send a few late), and the
    # sends span the recorded time / rate.
    late = np.array([t - (log_time - recorded[0]) / 1e9 / rate
                     for (t, _), log_time in zip(got, recorded)])
    late -= late.min()
    assert float(np.median(late)) <= TOLERANCE, late
    span = (recorded[-1] - recorded[0]) / 1e9 / rate
    assert got[-1][0] - got[0][0] >= span - TOLERANCE


def test_a_split_log_replays_every_message_of_every_file_in_order(ros_context, tmp_path):
    from ccoc_ros.logs.split import SplitBagWriter, SplitPolicy
    with SplitBagWriter(tmp_path / 'split', SplitPolicy(max_bag_size=1)) as bag:
        bag.add_topic('/chatter', String, RELIABLE)
        for i in range(50):
            bag.write('/chatter', String(data=f'msg {i}'), log_time_ns=10 ** 12 + i * 10 ** 7)
            if i % 10 == 9:
                bag.flush()                       # a full file: the next message splits
    assert len(list((tmp_path / 'split').glob('split_*.mcap'))) == 5
    proc = replay(tmp_path / 'split', '--rate', '10')
    got, out = listen(ros_context, '/chatter', String, proc, 50)
    assert proc.returncode == 0, out
    assert [m.data for _, m in got] == [f'msg {i}' for i in range(50)]


def test_rosbag2_fixture_replays(ros_context):
    fixture = shared_fixture('fixtures', 'rosbag2', 'talker', 'talker.mcap')
    proc = replay(fixture, '--rate', '10', '--topics', '/topic')
    got, out = listen(ros_context, '/topic', String, proc, 10)
    assert proc.returncode == 0, out
    assert [m.data for _, m in got] == [f'Hello, world! {i}' for i in range(10)]


def test_demo_log_at_rate_10_is_delivered_completely(ros_context, demo_run):
    from ccoc_ros.logs.reader import message_class
    log = demo_run[0] / 'log.mcap'
    recorded = {}
    for m in read_messages(log):
        recorded.setdefault(m.topic, (m.type_name, []))[1].append(m.data)
    node = rclpy.create_node('listener_all', context=ros_context)
    got = {t: [] for t in recorded}
    for topic, (type_name, _) in recorded.items():
        node.create_subscription(message_class(type_name), topic,
                                 lambda msg, t=topic: got[t].append(msg), RELIABLE)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    spin_until(ex, lambda: all(node.count_publishers(t) == 0 for t in recorded), 0.5)
    proc = replay(log, '--rate', '10')
    total = sum(len(v) for _, v in recorded.values())
    spin_until(ex, lambda: sum(len(v) for v in got.values()) >= total or proc.poll() is not None,
               60)
    spin_until(ex, lambda: sum(len(v) for v in got.values()) >= total, 3.0)
    out, _ = proc.communicate(timeout=30)
    ex.shutdown()
    node.destroy_node()
    assert proc.returncode == 0, out
    # Every message of every topic, in order (the listener's own /rosout is not in the log).
    for topic, (_, raws) in recorded.items():
        assert len(got[topic]) == len(raws), topic
    stamps = [m.header.stamp.sec for m in got['/deputy/odom']]
    assert stamps == [0, 60, 120, 180, 240]
    assert [c.clock.sec for c in got['/clock']] == stamps


def test_missing_type_is_skipped_with_one_warning(ros_context, tmp_path):
    path = tmp_path / 'foreign.mcap'
    with open(path, 'wb') as f:
        w = Writer(f)
        w.start(profile='ros2', library='test')
        foreign = w.register_schema('acme_msgs/msg/Widget', 'ros2msg', b'int32 size\n')
        known = w.register_schema('std_msgs/msg/String', 'ros2msg', b'string data\n')
        c1 = w.register_channel('/widget', 'cdr', foreign)
        c2 = w.register_channel('/chatter', 'cdr', known)
        from rclpy.serialization import serialize_message
        for i in range(3):
            w.add_message(c1, log_time=i, data=b'\x00\x01\x00\x00\x05\x00\x00\x00', publish_time=i)
            w.add_message(c2, log_time=i, data=serialize_message(String(data=str(i))),
                          publish_time=i)
        w.finish()
    proc = replay(path)
    got, out = listen(ros_context, '/chatter', String, proc, 3)
    assert proc.returncode == 0
    assert [m.data for _, m in got] == ['0', '1', '2']
    assert out.count('acme_msgs/msg/Widget is not installed') == 1


def test_bad_arguments_are_one_line_errors(tmp_path):
    proc = replay(tmp_path / 'none.mcap')
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2 and 'no such log file' in out and 'Traceback' not in out
