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

"""ccoc log recover: cut-off logs (SIGKILL, cut at any byte) become finalised rosbag2 MCAPs."""

from pathlib import Path
import signal
import subprocess
import sys
import time

from ccoc_ros.errors import WriterError
from ccoc_ros.logs import writer as writer_module
from ccoc_ros.logs.reader import read_messages, read_metadata
from ccoc_ros.logs.recover import recover
from ccoc_ros.logs.writer import BagWriter
from ccoc_ros.ros.common import RELIABLE
from ccoc_ros.tools.cli import main
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from std_msgs.msg import String
from support.disk import Disk
import yaml

ROOT = Path(__file__).resolve().parents[1]


def ordered(messages):
    return sorted(messages, key=lambda m: (m.log_time, m.topic, m.data))


def indexed(path):
    """Read ``path`` with the mcap library's indexed reader only (summary, chunk index)."""
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        messages = [(c.topic, m.log_time, m.data, d)
                    for _, c, m, d in reader.iter_decoded_messages(log_time_order=True)]
        meta = {r.name: dict(r.metadata) for r in reader.iter_metadata()}
    assert summary.statistics.message_count == len(messages)
    return messages, meta


@pytest.fixture(scope='module')
def killed_log(tmp_path_factory):
    """Kill a simulator with SIGKILL after two steps or more; return its log."""
    log = tmp_path_factory.mktemp('killed') / 'log.mcap'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'ccoc_ros.ros.sim_node', '--ros-args', '-p', 'mode:=realtime',
         '-p', 'real_time_factor:=60.0', '-p', 'startup_timeout:=0.0', '-p', f'log_file:={log}'],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end:
            if log.exists() and sum(m.topic == '/sim/cmd_applied'
                                    for m in read_messages(log)) >= 2:
                break
            time.sleep(0.1)
        proc.send_signal(signal.SIGKILL)
        proc.wait(20)
    finally:
        if proc.poll() is None:
            proc.kill()
    return log


def test_a_killed_log_is_recovered_for_the_mcap_library_and_rosbags(killed_log, tmp_path,
                                                                    capsys):
    from rosbags.highlevel import AnyReader
    from rosbags.highlevel.anyreader import AnyReaderError

    # Before: only this project's reader opens it.
    with open(killed_log, 'rb') as f, pytest.raises(Exception, match='exceeds limit'):
        list(make_reader(f).iter_messages())
    with pytest.raises(AnyReaderError, match='File end magic is invalid'):
        with AnyReader([killed_log]):
            pass
    original = list(read_messages(killed_log))
    steps = sum(m.topic == '/sim/cmd_applied' for m in original)
    assert 2 <= steps < 5
    # What a simulator flying alone logs, its own statuses on /diagnostics among them.
    assert {m.topic for m in original} == {'/clock', '/deputy/odom', '/sim/cmd_applied',
                                           '/sim/b_multipliers', '/diagnostics'}
    out = tmp_path / 'recovered.mcap'
    assert main(['log', 'recover', str(killed_log), str(out)]) == 0
    said = capsys.readouterr().out
    assert said.strip() == (f'recovered {killed_log} -> {out}: kept {len(original)} messages on '
                            f'5 topics, {steps} complete steps (the input was cut off)')
    # After: the indexed reader (mcap-ros2-support decoding) sees every message.
    messages, meta = indexed(out)
    assert [(t, lt, d) for t, lt, d, _ in messages] == [
        (m.topic, m.log_time, m.data) for m in ordered(original)]
    applied = [d.vector.x for t, _, _, d in messages if t == '/sim/cmd_applied']
    assert len(applied) == steps
    bag = yaml.safe_load(meta['rosbag2']['serialized_metadata'])['rosbag2_bagfile_information']
    assert bag['message_count'] == len(original) and bag['relative_file_paths'] == [out.name]
    assert meta['ccoc_ros'] == read_metadata(killed_log, 'ccoc_ros')
    # rosbags, independently of rclpy and of the mcap library.
    with AnyReader([out]) as reader:
        got = [(c.topic, t) for c, t, _ in reader.messages()]
        xi = [reader.deserialize(raw, c.msgtype).data.tolist() for c, _, raw in reader.messages()
              if c.topic == '/sim/b_multipliers']
        assert reader.message_count == len(original)
    assert sorted(got) == sorted((m.topic, m.log_time) for m in original)
    assert len(xi) == steps
    # What replay and the report use: the same messages with their QoS, the same run.
    assert ordered(read_messages(out)) == ordered(original)
    from ccoc_ros.tools.report import load_run
    run, before = load_run(out), load_run(killed_log)
    assert run.steps == before.steps == steps
    assert (run.states == before.states).all() and (run.applied == before.applied).all()
    assert (run.multipliers == before.multipliers).all() and run.audit_error == 0.0


