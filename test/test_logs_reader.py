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

"""logs.reader: the Reader, logs of interrupted runs, hostile files, and no rclpy on import."""

import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

from ccoc_ros import CcocError
from ccoc_ros.errors import ReaderError
from ccoc_ros.logs.reader import (
    decode, LoggedMessage, message_class, read_messages, read_metadata, Reader)
from ccoc_ros.logs.storage_mcap import MAGIC, McapStorage
from ccoc_ros.logs.writer import BagWriter
from ccoc_ros.ros.common import RELIABLE
from mcap.reader import make_reader
from nav_msgs.msg import Odometry
import pytest
from std_msgs.msg import String
from support.ros import shared_fixture

ROOT = Path(__file__).resolve().parents[1]


def _small_log(path, count=3):
    with BagWriter(path) as bag:
        bag.add_topic('/chatter', String, RELIABLE)
        bag.add_metadata('ccoc_ros', {'seed': 7})
        for i in range(count):
            bag.write('/chatter', String(data=f'msg {i}'), log_time_ns=100 - i)
    return path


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
    assert all(abs(decode(m).vector.x) <= 0.1 for m in applied)


def test_reader_as_a_context_manager(tmp_path):
    path = _small_log(tmp_path / 'a.mcap')
    with Reader(path) as reader:
        assert isinstance(reader.storage, McapStorage)
        messages = list(reader.messages())
        assert reader.metadata('ccoc_ros') == {'seed': '7'}
        assert reader.metadata('absent') == {}
        assert list(reader.messages()) == messages           # a second pass reads it again
    assert [m.log_time for m in messages] == [98, 99, 100]   # log-time order
    assert [decode(m).data for m in messages] == ['msg 2', 'msg 1', 'msg 0']
    assert {m.type_name for m in messages} == {'std_msgs/msg/String'}
    assert messages == list(read_messages(path))             # the function is the same reader
    assert read_metadata(path, 'ccoc_ros') == {'seed': '7'}
    with pytest.raises(ReaderError, match='is not open'):
        next(reader.messages())                              # closed on leaving the block
    with pytest.raises(ReaderError, match='is not open'):
        Reader(path).metadata('ccoc_ros')                    # never opened
    reader.close()                                           # closing twice is harmless


def test_reader_of_a_rosbag2_recording():
    fixture = shared_fixture('fixtures', 'rosbag2', 'talker', 'talker.mcap')
    with Reader(fixture) as reader:
        chatter = [m for m in reader.messages() if m.topic == '/topic']
    assert [decode(m).data for m in chatter] == [f'Hello, world! {i}' for i in range(10)]
    assert chatter[0].qos.startswith('- history: 3')


def test_a_file_cut_after_a_flush_keeps_every_flushed_message(tmp_path):
    path, copy = tmp_path / 'open.mcap', tmp_path / 'cut.mcap'
    bag = BagWriter(path)
    bag.open()
    bag.add_topic('/chatter', String, RELIABLE)
    for i in range(4):
        bag.write('/chatter', String(data=f'msg {i}'), log_time_ns=i)
    bag.flush()
    bag.write('/chatter', String(data='unflushed'), log_time_ns=9)
    shutil.copy(path, copy)                                  # what a hard kill leaves
    bag.close()
    data = copy.read_bytes()
    for cut in (len(data), len(data) - 3):                  # complete, and torn mid-record
        copy.write_bytes(data[:cut])
        got = [decode(m).data for m in read_messages(copy)]
        assert got[:3] == ['msg 0', 'msg 1', 'msg 2'] and 'unflushed' not in got


def test_a_file_cut_before_its_first_record_is_a_log_without_messages(tmp_path):
    # What a reader finds while the writer has not flushed yet, or after a kill right then.
    data = _small_log(tmp_path / 'whole.mcap').read_bytes()
    cut = tmp_path / 'cut.mcap'
    for length in range(0, 48):                           # inside the magic and the header
        cut.write_bytes(data[:length])
        assert list(read_messages(cut)) == [] and read_metadata(cut, 'ccoc_ros') == {}, length


HOSTILE = {
    'text': b'this is not a log\n' * 20,
    'one wrong byte': b'\x89MCAQ0\r\n' + b'\x01' * 40,
    'no header after the magic': MAGIC + b'\x05' + (4).to_bytes(8, 'little') + b'\x00' * 4,
    'magic then noise': MAGIC + bytes(range(256)) * 4,
    'huge record length': MAGIC + b'\x01' + (2 ** 62).to_bytes(8, 'little') + b'\x00' * 16,
}


@pytest.mark.parametrize('content', HOSTILE.values(), ids=HOSTILE.keys())
def test_a_hostile_file_is_one_reader_error(tmp_path, content):
    path = tmp_path / 'hostile.mcap'
    path.write_bytes(content)
    for read in (lambda: list(read_messages(path)), lambda: read_metadata(path, 'ccoc_ros')):
        with pytest.raises(ReaderError, match=r'is not an MCAP file \(') as info:
            read()
        message = str(info.value)
        assert message.startswith(str(path)) and '\n' not in message
        assert isinstance(info.value, CcocError)


def test_missing_files_directories_and_bad_messages_are_reader_errors(tmp_path):
    with pytest.raises(ReaderError, match='no such log file'):
        list(read_messages(tmp_path / 'absent.mcap'))
    with pytest.raises(ReaderError, match='is a directory'):
        read_metadata(tmp_path, 'ccoc_ros')
    with pytest.raises(ReaderError, match='message type acme_msgs/msg/Widget is not installed'):
        message_class('acme_msgs/msg/Widget')
    with pytest.raises(ReaderError, match='not a message type name'):
        message_class('')                                    # a schemaless channel
    torn = LoggedMessage('/odom', 'nav_msgs/msg/Odometry', 5, 5, b'\x00\x01\x00\x00\x07', '')
    with pytest.raises(ReaderError, match='Odometry message on /odom logged at 5 ns is not valid'):
        decode(torn)
    assert message_class('nav_msgs/msg/Odometry') is Odometry


def test_importing_the_reader_loads_no_rclpy():
    code = ('import sys, ccoc_ros.logs.reader; '
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'rosidl_runtime_py', 'std_msgs', 'matplotlib')))")
    out = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, 'PYTHONPATH': str(ROOT)}, check=True).stdout
    assert out.strip() == '[]'
