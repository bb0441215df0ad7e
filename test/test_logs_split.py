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
logs.split: a log split like rosbag2's, read as one; a SIGKILL or a full disk mid-split.

Every file is opened alone by the ``mcap`` library's indexed reader; the bag directory by
rosbags (independent of rclpy and of the ``mcap`` library) and by this project's reader, and
the messages are those of the same stream written to one file.
"""

import json
import os
from pathlib import Path
import random
import signal
import subprocess
import sys

from ccoc_ros.errors import ConfigError, ReaderError, WriterError
from ccoc_ros.logs.bag_info import bag_files
from ccoc_ros.logs.reader import read_messages, read_metadata
from ccoc_ros.logs.recover import recover
from ccoc_ros.logs.split import SplitBagWriter, SplitPolicy
from ccoc_ros.logs.writer import BagWriter
from ccoc_ros.ros.common import RELIABLE
from ccoc_ros.tools.cli import main
from mcap.reader import make_reader
from nav_msgs.msg import Odometry
import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import String
from support.disk import tmpfs_or_skip
import yaml

ROOT = Path(__file__).resolve().parents[1]
STEP_NS = 10_000_000            # 10 ms of log time a step


def stream(steps=300):
    """Make a seeded stream of (topic, CDR bytes, log time) of two topics, serialised once."""
    rng = random.Random(5)
    out = []
    for k in range(steps):
        odom = Odometry()
        odom.pose.pose.position.x = float(k)
        out.append(('/odom', serialize_message(odom), 10 ** 9 + k * STEP_NS))
        text = String(data='x' * rng.randrange(0, 400))
        out.append(('/text', serialize_message(text), 10 ** 9 + k * STEP_NS + 1))
    return out


def write(bag, messages, per_step=2):
    """Register the topics and the metadata, write the stream and flush after every step."""
    bag.add_topic('/odom', Odometry, RELIABLE)
    bag.add_topic('/text', String, RELIABLE)
    bag.add_metadata('ccoc_ros', {'scenario': 'split test', 'seed': 5})
    for i, (topic, data, t) in enumerate(messages):
        bag.write_serialized(topic, data, t)
        if i % per_step == per_step - 1:
            bag.flush()


def summary(path):
    with open(path, 'rb') as f:
        reader = make_reader(f)
        s = reader.get_summary()
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        messages = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages()]
    return s, meta, messages


@pytest.fixture(scope='module')
def split_and_one(tmp_path_factory):
    d = tmp_path_factory.mktemp('split')
    messages = stream()
    with SplitBagWriter(d / 'run.mcap', SplitPolicy(max_bag_size=16_000)) as bag:
        write(bag, messages)
    with BagWriter(d / 'one.mcap') as bag:
        write(bag, messages)
    return d / 'run', d / 'one.mcap', messages


def test_every_file_is_complete_and_indexed_on_its_own(split_and_one):
    bag, _, messages = split_and_one
    files = sorted(bag.glob('*.mcap'), key=lambda p: int(p.stem.rpartition('_')[2]))
    assert [p.name for p in files] == [f'run_{k}.mcap' for k in range(len(files))]
    assert len(files) >= 5
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['relative_file_paths'] == [p.name for p in files]
    assert info['message_count'] == len(messages)
    got = []
    for path, entry in zip(files, info['files']):
        s, meta, in_file = summary(path)
        assert {c.topic for c in s.channels.values()} == {'/odom', '/text'}
        assert s.statistics.message_count == entry['message_count'] == len(in_file) > 0
        own = yaml.safe_load(meta['rosbag2']['serialized_metadata'])
        assert own['rosbag2_bagfile_information']['relative_file_paths'] == [path.name]
        assert meta['ccoc_ros'] == {'scenario': 'split test', 'seed': '5'}
        assert entry['starting_time']['nanoseconds_since_epoch'] == in_file[0][1]
        # The file was split at the first step that took it to the size (its summary after).
        last = max(s.chunk_indexes, key=lambda c: c.chunk_start_offset)
        end = last.chunk_start_offset + last.chunk_length
        assert end - last.chunk_length < 16_000 and (end >= 16_000 or path == files[-1])
        got += in_file
    # Across the files: the stream, in order, each message once; steps are never cut.
    assert got == [(t, lt, d) for t, d, lt in messages]
    assert all(len(summary(p)[2]) % 2 == 0 for p in files)
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts == {'/odom': 300, '/text': 300}


def test_the_bag_reads_as_the_unsplit_file(split_and_one):
    bag, one, messages = split_and_one
    assert list(read_messages(bag)) == list(read_messages(one))
    assert read_metadata(bag, 'ccoc_ros') == read_metadata(one, 'ccoc_ros')


def test_rosbags_opens_the_bag_directory(split_and_one):
    from rosbags.highlevel import AnyReader
    bag, _, messages = split_and_one
    with AnyReader([bag]) as reader:
        assert reader.message_count == len(messages)
        got = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
        x = [reader.deserialize(raw, c.msgtype).pose.pose.position.x
             for c, _, raw in reader.messages() if c.topic == '/odom']
    assert got == [(t, lt, d) for t, d, lt in messages]
    assert x == [float(k) for k in range(300)]


def test_a_split_by_duration_spans_at_most_the_duration_and_a_step(tmp_path):
    messages = stream(100)
    with SplitBagWriter(tmp_path / 'timed', SplitPolicy(max_bag_duration=0.095)) as bag:
        write(bag, messages)
    info = yaml.safe_load((tmp_path / 'timed' / 'metadata.yaml').read_text())
    files = info['rosbag2_bagfile_information']['files']
    spans = [f['duration']['nanoseconds'] for f in files]
    assert len(files) == 10 and all(0.09e9 <= s <= 0.095e9 + STEP_NS for s in spans[:-1])
    assert list(read_messages(tmp_path / 'timed')) == list(read_messages_of(messages, tmp_path))


def read_messages_of(messages, tmp_path):
    with BagWriter(tmp_path / 'plain.mcap') as bag:
        write(bag, messages)
    return read_messages(tmp_path / 'plain.mcap')


def test_a_second_flush_of_a_full_file_starts_no_empty_file(tmp_path):
    # the simulator flushes at every step and again at an episode's end
    with SplitBagWriter(tmp_path / 'b', SplitPolicy(max_bag_size=1)) as bag:
        bag.add_topic('/s', String, RELIABLE)
        for k in range(3):
            bag.write('/s', String(data=str(k)), log_time_ns=k + 1)
            bag.flush()
            bag.flush()
    files = bag_files(tmp_path / 'b')
    assert [p.name for p in files] == ['b_0.mcap', 'b_1.mcap', 'b_2.mcap']
    assert [summary(p)[0].statistics.message_count for p in files] == [1, 1, 1]


@pytest.mark.parametrize('field,kwargs', [
    ('max_bag_size', {'max_bag_size': -1}), ('max_bag_size', {'max_bag_size': 1.5}),
    ('max_bag_size', {'max_bag_size': True}), ('max_bag_duration', {'max_bag_duration': -2.0}),
    ('max_bag_duration', {'max_bag_duration': float('nan')}),
    ('max_bag_duration', {'max_bag_duration': '10'})])
def test_a_bad_policy_names_its_field(field, kwargs):
    with pytest.raises(ConfigError, match=field):
        SplitPolicy(**kwargs)


def test_an_existing_directory_is_refused_and_misuse_raises(tmp_path):
    (tmp_path / 'taken').mkdir()
    with pytest.raises(WriterError, match='refusing to overwrite'):
        SplitBagWriter(tmp_path / 'taken', SplitPolicy(max_bag_size=1))
    bag = SplitBagWriter(tmp_path / 'new', SplitPolicy(max_bag_size=1))
    with pytest.raises(WriterError, match='not open yet'):
        bag.write_serialized('/odom', b'', 1)
    with bag:
        with pytest.raises(WriterError, match='not registered'):
            bag.write_serialized('/odom', b'', 1)
    with pytest.raises(WriterError, match='already closed'):
        bag.flush()
    bag.close()                                    # twice: nothing


@pytest.mark.parametrize('text,match', [
    ('{', 'not valid YAML'), ('a: 1\na: 2', 'duplicate key'),
    ('[1, 2]', 'not rosbag2 bag metadata'),
    ('rosbag2_bagfile_information: {relative_file_paths: x}', 'not rosbag2 bag metadata'),
    ('rosbag2_bagfile_information: {relative_file_paths: [gone_0.mcap]}', 'missing: gone_0'),
    ('rosbag2_bagfile_information: {relative_file_paths: [..]}', 'expected the name of an MCAP'),
    ('rosbag2_bagfile_information: {relative_file_paths: [a.db3]}', 'expected the name of an')])
def test_a_hostile_metadata_yaml_is_one_line(tmp_path, capsys, text, match):
    bag = tmp_path / 'hostile'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text(text)
    with pytest.raises(ReaderError, match=match):
        list(read_messages(bag))
    assert main(['report', str(bag), '--out', str(tmp_path / 'r')]) == 2
    err = capsys.readouterr().err
    assert err.startswith('ccoc: error: ') and err.count('\n') == 1 and 'Traceback' not in err


def test_a_directory_without_a_bag_is_one_error(tmp_path):
    (tmp_path / 'empty').mkdir()
    with pytest.raises(ReaderError, match='without MCAP files'):
        list(read_messages(tmp_path / 'empty'))
    (tmp_path / 'empty' / 'empty_0.mcap').write_bytes(b'not mcap')
    with pytest.raises(ReaderError, match='not an MCAP file'):
        list(read_messages(tmp_path / 'empty'))


# -- faults made for real: a SIGKILL at random moments mid-split, a full tmpfs --------------
WRITER = r"""
import sys, time
from pathlib import Path
from ccoc_ros.errors import WriterError
from ccoc_ros.logs.split import SplitBagWriter, SplitPolicy
from ccoc_ros.ros.common import RELIABLE
from std_msgs.msg import String
path, size, steps = Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
bag = SplitBagWriter(path, SplitPolicy(max_bag_size=size))
kept = 0
try:
    bag.open()
    bag.add_topic('/step', String, RELIABLE)
    bag.add_metadata('ccoc_ros', {'scenario': 'kill test'})
    bag.flush()
    for k in range(steps):
        bag.write('/step', String(data=f'{k:07d}' + 'x' * 200), log_time_ns=10 ** 9 + k)
        bag.flush()
        kept = k + 1
        print('kept', kept, len(bag.files), flush=True)
    bag.close()
    print('closed', flush=True)
