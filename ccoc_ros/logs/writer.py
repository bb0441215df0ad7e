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
Write MCAP logs the way rosbag2 does.

Header profile ``ros2``; one ``ros2msg`` schema per type (:mod:`.schemas`); ``cdr`` messages
serialised by ``rclpy.serialization``; channel metadata ``offered_qos_profiles`` (:mod:`.qos`)
and ``topic_type_hash``; and at the end a metadata record ``rosbag2`` with the bag metadata
YAML, plus the summary and statistics rosbag2 needs. The writer is the ``mcap`` library's.

Lifecycle: ``BagWriter(path)`` refuses an existing file, :meth:`BagWriter.open` creates it,
``add_topic`` / ``write`` / ``add_metadata`` / ``flush`` need an open writer and
:meth:`BagWriter.close` finalises it (``with BagWriter(path) as bag:`` does both); calls out of
that order raise :class:`~ccoc_ros.errors.WriterError`.

Durability: :meth:`BagWriter.flush` closes the chunk in progress and flushes the file; the
simulator calls it after every step, so a hard-killed run leaves every completed step on disk.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import os
from pathlib import Path
import time
from typing import Any, BinaryIO, TYPE_CHECKING

from ccoc_ros.errors import WriterError
from ccoc_ros.logs.qos import qos_yaml
from ccoc_ros.logs.schemas import schema_text, type_hash, type_name_of
from mcap.writer import CompressionType, Writer
import yaml

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile


class _State(enum.Enum):
    NEW = 'new'
    OPEN = 'open'
    CLOSED = 'closed'


@dataclass
class _Channel:
    channel_id: int
    type_name: str
    qos: str
    count: int = 0


