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

Failures of the medium (a full disk, an I/O error, the file removed while it is written) end
the writing, never the program that writes: the call that meets one raises a single
:class:`~ccoc_ros.errors.WriterError` saying so (it is also kept as :attr:`BagWriter.error`),
the file is cut back to the end of the last complete write, so it ends on a record boundary
and keeps everything flushed before the failure (the reader reads it like a hard-killed run's;
``ccoc log recover`` finalises a copy), and the descriptor is closed. Later calls raise
WriterError too, except :meth:`BagWriter.close`, which then does nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import errno
import os
from pathlib import Path
import time
from typing import Any, cast, IO, TYPE_CHECKING

from ccoc_ros.errors import WriterError
from ccoc_ros.logs.bag_info import bag_information, FileRecord
from ccoc_ros.logs.qos import qos_yaml
from ccoc_ros.logs.schemas import schema_text, type_hash, type_name_of
from mcap.writer import CompressionType, Writer

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile

#: errno values of a medium that cannot take the log (as opposed to a bad path or permission).
MEDIUM_ERRORS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EFBIG})


class _State(enum.Enum):
    NEW = 'new'
    OPEN = 'open'
    FAILED = 'failed'
    CLOSED = 'closed'


@dataclass
class _Channel:
    channel_id: int
    type_name: str
    qos: str
    type_hash: str
    count: int = 0


class _Registry:
    """The file's schemas and channels, and what its messages were: counts and times."""

    def __init__(self) -> None:
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, _Channel] = {}
        self.first: int | None = None
        self.last = 0
        self.count = 0                      # messages given to the writer

    def register(self, writer: Writer, topic: str, type_name: str, schema: str,
                 metadata: dict[str, str]) -> None:
        """Register a topic's schema (once per type) and channel with the mcap writer."""
        if topic in self.channels:
            raise WriterError(f'{topic} is already registered')
        if type_name not in self.schemas:
            self.schemas[type_name] = writer.register_schema(
                name=type_name, encoding='ros2msg', data=schema.encode())
        cid = writer.register_channel(topic=topic, message_encoding='cdr',
                                      schema_id=self.schemas[type_name], metadata=dict(metadata))
        self.channels[topic] = _Channel(cid, type_name, metadata.get('offered_qos_profiles', ''),
                                        metadata.get('topic_type_hash', ''))

    def channel(self, topic: str) -> _Channel:
        """Return a registered topic's channel."""
        if topic not in self.channels:
            raise WriterError(f'{topic} was not registered')
        return self.channels[topic]

    def counted(self, channel: _Channel, log_time: int) -> None:
        """Count a message of ``channel`` written at ``log_time``."""
        channel.count += 1
        self.count += 1
        self.first = log_time if self.first is None else min(self.first, log_time)
        self.last = max(self.last, log_time)

    def record(self, name: str) -> FileRecord:
        """Return what the bag metadata says of the file ``name`` (its topics and times)."""
        topics = tuple({'name': t, 'type': c.type_name, 'offered_qos_profiles': c.qos,
                        'type_description_hash': c.type_hash, 'message_count': c.count}
                       for t, c in self.channels.items())
        return FileRecord(name, topics, self.first, self.last)


class _Sink:
    """
    The file under the mcap writer: every byte goes to the descriptor or the failure is kept.

    The mcap writer cannot recover from an exception in the middle of a record, so this never
    raises: the first ``OSError`` is kept in :attr:`error`, and everything after it is dropped
    (the writer that owns the sink checks :attr:`error` after each call and stops). ``position``
    counts the bytes that reached the file.
    """

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.position = 0
        self.error: OSError | None = None

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        size = len(view)
        while self.error is None and len(view):
            try:
                n = os.write(self.fd, view)
            except InterruptedError:
                continue
            except OSError as exc:
                self.error = exc
                break
            if n == 0:      # a short write that wrote nothing: the medium takes no more
                self.error = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                break
            self.position += n
            view = view[n:]
        return size

    def tell(self) -> int:
        return self.position

    def flush(self) -> None:
        """Nothing is buffered here (:meth:`BagWriter.flush` fsyncs the descriptor)."""

    @classmethod
    def create(cls, path: Path) -> _Sink:
        """Create ``path`` for writing, never an existing one; OSError as the system raises it."""
        return cls(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666))

    def cut(self, length: int) -> None:
        """Cut the file back to ``length`` bytes (a full disk allows it) and close it."""
        try:
            os.ftruncate(self.fd, length)   # drop the torn record
        except OSError:
            pass                            # the reader stops at a torn record anyway
        self.close()

    def sync(self) -> bool:
        """Push the file to the disk; tell whether it was removed (a failure kept in error)."""
        try:
            os.fsync(self.fd)
            return os.fstat(self.fd).st_nlink == 0
        except OSError as exc:
            self.error = exc
            return False

    def close(self) -> None:
        """Close the descriptor (once)."""
        if self.fd >= 0:
            try:
                os.close(self.fd)
            except OSError:
                pass
            self.fd = -1