except WriterError as exc:
    print('ERROR', exc, flush=True)
"""


def steps_of(bag):
    return [int(m.data[8:15]) for m in read_messages(bag)]   # after the CDR length prefix


def check_kept(bag, kept, tmp_path, name):
    """Check the bag keeps steps 0 .. k-1 in order, k >= ``kept``, for rosbags and recover."""
    from rosbags.highlevel import AnyReader
    steps = steps_of(bag)
    assert steps == list(range(len(steps))) and len(steps) >= kept
    if (bag / 'metadata.yaml').exists():           # the closed files: rosbags opens them
        with AnyReader([bag]) as reader:
            assert [int(bytes(raw)[8:15]) for _, _, raw in reader.messages()] == \
                steps[:reader.message_count]
    out = tmp_path / f'{name}-recovered'
    said = recover(bag, out)
    assert said.messages == len(steps) and said.files == len(bag_files(bag))
    with AnyReader([out]) as reader:               # every file finalised: all of them
        assert reader.message_count == len(steps)
    assert steps_of(out) == steps
    return steps


def test_a_sigkill_mid_split_loses_at_most_the_open_chunk(tmp_path):
    # A split at every step: most of the writer's time is spent splitting (closing a file,
    # starting the next, rewriting metadata.yaml), so a kill at a random moment lands there.
    rng = random.Random(11)
    for run in range(4):
        bag = tmp_path / f'killed{run}'
        proc = subprocess.Popen([sys.executable, '-c', WRITER, str(bag), '1', '100000'],
                                cwd=ROOT, stdout=subprocess.PIPE, text=True)
        kept, target = 0, rng.randrange(5, 40)
        for line in proc.stdout:
            if line.startswith('kept'):
                kept = int(line.split()[1])
                if kept >= target:
                    break
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
        assert kept >= target
        steps = check_kept(bag, kept, tmp_path, f'killed{run}')
        assert len(steps) <= kept + 1                # the step in flight at most, once flushed


FILL = r"""
import json, shutil, subprocess, sys
from pathlib import Path
sys.path.insert(0, str(Path.cwd() / 'test'))
from support.forked import spawn, wait
import ccoc_ros.logs.split, ccoc_ros.ros.common, std_msgs.msg   # WRITER's imports, done once
rooms, base, writer = json.loads(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
for room in rooms:
    disk = base / f'room{room}'
    disk.mkdir()
    subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={room * 4096}', 'tmpfs', str(disk)],
                   check=True)
    pid = spawn(lambda argv: exec(writer, {'__name__': '__main__'}),
                ['writer', str(disk / 'bag'), '9000', '100000'], base / f'out{room}.txt')
    assert wait(pid, 120) == 0, (base / f'out{room}.txt').read_text()
    if (disk / 'bag').exists():
        shutil.copytree(disk / 'bag', base / f'room{room}-copy' / 'bag')
    subprocess.run(['umount', str(disk)], check=True)