class BagWriter:
    """
    Write one rosbag2-compatible MCAP file.

    Parameters
    ----------
    path : str or Path
        File to create; an existing file is never overwritten.

    Raises
    ------
    WriterError
        When ``path`` exists.

    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise WriterError(f'{self.path} exists; refusing to overwrite it')
        self._state = _State.NEW
        self._file: BinaryIO | None = None
        self._writer: Writer | None = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, _Channel] = {}
        self._first: int | None = None
        self._last = 0

    def __enter__(self) -> BagWriter:
        if self._state is not _State.OPEN:
            self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:  # noqa: A003 (the lifecycle name rosbags uses too)
        """
        Create the file (its parent directories too) and write the MCAP header.

        Raises
        ------
        WriterError
            When the file exists by now, cannot be created, or the writer was opened before.

        """
        if self._state is not _State.NEW:
            raise WriterError(f'{self.path} is already {self._state.value}; open it only once')
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise WriterError(f'cannot create {self.path}: {exc.strerror or exc} '
                              f'({exc.filename})') from exc
        try:
            self._file = self.path.open('xb')
        except FileExistsError:
            raise WriterError(f'{self.path} exists; refusing to overwrite it') from None
        except OSError as exc:
            raise WriterError(f'cannot create {self.path}: {exc.strerror or exc}') from exc
        self._writer = Writer(self._file, compression=CompressionType.NONE)
        self._writer.start(profile='ros2', library='ccoc_ros')
        self._state = _State.OPEN

    def add_topic(self, topic: str, msg_type: type, qos: QoSProfile) -> None:
        """
        Register a topic before its first message.

        Parameters
        ----------
        topic : str
            Topic name.
        msg_type : type
            Generated message class.
        qos : QoSProfile
            The QoS it is offered with (recorded for replay).

        Raises
        ------
        WriterError
            When the topic is logged with another type, the type is not installed, or the
            writer is not open.

        """
        writer = self._open_writer()
        name = type_name_of(msg_type)
        if topic in self._channels:
            if self._channels[topic].type_name != name:
                raise WriterError(f'{topic} is already logged as '
                                  f'{self._channels[topic].type_name}')
            return
        if name not in self._schemas:
            self._schemas[name] = writer.register_schema(
                name=name, encoding='ros2msg', data=schema_text(name).encode())
        qos_text = qos_yaml(qos)
        cid = writer.register_channel(
            topic=topic, message_encoding='cdr', schema_id=self._schemas[name],
            metadata={'offered_qos_profiles': qos_text, 'topic_type_hash': type_hash(name)})
        self._channels[topic] = _Channel(cid, name, qos_text)

    def write(self, topic: str, msg: Any, log_time_ns: int | None = None,
              publish_time_ns: int | None = None) -> None:
        """
        Append one message.

        Parameters
        ----------
        topic : str
            A registered topic.
        msg : message
            The message (serialised to CDR here).
        log_time_ns : int, optional
            Receive time, ns since the epoch (default: now). Replay timing follows it.
        publish_time_ns : int, optional
            Send time, ns (default: the log time).

        Raises
        ------
        WriterError
            When the topic was not registered or the writer is not open.

        """
        from rclpy.serialization import serialize_message

        writer = self._open_writer()
        channel = self._channels.get(topic)
        if channel is None:
            raise WriterError(f'{topic} was not registered')
        log_time = time.time_ns() if log_time_ns is None else int(log_time_ns)
        writer.add_message(channel.channel_id, log_time=log_time, data=serialize_message(msg),
                           publish_time=log_time if publish_time_ns is None
                           else int(publish_time_ns))
        channel.count += 1
        self._first = log_time if self._first is None else min(self._first, log_time)
        self._last = max(self._last, log_time)

    def add_metadata(self, name: str, values: dict[str, Any]) -> None:
        """
        Add a metadata record (e.g. the scenario the run used).

        Parameters
        ----------
        name : str
            Record name.
        values : dict
            Its key-value pairs (values are written as strings).

        """
        self._open_writer().add_metadata(name, {str(k): str(v) for k, v in values.items()})

    def flush(self) -> None:
        """Close the chunk in progress and push it to the file (and the disk)."""
        self._open_writer().flush()
        assert self._file is not None
        os.fsync(self._file.fileno())

    def close(self) -> None:
        """
        Write the rosbag2 metadata, the summary and the index, and close the file.

        Closing a closed writer does nothing.

        Raises
        ------
        WriterError
            When the writer was never opened.

        """
        if self._state is _State.CLOSED:
            return
        writer = self._open_writer()
        assert self._file is not None
        try:
            writer.add_metadata('rosbag2', {'serialized_metadata': self._bag_metadata()})
            writer.finish()
        finally:
            self._file.close()
            self._state = _State.CLOSED

    def _bag_metadata(self) -> str:
        first = self._first or 0
        topics = [{'topic_metadata': {'name': t, 'type': c.type_name,
                                      'serialization_format': 'cdr', 'offered_qos_profiles': c.qos,
                                      'type_description_hash': type_hash(c.type_name)},
                   'message_count': c.count} for t, c in self._channels.items()]
        info = {'rosbag2_bagfile_information': {
            'version': 9, 'storage_identifier': 'mcap',
            'duration': {'nanoseconds': max(self._last - first, 0)},
            'starting_time': {'nanoseconds_since_epoch': first},
            'message_count': sum(c.count for c in self._channels.values()),
            'topics_with_message_count': topics, 'compression_format': '',
            'compression_mode': '', 'relative_file_paths': [self.path.name],
            'files': [{'path': self.path.name,
                       'starting_time': {'nanoseconds_since_epoch': first},
                       'duration': {'nanoseconds': max(self._last - first, 0)},
                       'message_count': sum(c.count for c in self._channels.values())}],
            'custom_data': {}, 'ros_distro': 'jazzy'}}
        return yaml.safe_dump(info, sort_keys=False)

    def _open_writer(self) -> Writer:
        if self._state is _State.NEW:
            raise WriterError(f'{self.path} is not open yet; call open() first')
        if self._state is _State.CLOSED:
            raise WriterError(f'{self.path} is already closed')
        assert self._writer is not None
        return self._writer