def describe_topic(msg_type: type, qos: QoSProfile) -> tuple[str, str, dict[str, str]]:
    """
    Describe a topic as its channel records it: type name, ``ros2msg`` schema, metadata.

    Parameters
    ----------
    msg_type : type
        Generated message class.
    qos : QoSProfile
        The QoS it is offered with.

    Returns
    -------
    type_name : str
        ``pkg/msg/Type``.
    schema : str
        The schema text.
    metadata : dict
        ``offered_qos_profiles`` and ``topic_type_hash``.

    Raises
    ------
    WriterError
        When the type is not installed.

    """
    name = type_name_of(msg_type)
    return name, schema_text(name), {'offered_qos_profiles': qos_yaml(qos),
                                     'topic_type_hash': type_hash(name)}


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
        self._sink: _Sink | None = None
        self._writer: Writer | None = None
        self._reg = _Registry()
        self._good = 0           # bytes of the file that end on a record boundary
        #: Messages the file holds in complete records (all of them, so far).
        self.kept = 0
        #: Whether :meth:`open` created the file (it is this writer's, not someone else's).
        self.created = False
        #: The failure that stopped the writing (None while it goes well).
        self.error: WriterError | None = None

    def __enter__(self) -> BagWriter:
        if self._state is not _State.OPEN:
            self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def failed(self) -> bool:
        """Whether a failure of the medium stopped the writing (see :attr:`error`)."""
        return self.error is not None

    @property
    def size(self) -> int:
        """Bytes written to the file so far (0 before :meth:`open`)."""
        return 0 if self._sink is None else self._sink.position

    def open(self) -> None:  # noqa: A003 (the lifecycle name rosbags uses too)
        """
        Create the file (its parent directories too) and write the MCAP header.

        Raises
        ------
        WriterError
            When the file exists by now, cannot be created, or the writer was opened before;
            or when the header cannot be written (then :attr:`failed` is true, and the file
            is left empty).

        """
        if self._state is not _State.NEW:
            raise WriterError(f'{self.path} is already {self._state.value}; open it only once')
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._sink = _Sink.create(self.path)
        except FileExistsError as exc:
            if exc.filename not in (None, str(self.path)):     # a parent is a file
                raise WriterError(f'cannot create {self.path}: {exc.filename} is not a '
                                  'directory') from None
            raise WriterError(f'{self.path} exists; refusing to overwrite it') from None
        except OSError as exc:
            where = f' ({exc.filename})' if exc.filename not in (None, str(self.path)) else ''
            raise self._medium(exc, WriterError(
                f'cannot create {self.path}: {exc.strerror or exc}{where}')) from exc
        self.created = True
        self._writer = Writer(cast(IO[Any], self._sink), compression=CompressionType.NONE)
        self._state = _State.OPEN
        self._writer.start(profile='ros2', library='ccoc_ros')
        self._check('writing the header', chunked=False)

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
        self._open_writer()
        name, schema, metadata = describe_topic(msg_type, qos)
        known = self._reg.channels.get(topic)
        if known is not None and known.type_name != name:
            raise WriterError(f'{topic} is already logged as {known.type_name}')
        if known is None:
            self.add_channel(topic, name, schema, metadata)

    def add_channel(self, topic: str, type_name: str, schema: str,
                    metadata: dict[str, str]) -> None:
        """
        Register a topic from its recorded description (what :meth:`add_topic` builds).

        Parameters
        ----------
        topic : str
            Topic name.
        type_name : str
            ``pkg/msg/Type``.
        schema : str
            Its ``ros2msg`` schema text.
        metadata : dict
            Channel metadata (``offered_qos_profiles``, ``topic_type_hash``).

        Raises
        ------
        WriterError
            When the topic is registered already or the writer is not open.

        """
        self._reg.register(self._open_writer(), topic, type_name, schema, metadata)
        self._check(f'registering {topic}')

    def write(self, topic: str, msg: Any, log_time_ns: int | None = None,
              publish_time_ns: int | None = None) -> None:
        """
        Append one message: :meth:`write_serialized` of the message serialised to CDR here.

        The other arguments and the errors are :meth:`write_serialized`'s.

        """
        from rclpy.serialization import serialize_message

        self._open_writer()
        self._reg.channel(topic)
        self.write_serialized(topic, serialize_message(msg), log_time_ns, publish_time_ns)

    def write_serialized(self, topic: str, data: bytes, log_time_ns: int | None = None,
                         publish_time_ns: int | None = None) -> None:
        """
        Append one message that is CDR already (as recorded, or from ``serialize_message``).

        Parameters
        ----------
        topic : str
            A registered topic.
        data : bytes
            The serialised message.
        log_time_ns : int, optional
            Receive time, ns since the epoch (default: now). Replay timing follows it.
        publish_time_ns : int, optional
            Send time, ns (default: the log time).

        Raises
        ------
        WriterError
            When the topic was not registered or the writer is not open.

        """
        writer = self._open_writer()
        channel = self._reg.channel(topic)
        log_time = time.time_ns() if log_time_ns is None else int(log_time_ns)
        writer.add_message(channel.channel_id, log_time=log_time, data=bytes(data),
                           publish_time=log_time if publish_time_ns is None
                           else int(publish_time_ns))
        self._reg.counted(channel, log_time)
        self._check(f'writing a message of {topic}')

    def add_metadata(self, name: str, values: dict[str, Any]) -> None:
        """
        Add a metadata record (e.g. the scenario the run used).

        Parameters
        ----------
        name : str
            Record name.
        values : dict
            Its key-value pairs (values are written as strings).

        Raises
        ------
        WriterError
            When the writer is not open or the record cannot be written.

        """
        self._open_writer().add_metadata(name, {str(k): str(v) for k, v in values.items()})
        self._check(f'writing the metadata record {name!r}', chunked=False)

    def flush(self) -> None:
        """
        Close the chunk in progress and push it to the file (and the disk).

        Raises
        ------
        WriterError
            When the writer is not open, or the chunk cannot be written, the disk refuses it
            or the file was removed (the writing stops; see the module's documentation).

        """
        self._open_writer().flush()
        self._check('writing a chunk')
        self.kept = self._reg.count
        removed = self._opened_sink().sync()
        self._check('syncing to the disk')
        if removed:
            self._fail('writing', 'the file was removed')

    def close(self) -> None:
        """
        Write the rosbag2 metadata, the summary and the index, and close the file.

        Closing a closed writer, or one whose writing a failure stopped, does nothing.

        Raises
        ------
        WriterError
            When the writer was never opened, or the file cannot be finalised (it is then
            cut back to its last complete record and closed: everything flushed is kept).

        """
        if self._state in (_State.CLOSED, _State.FAILED):
            self._state = _State.CLOSED
            return
        writer = self._open_writer()
        sink = self._opened_sink()
        try:
            writer.flush()     # the chunk in progress first: kept even if the summary is not
            self._check('writing a chunk')
            info = bag_information([self.record()])
            writer.add_metadata('rosbag2', {'serialized_metadata': info})
            writer.finish()
            self._check('finalising (the rosbag2 metadata, summary and index)')
            sink.sync()
            self._check('syncing to the disk')
            sink.close()
        finally:
            self._state = _State.CLOSED

    def record(self) -> FileRecord:
        """Return what the bag metadata says of this file (its topics and times so far)."""
        return self._reg.record(self.path.name)

    def _check(self, during: str, chunked: bool = True) -> None:
        """
        Stop on a failure the sink met during the last call; else note the good length.

        ``chunked``: whatever the call wrote was a chunk, which holds every message so far
        (the mcap writer writes one when it is flushed or full); otherwise (the header, a
        metadata record) the messages of the chunk in progress are still in memory.
        """
        sink = self._opened_sink()
        if sink.error is not None:
            exc = sink.error
            self._fail(during, exc.strerror or str(exc) or type(exc).__name__)
        if sink.position != self._good:
            self._good = sink.position
            if chunked:
                self.kept = self._reg.count

    def _medium(self, exc: OSError, error: WriterError) -> WriterError:
        """Mark the writer failed when ``exc`` is the medium's (a full disk), not the path's."""
        if exc.errno in MEDIUM_ERRORS:
            self._state, self.error = _State.FAILED, error
        return error

    def _fail(self, during: str, reason: str) -> None:
        self._opened_sink().cut(self._good)
        self._state = _State.FAILED
        self.error = WriterError(
            f'{self.path}: {during} failed: {reason}; logging stopped (the file keeps the '
            f'{self.kept} messages written before)')
        raise self.error

    def _opened_sink(self) -> _Sink:
        assert self._sink is not None
        return self._sink

    def _open_writer(self) -> Writer:
        if self._state is _State.NEW:
            raise WriterError(f'{self.path} is not open yet; call open() first')
        if self._state is _State.CLOSED:
            raise WriterError(f'{self.path} is already closed')
        if self._state is _State.FAILED:
            raise WriterError(f'{self.path} is not written any more: {self.error}')
        assert self._writer is not None
        return self._writer
