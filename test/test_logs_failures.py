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

"""logs.writer on a failing medium: a full disk at every size, I/O errors, the file removed."""

import errno
import os

from ccoc_ros.errors import WriterError
from ccoc_ros.logs import writer as writer_module
from ccoc_ros.logs.reader import decode, read_messages, read_metadata
from ccoc_ros.logs.writer import BagWriter
from ccoc_ros.ros.common import RELIABLE
from mcap.reader import make_reader
import pytest
from std_msgs.msg import String
from support.disk import Disk

STEPS, PER_STEP = 4, 3


def fly(path):
    """Log STEPS steps the way the simulator does; stop at the first failure, close anyway."""
    bag = BagWriter(path)
    errors = []

    def call(method, *args, **kwargs):
        if errors:
            return
        try:
            method(*args, **kwargs)
        except WriterError as exc:
            errors.append(exc)

    call(bag.open)
    call(bag.add_topic, '/chatter', String, RELIABLE)
    call(bag.add_metadata, 'ccoc_ros', {'scenario': 'x' * 300})
    for step in range(STEPS):
        for i in range(PER_STEP):
            call(bag.write, '/chatter', String(data=f'{step}.{i}' * 20), log_time_ns=step * 10 + i)
        call(bag.flush)
    if not errors:
        call(bag.close)
    bag.close()                                   # after a failure: does nothing, no error
    return bag, errors


def test_a_full_disk_at_any_size_stops_the_writing_once_and_keeps_every_flushed_step(
        tmp_path, monkeypatch):
    whole, errors = fly(tmp_path / 'whole.mcap')
    assert not errors
    size = whole.path.stat().st_size
    seen = set()
    for room in list(range(0, size + 1, 37)) + [size - 1, size]:
        monkeypatch.setattr(writer_module, 'os', Disk(room))
        bag, errors = fly(tmp_path / f'room{room}' / 'whole.mcap')   # the name is in it
        monkeypatch.setattr(writer_module, 'os', os)
        got = [decode(m).data for m in read_messages(bag.path)]
        if room >= size:
            assert not errors and not bag.failed, room
            with open(bag.path, 'rb') as f:
                assert make_reader(f).get_summary().statistics.message_count == len(got)
        else:
            assert len(errors) == 1 and bag.error is errors[0], room
            message = str(errors[0])
            assert message.startswith(f'{bag.path}: ') and 'No space left on device' in message
            assert '\n' not in message and 'logging stopped' in message
            seen.add(message.split(': ')[1].split(' failed')[0])
            with pytest.raises(WriterError, match='already closed'):
                bag.write('/chatter', String())
        assert bag.path.stat().st_size <= room
        # Every complete step before the failure, nothing of the step it hit.
        assert len(got) == bag.kept and bag.kept % PER_STEP == 0, room
        assert got == [f'{s}.{i}' * 20 for s in range(bag.kept // PER_STEP)
                       for i in range(PER_STEP)]
        if bag.path.stat().st_size > 100:
            assert read_metadata(bag.path, 'ccoc_ros')['scenario'] == 'x' * 300
    assert seen == {'writing the header', "writing the metadata record 'ccoc_ros'",
                    'writing a chunk', 'finalising (the rosbag2 metadata, summary and index)'}


def test_calls_after_a_failure_raise_and_name_it(tmp_path, monkeypatch):
    bag = BagWriter(tmp_path / 'a.mcap')
    bag.open()
    bag.add_topic('/chatter', String, RELIABLE)
    bag.write('/chatter', String(data='kept'), log_time_ns=1)
    bag.flush()
    monkeypatch.setattr(writer_module, 'os', Disk(room=0))
    bag.write('/chatter', String(data='lost'), log_time_ns=2)     # in memory until the flush
    with pytest.raises(WriterError, match='writing a chunk failed: No space left'):
        bag.flush()
    assert bag.failed and bag.kept == 1
    for call in (lambda: bag.write('/chatter', String()), bag.flush,
                 lambda: bag.add_metadata('x', {})):
        with pytest.raises(WriterError, match='is not written any more: .*No space left'):
            call()
    bag.close()
    bag.close()
    assert [decode(m).data for m in read_messages(bag.path)] == ['kept']


def test_an_io_error_on_sync_stops_the_writing(tmp_path, monkeypatch):
    bag = BagWriter(tmp_path / 'b.mcap')
    bag.open()
    bag.add_topic('/chatter', String, RELIABLE)
    monkeypatch.setattr(writer_module, 'os', Disk(fsync_error=errno.EIO))
    bag.write('/chatter', String(data='m'), log_time_ns=1)
    with pytest.raises(WriterError, match='syncing to the disk failed: Input/output error'):
        bag.flush()
    assert bag.failed
    bag.close()


def test_a_file_removed_while_it_is_written_stops_the_writing(tmp_path):
    bag = BagWriter(tmp_path / 'c.mcap')
    bag.open()
    bag.add_topic('/chatter', String, RELIABLE)
    bag.write('/chatter', String(data='m'), log_time_ns=1)
    bag.flush()
    bag.path.unlink()
    bag.write('/chatter', String(data='n'), log_time_ns=2)
    with pytest.raises(WriterError, match='the file was removed; logging stopped'):
        bag.flush()
    bag.close()
    assert not bag.path.exists()


def test_a_full_disk_at_creation_is_a_failure_a_bad_path_is_not(tmp_path, monkeypatch):
    class Full(Disk):
        def open(self, *args, **kwargs):  # noqa: A003 (os.open, as the writer calls it)
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(writer_module, 'os', Full())
    bag = BagWriter(tmp_path / 'd.mcap')
    with pytest.raises(WriterError, match='cannot create .*No space left'):
        bag.open()
    assert bag.failed and not bag.created
    bag.close()
    monkeypatch.setattr(writer_module, 'os', os)
    (tmp_path / 'file').write_text('')
    bag = BagWriter(tmp_path / 'file' / 'e.mcap')
    with pytest.raises(WriterError, match='cannot create'):
        bag.open()
    assert not bag.failed                 # the path's fault: the caller's configuration error