def _flushed_log(path):
    with BagWriter(path) as bag:
        bag.add_topic('/chatter', String, RELIABLE)
        bag.add_metadata('ccoc_ros', {'seed': 7})
        for step in range(4):
            for i in range(3):
                bag.write('/chatter', String(data=f'{step}.{i}'), log_time_ns=step * 10 + i)
            bag.flush()
    return path


def test_a_log_cut_at_any_byte_is_recovered_with_what_the_reader_reads(tmp_path):
    data = _flushed_log(tmp_path / 'whole.mcap').read_bytes()
    cut = tmp_path / 'cut.mcap'
    kept = set()
    for length in list(range(0, len(data), 53)) + [len(data)]:
        cut.write_bytes(data[:length])
        out = tmp_path / f'out{length}.mcap'
        result = recover(cut, out)
        expected = list(read_messages(cut))
        assert result.messages == len(expected) and result.finalised == (length == len(data))
        messages, meta = indexed(out)
        assert [(t, lt, d) for t, lt, d, _ in messages] == [
            (m.topic, m.log_time, m.data) for m in expected], length
        assert [d.data for *_, d in messages] == [f'{s}.{i}' for s in range(len(expected) // 3)
                                                  for i in range(3)]
        assert 'rosbag2' in meta
        kept.add(len(expected))
    assert kept == {0, 3, 6, 9, 12}                # every step boundary was crossed


def test_recover_refuses_an_existing_output_and_bad_inputs_in_one_line(tmp_path, capsys):
    log = _flushed_log(tmp_path / 'log.mcap')
    taken = tmp_path / 'taken.mcap'
    taken.write_bytes(b'precious')
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(b'not a log\n' * 10)
    out = tmp_path / 'out.mcap'
    cases = {(log, taken): 'taken.mcap exists; refusing to overwrite it',
             (tmp_path / 'absent.mcap', out): 'no such log file',
             (garbage, out): 'is not an MCAP file',
             (tmp_path, out): 'is a directory'}
    for (src, dst), message in cases.items():
        assert main(['log', 'recover', str(src), str(dst)]) == 2
        captured = capsys.readouterr()
        err = captured.err
        assert err.startswith('ccoc: error: ') and message in err and err.count('\n') == 1
        assert 'Traceback' not in err and captured.out == ''
    assert taken.read_bytes() == b'precious' and not out.exists()
    for argv in (['log'], ['log', 'recover', str(log)]):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2
    capsys.readouterr()


def test_recover_of_a_finalised_log_and_an_output_that_fails(tmp_path, monkeypatch):
    log = _flushed_log(tmp_path / 'log.mcap')
    result = recover(log, tmp_path / 'copy.mcap')
    assert result.finalised and result.messages == 12 and result.steps == 0
    assert 'the input was finalised already' in result.summary()
    assert ordered(read_messages(result.output)) == ordered(read_messages(log))
    monkeypatch.setattr(writer_module, 'os', Disk(room=600))    # the output's disk is full
    out = tmp_path / 'full.mcap'
    with pytest.raises(WriterError, match='No space left on device'):
        recover(log, out)
    assert not out.exists()                         # the half-written output is removed