"""


def test_a_full_disk_mid_split_keeps_every_flushed_step_in_readable_files(tmp_path):
    tmpfs_or_skip(tmp_path)
    rooms = list(range(1, 31))                    # pages of the tmpfs under the bag
    run = subprocess.run(['unshare', '-m', '--', sys.executable, '-c', FILL, json.dumps(rooms),
                          str(tmp_path), WRITER], cwd=ROOT, capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    where = set()
    for room in rooms:
        out = (tmp_path / f'out{room}.txt').read_text()
        assert 'Traceback' not in out, out
        errors = [line for line in out.splitlines() if line.startswith('ERROR')]
        kept = max([int(line.split()[1]) for line in out.splitlines()
                    if line.startswith('kept')], default=0)
        assert len(errors) == 1 and 'No space left on device' in errors[0], out
        where.add(errors[0].split(' failed: ')[0].rpartition(': ')[2])
        bag = tmp_path / f'room{room}-copy' / 'bag'
        if kept:
            steps = check_kept(bag, kept, tmp_path, f'room{room}')
            assert len(steps) == kept                # nothing unflushed was claimed kept
    # The disk filled in every part of a split, and in a step's chunk.
    assert {'writing a chunk', 'finalising (the rosbag2 metadata, summary and index)',
            'writing the header', 'writing metadata.yaml'} <= where, where


# -- the simulator's split log, read by every tool ------------------------------------------
def fly(tmp_path, name, **params):
    """One simulator process alone (no planner: zero input, real time at 3000x), 20 episodes."""
    values = {'mode': 'realtime', 'real_time_factor': '3000.0', 'startup_timeout': '0.0',
              'drain_time': '0.0', 'episodes': '20', 'seed': '3',
              'log_file': str(tmp_path / f'{name}.mcap'),
              'result_file': str(tmp_path / f'{name}.json'), **params}
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='OFF')
    run = subprocess.run([sys.executable, '-m', 'ccoc_ros.ros.sim_node', '--ros-args',
                          *(a for k, v in values.items() for a in ('-p', f'{k}:={v}'))],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0 and 'Traceback' not in run.stderr, run.stderr
    return json.loads((tmp_path / f'{name}.json').read_text())


def flown_topics(log):
    """Decode what a simulator flying alone logs that does not depend on the wall clock."""
    from ccoc_ros.logs.reader import decode
    out = {}
    for m in read_messages(log):
        if m.topic == '/deputy/odom':
            p = decode(m).pose.pose.position
            out.setdefault(m.topic, []).append((p.x, p.y, p.z))
        elif m.topic in ('/sim/b_multipliers', '/sim/cmd_applied', '/sim/final_state'):
            msg = decode(m)
            out.setdefault(m.topic, []).append(
                tuple(msg.data) if hasattr(msg, 'data') else
                (msg.vector.x, msg.vector.y, msg.vector.z) if hasattr(msg, 'vector') else
                str(msg))
    return out


def test_the_simulators_split_log_reads_as_its_unsplit_one_in_every_tool(tmp_path, capsys):
    from ccoc_ros.logs.multipliers import load_multipliers
    from rosbags.highlevel import AnyReader
    split = fly(tmp_path, 'split', max_bag_size='60000')
    one = fly(tmp_path, 'one')
    bag = tmp_path / 'split'
    assert split['log'] == {'file': str(bag), 'error': None, 'steps': 100}
    files = bag_files(bag)
    assert len(files) >= 5 and files == [bag / f'split_{k}.mcap' for k in range(len(files))]
    for path in files:
        assert summary(path)[0].statistics.message_count > 0
    assert flown_topics(bag) == flown_topics(tmp_path / 'one.mcap')
    assert len(flown_topics(bag)['/sim/cmd_applied']) == 100
    assert [e['per_step'] for e in split['episodes']] == [e['per_step'] for e in one['episodes']]
    with AnyReader([bag]) as reader:
        assert reader.message_count == len(list(read_messages(bag)))
    # --samples-from, ccoc report and ccoc log recover take the bag as they take the file.
    draws = load_multipliers(bag, 5, 3)
    assert draws.shape == (20, 5, 3)
    assert (draws == load_multipliers(tmp_path / 'one.mcap', 5, 3)).all()
    assert main(['report', str(bag), '--out', str(tmp_path / 'report')]) == 0
    assert '5 steps' in capsys.readouterr().out
    assert main(['log', 'recover', str(bag), str(tmp_path / 'copy')]) == 0
    said = capsys.readouterr().out
    assert f'in {len(files)} files, 100 complete steps (the input was finalised already)' in said
    assert flown_topics(tmp_path / 'copy') == flown_topics(bag)
